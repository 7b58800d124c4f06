"""Tests of rpgeom.compile.codegen: C export, compilation, numerical agreement, file handling.

Compiled checks use the machine's gcc and are skipped only when gcc is not on
PATH.  Tolerances: double precision results must agree with the Python-side
CasADi functions to rtol 1e-12 (they run the same operation sequence, so they
normally agree bit for bit).  Single precision must agree to 1e-5 relative to
max(largest entry of the output at that point, RMS of that output over the
sample): ~100 float epsilons (6e-8) of rounding, of the inputs and of a few
hundred operations.  The RMS floor is needed because outputs that cancel
(e.g. S = lam Gamma.L near zero) have no pointwise relative accuracy in float.
"""

from __future__ import annotations

import ctypes
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from helpers import (
    HEAVY_TOP_P,
    HEAVY_TOP_Z0,
    RIGID_BODY_P,
    heavy_top,
    random_points,
    rigid_body,
)

from rpgeom.compile import codegen as codegen
from rpgeom.compile.codegen import c_identifier, compile_shared, export_c, load
from rpgeom.dynamics.steps import midpoint_unrolled_step, rk4_step

GCC = shutil.which("gcc")
needs_gcc = pytest.mark.skipif(GCC is None, reason="gcc not on PATH: compiled-C tests need it")
STRICT = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
# Beyond the required set: rpgeom's post-processing keeps these clean as well.
EXTRA = ["-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Wstrict-prototypes"]
EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "c_controller" / "main.c"
SINGLE_RTOL = 1e-5
N_POINTS = 200


def full_functions(system):
    f = dict(system["functions"])
    f["step_rk4"] = rk4_step(f["rhs"])
    f["step_midpoint"] = midpoint_unrolled_step(f["rhs"], f["jac"], newton_iterations=4)
    return f


def metadata_of(system, values=None):
    return {
        "state": system["state"],
        "parameters": system["parameters"],
        "parameter_values": None if values is None else list(map(float, values)),
        "source_hash": "sha256:test-" + system["name"],
    }


def math_system():
    """Every kind of operation the post-processing must handle, plus an MX function."""
    z, p = ca.SX.sym("z", 3), ca.SX.sym("p", 2)
    expr = ca.vertcat(
        ca.sqrt(ca.fabs(z[0]) + 1), ca.sin(z[1]) * ca.cos(z[2]) + ca.tan(0.1 * z[0]),
        ca.exp(-z[0] ** 2) + ca.log(1 + z[1] ** 2), ca.power(ca.fabs(z[2]) + 1, p[0]),
        ca.fmin(z[0], z[1]) + ca.fmax(z[1], z[2]), ca.atan2(z[0], z[1] + 3), ca.tanh(z[2]),
        ca.if_else(z[0] > p[1], z[1], z[2]), ca.erf(z[0]), ca.pi * z[0] / 3,
        ca.asinh(z[1]), ca.sign(z[0]) * z[0] ** 3, ca.fmod(z[0], 1.5), 1e-30 * z[1],
    )
    special = ca.Function("special", [z, p], [expr], ["z", "p"], ["y"])
    zm, pm = ca.MX.sym("z", 3), ca.MX.sym("p", 2)
    a = zm @ zm.T + ca.MX.eye(3) * (1 + pm[0] ** 2)
    mx = ca.Function("mxf", [zm, pm], [ca.solve(a, zm), special(zm, pm)[:3] * ca.norm_2(zm)],
                     ["z", "p"], ["x", "y"])
    return {"name": "math_ops", "state": ["a", "b", "c"], "parameters": ["k", "c0"],
            "functions": {"special": special, "mx": mx}}


def math_points(count, seed):
    rng = np.random.default_rng(seed)
    zs = rng.normal(size=(count, 3))
    ps = np.column_stack([rng.uniform(0.5, 2.0, count), rng.normal(size=count)])
    return zs, ps


CASES = {"heavy_top": heavy_top, "rigid_body": rigid_body, "math_ops": math_system}


def functions_of(case):
    system = CASES[case]()
    funs = system["functions"] if case == "math_ops" else full_functions(system)
    return system, funs


def points_of(case, system, count=N_POINTS, seed=7):
    return math_points(count, seed) if case == "math_ops" else random_points(system, count, seed)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """Export every case in both precisions once; {(case, precision): (system, funs, paths)}."""
    out = {}
    for case in CASES:
        system, funs = functions_of(case)
        for precision in ("double", "single"):
            d = tmp_path_factory.mktemp(f"{case}_{precision}")
            paths = export_c(system["name"], funs, d, metadata=metadata_of(system),
                             precision=precision)
            out[case, precision] = (system, funs, paths)
    return out


@pytest.fixture(scope="module")
def library(exported, tmp_path_factory):
    """``library(case, precision, casadi_int)``: the exported C of a case compiled once per
    module (several tests load the same library; the dynamic loader caches it by path)."""
    built = {}

    def build(case, precision, casadi_int="long long"):
        key = (case, precision, casadi_int)
        if key not in built:
            _, _, paths = exported[case, precision]
            out = tmp_path_factory.mktemp(f"lib_{case}_{precision}_{casadi_int or 'int'}")
            built[key] = compile_shared(paths, out, casadi_int=casadi_int)
        return built[key]

    return build


def python_outputs(fun, args):
    return [np.array(o, dtype=float).reshape(-1, order="F") for o in fun.call(list(args))]


def call_args(fun, z, p, dt=0.03):
    return (z, p, dt)[: fun.n_in()]


# ---------------------------------------------------------------- ctypes access


class CFunction:
    """Call an exported function from a library built with casadi_int = int (as C users do)."""

    def __init__(self, lib, full_name, real):
        self.real = real
        c_real, c_int = (ctypes.c_float if real == np.float32 else ctypes.c_double), ctypes.c_int
        self.c_real = c_real
        self.fn = getattr(lib, full_name)
        self.fn.restype = ctypes.c_int
        self.fn.argtypes = [ctypes.POINTER(ctypes.POINTER(c_real)),
                            ctypes.POINTER(ctypes.POINTER(c_real)),
                            ctypes.POINTER(c_int), ctypes.POINTER(c_real), ctypes.c_int]
        work = getattr(lib, full_name + "_work")
        work.restype = ctypes.c_int
        sizes = [c_int() for _ in range(4)]
        assert work(*[ctypes.byref(s) for s in sizes]) == 0
        keys = ("sz_arg", "sz_res", "sz_iw", "sz_w")
        self.sizes = dict(zip(keys, (s.value for s in sizes), strict=True))
        nnz = getattr(lib, full_name + "_sparsity_out")
        nnz.restype = ctypes.POINTER(c_int)
        n_out = getattr(lib, full_name + "_n_out")
        n_out.restype = c_int
        self.out_nnz = []
        for i in range(n_out()):
            sp = nnz(i)
            rows, cols = sp[0], sp[1]
            assert sp[2] == 1, "rpgeom exports dense outputs"
            self.out_nnz.append(rows * cols)

    def __call__(self, *inputs):
        ins = [np.ascontiguousarray(np.ravel(x, order="F"), dtype=self.real) for x in inputs]
        outs = [np.zeros(n, dtype=self.real) for n in self.out_nnz]
        ptr = ctypes.POINTER(self.c_real)
        arg = (ptr * max(self.sizes["sz_arg"], 1))(*[a.ctypes.data_as(ptr) for a in ins])
        res = (ptr * max(self.sizes["sz_res"], 1))(*[o.ctypes.data_as(ptr) for o in outs])
        iw = (ctypes.c_int * max(self.sizes["sz_iw"], 1))()
        w = (self.c_real * max(self.sizes["sz_w"], 1))()
        assert self.fn(arg, res, iw, w, 0) == 0
        return [o.astype(float) for o in outs]




# ---------------------------------------------------------------- names and files


def test_c_identifier_normalises():
    assert c_identifier("Heavy-Top") == "heavy_top"
    assert c_identifier("free rigid body") == "free_rigid_body"
    assert c_identifier("top2") == "top2"


@pytest.mark.parametrize(
    ("name", "why"),
    [("2top", "not a valid C identifier"), ("top.v2", "not a valid C identifier"),
     ("héllo", "not a valid C identifier"), ("", "not a valid C identifier"),
     ("int", "C keyword"), ("Static", "C keyword"), ("math", "shadow"),
     ("_top", "CasADi"), ("my__top", "CasADi"), ("top-", "CasADi")],
)
def test_invalid_names_refused(tmp_path, name, why):
    system = rigid_body()
    with pytest.raises(ValueError, match=why) as err:
        export_c(name, system["functions"], tmp_path, metadata=metadata_of(system))
    assert repr(name) in str(err.value)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("suffixes", [["rhs", "rhs_work"], ["rhs", "RHS"], ["max"], ["a__b"],
                                      ["sq"]])
def test_clashing_suffixes_refused(tmp_path, suffixes):
    f = rigid_body()["functions"]["rhs"]
    with pytest.raises(ValueError, match="suffix"):
        export_c("rb", {s: f for s in suffixes}, tmp_path, metadata={})


def test_bad_arguments_refused(tmp_path):
    system = rigid_body()
    f = system["functions"]
    with pytest.raises(ValueError, match="precision"):
        export_c("rb", f, tmp_path, metadata={}, precision="half")
    with pytest.raises(ValueError, match="state"):
        export_c("rb", f, tmp_path, metadata={"state": ["a", "b"]})
    with pytest.raises(ValueError, match="reserved"):
        export_c("rb", f, tmp_path, metadata={"generator": "me"})
    with pytest.raises(ValueError, match="finite"):
        export_c("rb", f, tmp_path, metadata={"parameter_values": [float("nan")]})
    with pytest.raises(TypeError):
        export_c("rb", {"rhs": lambda z, p: z}, tmp_path, metadata={})
    with pytest.raises(ValueError, match="dense"):
        x = ca.SX.sym("x", ca.Sparsity.diag(2))
        export_c("rb", {"f": ca.Function("f", [x], [x])}, tmp_path, metadata={})
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("constant", [1e-300, 1e300])
def test_single_precision_refuses_unrepresentable_constants(tmp_path, constant):
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [constant * x])
    with pytest.raises(ValueError, match="single precision"):
        export_c("tiny", {"f": f}, tmp_path, metadata={}, precision="single")
    export_c("tiny", {"f": f}, tmp_path, metadata={}, precision="double")


def test_writes_exactly_three_files_deterministically(tmp_path):
    system = heavy_top()
    funs = full_functions(system)
    meta = metadata_of(system, HEAVY_TOP_P)
    first = export_c("Heavy-Top", funs, tmp_path / "a", metadata=meta)
    assert [p.name for p in first] == ["heavy_top.c", "heavy_top.h", "manifest.json"]
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == sorted(p.name for p in first)
    blobs = [p.read_bytes() for p in first]
    again = export_c("Heavy-Top", funs, tmp_path / "a", metadata=meta)
    assert [p.read_bytes() for p in again] == blobs
    # A fresh build of the same expressions in another directory: same bytes.
    system2 = heavy_top()
    other = export_c("Heavy-Top", full_functions(system2), tmp_path / "b", metadata=meta)
    assert [p.read_bytes() for p in other] == blobs
    text = b"".join(blobs).decode()
    assert not re.search(r"\b20\d\d-\d\d-\d\d\b|\d\d:\d\d:\d\d", text), "timestamp in output"
    for p in first:
        assert p.read_text().startswith(codegen.MARKER) or p.suffix == ".json"


def test_byte_identical_across_processes(tmp_path):
    system = rigid_body()
    here = export_c("rigid_body", full_functions(system), tmp_path / "here",
                    metadata=metadata_of(system, RIGID_BODY_P))
    script = (
        "import sys; from pathlib import Path;"
        "from test_codegen import export_c, full_functions, metadata_of, rigid_body, RIGID_BODY_P;"
        "s = rigid_body();"
        "export_c('rigid_body', full_functions(s), Path(sys.argv[1]),"
        " metadata=metadata_of(s, RIGID_BODY_P))"
    )
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).parent), *sys.path])
    subprocess.run([sys.executable, "-c", script, str(tmp_path / "there")], check=True, env=env)
    for path in here:
        assert (tmp_path / "there" / path.name).read_bytes() == path.read_bytes(), path.name


def test_foreign_files_are_not_overwritten(tmp_path):
    system = rigid_body()
    meta = metadata_of(system)
    own = export_c("rigid_body", system["functions"], tmp_path, metadata=meta)
    own[0].write_text(own[0].read_text() + "\n/* still ours */\n")
    export_c("rigid_body", system["functions"], tmp_path, metadata=meta)  # ours: overwritten
    for target, foreign in ((own[0], "int main(void) { return 0; }\n"),
                            (own[2], '{"generator": "somebody else"}\n')):
        target.write_text(foreign)
        with pytest.raises(FileExistsError, match=re.escape(str(target))):
            export_c("rigid_body", system["functions"], tmp_path, metadata=meta)
        assert target.read_text() == foreign
        export_c("rigid_body", system["functions"], tmp_path, metadata=meta, force=True)
        assert target.read_text() != foreign


def test_failed_export_leaves_no_partial_files(tmp_path, monkeypatch):
    system = rigid_body()
    meta = metadata_of(system)
    paths = export_c("rigid_body", system["functions"], tmp_path, metadata=meta)
    before = {p: p.read_bytes() for p in paths}
    calls = []

    def failing_replace(src, dst):
        calls.append(dst)
        if len(calls) == 1:
            raise OSError("disk full")
        return os.replace(src, dst)

    monkeypatch.setattr(codegen.os, "replace", failing_replace)
    changed = dict(system["functions"])
    changed["extra"] = changed["rhs"]
    with pytest.raises(OSError, match="disk full"):
        export_c("rigid_body", changed, tmp_path, metadata=meta)
    assert {p: p.read_bytes() for p in paths} == before
    assert sorted(tmp_path.iterdir()) == sorted(paths), "temporary files left behind"


def test_manifest_contents(exported):
    system, funs, paths = exported["heavy_top", "double"]
    manifest = json.loads(paths[2].read_text())
    assert paths[2].read_text() == json.dumps(manifest, sort_keys=True, indent=2) + "\n"
    for key in ("system", "state", "parameters", "parameter_values", "functions",
                "casadi_version", "source_hash", "precision", "generator"):
        assert key in manifest, key
    assert manifest["generator"] == "rpgeom"
    assert manifest["casadi_version"] == ca.__version__
    assert manifest["precision"] == "double"
    assert manifest["state"] == ["L1", "L2", "L3", "G1", "G2", "G3"]
    assert manifest["parameters"] == ["I1", "I3", "xi", "lam"]
    assert manifest["source_hash"] == "sha256:test-heavy_top"
    assert manifest["function_order"] == [f"heavy_top_{s}" for s in funs]
    entry = manifest["functions"]
    assert set(entry) == {f"heavy_top_{s}" for s in funs}
    for suffix, fun in funs.items():
        e = entry[f"heavy_top_{suffix}"]
        assert [i["name"] for i in e["inputs"]] == fun.name_in()
        assert [o["name"] for o in e["outputs"]] == fun.name_out()
        assert [i["shape"] for i in e["inputs"]] == [list(fun.size_in(i))
                                                    for i in range(fun.n_in())]
        assert [o["shape"] for o in e["outputs"]] == [list(fun.size_out(i))
                                                     for i in range(fun.n_out())]
    assert entry["heavy_top_jac"]["outputs"] == [{"name": "J", "shape": [6, 6]}]
    assert entry["heavy_top_step_rk4"]["inputs"][2] == {"name": "dt", "shape": [1, 1]}
    assert [o["name"] for o in entry["heavy_top_invariants"]["outputs"]] == ["H", "S", "C1", "C2"]


def header_macros(header: Path) -> dict[str, int]:
    return {k: int(v) for k, v in re.findall(r"^#define (\w+) (\d+)$", header.read_text(), re.M)}


@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_header_macros_match_manifest(exported, case, precision):
    system, funs, (c_file, header, manifest_file) = exported[case, precision]
    macros = header_macros(header)
    manifest = json.loads(manifest_file.read_text())
    up = c_identifier(system["name"]).upper()
    assert macros[f"{up}_N_STATE"] == len(system["state"])
    assert macros[f"{up}_N_PARAM"] == len(system["parameters"])
    for full, e in manifest["functions"].items():
        pre = f"{up}_{e['suffix'].upper()}"
        for key in ("sz_arg", "sz_res", "sz_iw", "sz_w"):
            assert macros[f"{pre}_{key.upper()}"] == e[key]
            assert macros[f"{up}_MAX_{key.upper()}"] >= max(e[key], 1)
        assert macros[f"{pre}_N_IN"] == len(e["inputs"])
        for i, io in enumerate(e["inputs"]):
            assert macros[f"{pre}_NNZ_IN_{i}"] == int(np.prod(io["shape"]))
        for i, io in enumerate(e["outputs"]):
            assert macros[f"{pre}_NNZ_OUT_{i}"] == int(np.prod(io["shape"]))
        # read-only tables (const float *const *arg) unless an MX function writes sub-tables
        read_only = "arg1" not in c_file.read_text()
        table = "const casadi_real*const* arg" if read_only else "const casadi_real** arg"
        assert f"int {full}({table}" in header.read_text()


# ---------------------------------------------------------------- compiled


@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_no_dynamic_memory(exported, case, precision):
    _, _, (c_file, header, _) = exported[case, precision]
    for path in (c_file, header):
        assert not re.search(r"\b(malloc|calloc|realloc|free|alloca)\s*\(", path.read_text())


@needs_gcc
@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_compiles_warning_free(exported, tmp_path, case, precision):
    """Clean under STRICT + EXTRA, hence under STRICT (warning flags only add warnings);
    on a failure the required set alone is compiled too, to say which set fails."""
    _, _, (c_file, _, _) = exported[case, precision]

    def compile_with(flags):
        return subprocess.run([GCC, *flags, "-c", str(c_file), "-o", str(tmp_path / "x.o")],
                              capture_output=True, text=True)

    proc = compile_with(STRICT + EXTRA)
    if proc.returncode != 0:
        required = compile_with(STRICT)
        assert required.returncode == 0, f"required flags {STRICT}:\n{required.stderr}"
    assert proc.returncode == 0, f"extra flags {EXTRA}:\n{proc.stderr}"


@needs_gcc
@pytest.mark.parametrize("case", sorted(CASES))
def test_double_library_matches_python(exported, library, case):
    system, funs, paths = exported[case, "double"]
    so = library(case, "double")
    zs, ps = points_of(case, system)
    cname = c_identifier(system["name"])
    for suffix, fun in funs.items():
        ext = load(so, f"{cname}_{suffix}")
        assert ext.name_in() == fun.name_in() and ext.name_out() == fun.name_out()
        batch_py = fun.map(N_POINTS)
        batch_c = ext.map(N_POINTS)
        args = call_args(fun, zs.T, ps.T, np.full((1, N_POINTS), 0.03))
        for want, got in zip(batch_py.call(list(args)), batch_c.call(list(args)), strict=True):
            want, got = np.array(want), np.array(got)
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


@needs_gcc
@pytest.mark.parametrize("case", sorted(CASES))
def test_int_and_single_libraries_match_python(exported, library, case):
    """The libraries as C users build them (casadi_int = int), called through ctypes."""
    for precision, real, rtol in (("double", np.float64, 1e-12), ("single", np.float32,
                                                                   SINGLE_RTOL)):
        system, funs, paths = exported[case, precision]
        lib = ctypes.CDLL(str(library(case, precision, casadi_int=None)))
        manifest = json.loads(paths[2].read_text())
        zs, ps = points_of(case, system, count=N_POINTS)
        for suffix, fun in funs.items():
            full = f"{c_identifier(system['name'])}_{suffix}"
            cfun = CFunction(lib, full, real)
            assert cfun.sizes == {k: manifest["functions"][full][k]
                                  for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")}
            pairs = [list(zip(python_outputs(fun, call_args(fun, z, p)),
                              cfun(*call_args(fun, z, p)), strict=True))
                     for z, p in zip(zs, ps, strict=True)]
            for i in range(fun.n_out()):
                want = np.array([pt[i][0] for pt in pairs])
                got = np.array([pt[i][1] for pt in pairs])
                # Cancellation (e.g. Gamma.L near 0) makes pointwise relative errors
                # unbounded in float; measure against the output's RMS size as well.
                rms = np.sqrt(np.mean(want ** 2))
                scale = np.maximum(np.abs(want).max(axis=1), rms)[:, None]
                worst = (np.abs(got - want) / scale).max()
                assert worst <= rtol, (precision, suffix, fun.name_out(i), worst)


@needs_gcc
@pytest.mark.parametrize("case", ["heavy_top", "rigid_body"])
def test_c_jacobian_matches_central_differences(exported, library, case):
    system, funs, paths = exported[case, "double"]
    so = library(case, "double")
    cname = c_identifier(system["name"])
    rhs, jac = load(so, f"{cname}_rhs"), load(so, f"{cname}_jac")
    zs, ps = points_of(case, system, count=20)
    n = zs.shape[1]
    for z, p in zip(zs, ps, strict=True):
        J = np.array(jac(z, p))
        fd = np.zeros((n, n))
        for j in range(n):
            h = 1e-5 * max(1.0, abs(z[j]))
            e = np.zeros(n)
            e[j] = h
            fd[:, j] = (np.array(rhs(z + e, p)) - np.array(rhs(z - e, p))).ravel() / (2 * h)
        np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-6 * np.abs(J).max())


@needs_gcc
@pytest.mark.parametrize("case", ["heavy_top", "rigid_body"])
def test_c_steps_reproduce_python_steps(exported, library, case):
    system, funs, paths = exported[case, "double"]
    so = library(case, "double")
    cname = c_identifier(system["name"])
    zs, ps = points_of(case, system, count=3)
    for suffix in ("step_rk4", "step_midpoint"):
        c_step = load(so, f"{cname}_{suffix}")
        for z0, p in zip(zs, ps, strict=True):
            z_py, z_c = ca.DM(z0), ca.DM(z0)
            for _ in range(100):
                z_py, z_c = funs[suffix](z_py, p, 0.01), c_step(z_c, p, 0.01)
            z_py, z_c = np.array(z_py).ravel(), np.array(z_c).ravel()
            assert np.abs(z_c - z_py).max() <= 1e-13 * np.abs(z_py).max(), suffix


@needs_gcc
def test_load_refuses_wrong_abi(library):
    with pytest.raises(ValueError, match="casadi_int"):
        load(library("rigid_body", "double", casadi_int=None), "rigid_body_rhs")
    with pytest.raises(ValueError, match="ctypes"):
        load(library("rigid_body", "single"), "rigid_body_rhs")


@needs_gcc
def test_compile_errors_are_reported(tmp_path):
    bad = tmp_path / "bad.c"
    bad.write_text("this is not C\n")
    with pytest.raises(RuntimeError, match="compilation failed"):
        compile_shared(bad)
    assert not any(p.suffix in (".so", ".tmp") for p in tmp_path.iterdir())
    with pytest.raises(ValueError, match="one .c file"):
        compile_shared([tmp_path / "a.h"])


# ---------------------------------------------------------------- the C example


def parse_controller_output(text):
    lines = text.strip().splitlines()
    reports = [list(map(float, ln.split()[1::2][:2])) + list(map(float, ln.split()[-3:]))
               for ln in lines if ln.startswith("t ")]
    final = [ln for ln in lines if ln.startswith("final_state")]
    drift = [ln for ln in lines if ln.startswith("energy_drift")]
    assert len(final) == 1 and len(drift) == 1, text
    return reports, np.array(final[0].split()[1:], dtype=float), float(drift[0].split()[1])


@needs_gcc
def test_c_controller_example(tmp_path):
    """examples/c_controller/main.c on the real heavy-top export, against Python."""
    import rpgeom.systems

    system = rpgeom.systems.get("heavy_top", entropy="linear", I1=1, I3=2, xi=1, lam=0.1)
    paths = system.codegen(tmp_path)
    exe = tmp_path / "controller"
    cc = shutil.which("cc") or GCC
    cmd = [cc, *STRICT, *EXTRA, str(EXAMPLE), str(paths[0]), "-lm", f"-I{tmp_path}",
           "-o", str(exe)]
    build = subprocess.run(cmd, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    steps, dt = 1000, 0.01
    run = subprocess.run([str(exe), str(steps), str(dt), "250"], capture_output=True, text=True,
                         timeout=30)
    assert run.returncode == 0, run.stderr
    reports, z_c, drift = parse_controller_output(run.stdout)
    assert len(reports) == 4

    p = system.parameter_vector
    step = system.step_functions()["step_midpoint"]
    z = ca.DM(HEAVY_TOP_Z0)
    h0 = float(system.invariants(z, p)[0])
    expected = []
    for k in range(1, steps + 1):
        z = step(z, p, dt)[0]
        if k % 250 == 0:
            torque = np.array(system.dissipative_field_function(z, p)).ravel()[:3]
            expected.append([k * dt, float(system.invariants(z, p)[0]), *torque])
    z_py = np.array(z).ravel()
    assert np.abs(z_c - z_py).max() <= 1e-12 * np.abs(z_py).max()
    np.testing.assert_allclose(np.array(reports), np.array(expected), rtol=1e-12, atol=1e-14)
    assert drift < 1e-12
    assert abs(float(system.invariants(z_c, p)[0]) - h0) < 1e-12 * abs(h0)
    # The torque is the dissipative part of dL/dt: it does no work against omega.
    assert abs(np.dot(np.array(reports)[-1, 2:], z_py[:3] / [1, 1, 2])) < 1e-12


def test_example_readme_export_snippet_runs(tmp_path, monkeypatch):
    readme = (EXAMPLE.parent / "README.md").read_text()
    assert "cc -std=c99 -O2 main.c heavy_top.c -lm -I" in readme
    (snippet,) = re.findall(r"```python\n(.*?)```", readme, re.S)
    monkeypatch.chdir(tmp_path)
    exec(compile(snippet, "README.md", "exec"), {})
    names = sorted(p.name for p in (tmp_path / "build").iterdir())
    assert names == ["heavy_top.c", "heavy_top.h", "manifest.json"]
    macros = header_macros(tmp_path / "build" / "heavy_top.h")
    for needed in ("HEAVY_TOP_MAX_SZ_W", "HEAVY_TOP_N_STATE", "HEAVY_TOP_INVARIANTS_N_OUT",
                   "HEAVY_TOP_STEP_MIDPOINT_NNZ_OUT_0", "HEAVY_TOP_TORQUE_NNZ_OUT_0"):
        assert needed in macros
