r"""The exported C on a microcontroller: build Cortex-M4F firmware, run it in QEMU.

Two firmwares run on QEMU's MPS2 AN386 board (Cortex-M4 with FPU), under ``-icount
shift=0`` so that SysTick counts instructions deterministically:

* ``examples/cortex_m4``: the heavy-top torque controller and implicit-midpoint step in a
  loop, through the named entry points, logging every 40th call's inputs and outputs;
* ``harness.c`` (generic): every exported function of every registered system and of the
  trigonometric/logarithmic system file ``trig_log_body.toml``, called once on a fixed
  point and then timed, with the stack painted.

Every call is re-evaluated here in double precision on the same float inputs and must
agree within ``2 * bound + n_instructions * 2**-149``, with ``bound`` the running
first-order error bound of the exported (baked, rewritten) function's own instruction
list (:mod:`rpgeom.compile.float_error`; it covers the libm functions). The manifest's
figures are checked against the firmware: its worst-case stack is at least the painted
stack of every call, its code size at least the largest function body the object holds.

Needs Debian's ``gcc-arm-none-eabi``, ``libnewlib-arm-none-eabi`` and ``qemu-system-arm``
(``.ci/run`` installs them). Without them the tests skip with that reason, unless
``RPGEOM_REQUIRE_FIRMWARE=1`` (set by CI), where a missing tool is a failure.
"""

from __future__ import annotations

import os
import re
import subprocess

import numpy as np
import pytest
from firmware_build import (
    BOARD,
    HERE,
    MISSING,
    ROOT,
    TARGET,
    build,
    costs,
    export,
    floats,
    harness_cases,
    outputs,
    rpgeom_cli,
    run,
    symbols,
)

import rpgeom
from rpgeom.compile.c_output import prepare_function
from rpgeom.compile.float_error import running_error_bound
from rpgeom.compile.rewrite import cancellation_rewrites
from rpgeom.compile.target import bake_parameters
from rpgeom.io.system_file import load_system

if MISSING and os.environ.get("RPGEOM_REQUIRE_FIRMWARE") == "1":
    raise RuntimeError(f"RPGEOM_REQUIRE_FIRMWARE=1 but {', '.join(MISSING)} not on PATH")
pytestmark = pytest.mark.skipif(
    bool(MISSING), reason=f"{', '.join(MISSING)} not installed (apt-get install "
    "gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)")

N_STEPS = 400
UNDERFLOW = 2.0 ** -149
SAFETY = 2.0
U32 = 2.0 ** -24
TRIG_LOG = ROOT / "tests" / "data" / "system_files" / "trig_log_body.toml"


def exported_as_in_c(system, fun):
    """The function as the export writes it: parameters baked, log(1+x) rewritten."""
    baked = bake_parameters(fun, {"p": system.parameter_vector})
    return cancellation_rewrites(prepare_function(baked.name(), baked))[0]


def assert_within_bound(name, fun, args, got):
    values, bounds = running_error_bound(fun, args)
    value, bound = np.concatenate(values), np.concatenate(bounds)
    assert got.size == value.size, name
    assert np.all(np.isfinite(got)), name
    tol = SAFETY * bound + fun.n_instructions() * UNDERFLOW
    worst = np.max(np.abs(got - value) - tol)
    assert worst <= 0, f"{name}: firmware outside the float bound by {worst:g}"


# ------------------------------------------------------------ the heavy-top example


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    """Export, build (the example's Makefile) and run the heavy-top firmware twice."""
    root = tmp_path_factory.mktemp("example")
    gen, build_dir = root / "gen", root / "build"
    manifest = export(gen, "heavy_top")
    make = subprocess.run(["make", "-C", str(BOARD), f"GEN={gen}", f"BUILD={build_dir}"],
                          capture_output=True, text=True, timeout=300)
    assert make.returncode == 0, make.stdout + make.stderr
    elf = build_dir / "firmware.elf"
    return {"out": run(elf), "again": run(elf), "gen": gen, "build": build_dir, "elf": elf,
            "manifest": manifest}


def test_example_runs_converges_and_conserves_energy(example):
    out = example["out"]
    assert re.search(rf"^steps {N_STEPS}$", out, re.M)
    assert re.search(r"^unconverged steps 0$", out, re.M)
    drift = float(re.search(r"^relative energy drift 0x[0-9a-f]+ (\S+)$", out, re.M).group(1))
    # H is quadratic, so the implicit midpoint rule conserves it up to the Newton
    # truncation (negligible) and rounding: each stored float state moves H by at most
    # about 4u|H|, so N steps stay within N * 4u even if every rounding added up.
    assert abs(drift) <= N_STEPS * 4 * U32


def _calls(out):
    return [(m.group(1), floats(m.group(2)), floats(m.group(3))) for m in re.finditer(
        r"^call (\w+) in ([0-9a-fx ]+) \| out ([0-9a-fx ]+)$", out, re.M)]


def test_every_logged_call_within_the_single_precision_bound(example):
    top = rpgeom.systems.get("heavy_top")
    funs = top.export_functions()
    calls = _calls(example["out"])
    assert {name for name, _, _ in calls} == {"invariants", "torque", "step_midpoint"}
    assert len(calls) >= 2 * (N_STEPS // 40) + 2
    p = top.parameter_vector  # logged calls omit p: the baked code never reads it
    for name, ins, outs in calls:
        fun = exported_as_in_c(top, funs[name])
        if name == "torque":
            args = [ins[:3], ins[3:6], p]
        elif name == "step_midpoint":
            args = [ins[:6], p, ins[6:]]
        else:
            args = [ins, p]
        assert_within_bound(name, fun, args, outs)


def test_no_double_precision_and_no_allocation(example):
    names = set(symbols(example["elf"]))
    assert not [n for n in names if n.startswith("__aeabi_d")], names
    assert not {"malloc", "free", "calloc", "realloc", "_sbrk", "_malloc_r"} & names


def test_instruction_counts_reported_deterministic_and_stack_within_manifest(example):
    measured = example["manifest"]["target"]["measured"]["functions"]
    got = costs(example["out"])
    suffixes = [f["suffix"] for f in example["manifest"]["functions"].values()]
    assert sorted(got) == sorted(suffixes)
    assert got == costs(example["again"])  # -icount: the same count on every run
    for suffix, (instructions, stack) in got.items():
        entry = measured[f"heavy_top_{suffix}_eval"]
        assert 0 < instructions and stack <= entry["stack_bytes"], (suffix, entry)
    assert got["torque"][0] < got["step_midpoint"][0]
    assert measured["heavy_top_torque_eval"]["code_bytes"] <= 2048
    assert measured["heavy_top_torque_eval"]["stack_bytes"] <= 256


# ------------------------------------------------------------ every system, generic harness

SOURCES = [*rpgeom.systems.names(), "trig_log_body"]


def _system(name):
    return load_system(TRIG_LOG) if name == "trig_log_body" else rpgeom.systems.get(name)


def _point(system):
    base = np.array([0.9, -0.4, 1.3, 0.2, 0.7, -0.5, 0.6, -0.8])
    return base[: system.dim]


def _cases(system):
    """``(label, suffix, [inputs])`` of the harness: every function on one point; for the
    log system also the invariants at |L|^2 = 1e-6, where log(1 + |L|^2) cancels."""
    z, p, dt = _point(system), system.parameter_vector, np.array([0.05])
    cases = []
    for suffix, f in system.export_functions().items():
        by_name = {"z": z, "p": p, "dt": dt, **{b: z[list(idx)]
                                                for b, idx in system.blocks.items()}}
        cases.append((suffix, suffix, [by_name[f.name_in(i)] for i in range(f.n_in())]))
    if system.name == "trig_log_body":
        small = np.array([6e-4, -7e-4, 3e-4])
        cases.append(("invariants_small", "invariants", [small, p]))
    return cases


@pytest.fixture(scope="module", params=SOURCES)
def harness(request, tmp_path_factory):
    name = request.param
    root = tmp_path_factory.mktemp(f"harness_{name}")
    system = _system(name)
    manifest = export(root / "gen", *(["--file", str(TRIG_LOG)] if name == "trig_log_body"
                                      else [name]))
    cases = _cases(system)
    (root / "build").mkdir()
    harness_cases(manifest, [(label, f"{manifest['c_name']}_{suffix}", np.concatenate(args))
                             for label, suffix, args in cases], root / "build" / "cases.h")
    elf = build(root / "gen", root / "build", [HERE / "harness.c"])
    return {"system": system, "manifest": manifest, "cases": cases, "out": run(elf),
            "build": root / "build", "gen": root / "gen"}


def test_every_function_on_the_board_within_the_float_bound(harness):
    system, got = harness["system"], outputs(harness["out"])
    funs = system.export_functions()
    for label, suffix, args in harness["cases"]:
        assert_within_bound(label, exported_as_in_c(system, funs[suffix]), args, got[label])
    if system.name == "trig_log_body":
        # Defect: log(1 + |L|^2) in float lost |L|^2 ~ 1e-6 almost entirely (1 + 1e-6
        # rounds to a neighbour of 1: ~5% error); exported as log1p it is within ulps.
        k = list(system.invariant_names).index("log_1_L2")
        small = dict((label, args) for label, _, args in harness["cases"])["invariants_small"][0]
        exact = np.log1p(np.sum(small.astype(np.float32).astype(float) ** 2))
        assert abs(got["invariants_small"][k] - exact) <= 8 * U32 * exact


def test_manifest_stack_covers_the_painted_stack_and_code_the_bodies(harness):
    cname = harness["manifest"]["c_name"]
    measured = harness["manifest"]["target"]["measured"]["functions"]
    got = costs(harness["out"])
    assert sorted(got) == sorted(label for label, _, _ in harness["cases"])
    for label, suffix, _ in harness["cases"]:
        entry = measured[f"{cname}_{suffix}"]
        assert got[label][1] <= entry["stack_bytes"], (label, got[label], entry)
    # Defect: GCC clones the static body (casadi_f6.constprop.0); the manifest measured
    # the 6-byte wrapper. Every function's code holds at least its largest body.
    obj = harness["build"] / f"{cname}.o"
    sizes = symbols(obj)
    body = max(v for k, v in sizes.items() if re.match(rf"{cname}_f\d+(\.|$)", k))
    assert measured[f"{cname}_step_midpoint"]["code_bytes"] >= body


def test_manifest_lists_the_library_and_its_cost(harness):
    """Defect: libm was left out of the manifest. Its figures are for the linked image."""
    m = harness["manifest"]["target"]
    measured = m["measured"]
    assert {"-fno-math-errno", "-ffunction-sections", "-fdata-sections"} <= set(m["cflags"])
    assert "-Wl,--gc-sections" in m["ldflags"]
    library = measured["library"]
    for name, entry in measured["functions"].items():
        assert set(entry["library_symbols"]) <= set(library), name
        assert entry["code_bytes"] >= sum(library[s] for s in entry["library_symbols"]), name
    inv = measured["functions"][f"{harness['manifest']['c_name']}_invariants"]
    if harness["system"].name == "trig_log_body":
        assert {"log1pf", "sinf", "cosf", "tanf", "expf", "powf", "acosf"} <= set(library)
        assert "log1pf" in inv["library_symbols"]
        assert inv["stack_bytes"] > 0  # the library's frames count
    else:  # -fno-math-errno: sqrt is the vsqrt.f32 instruction, no library at all
        assert measured["undefined_symbols"] == [] and inv["library_symbols"] == []
    assert measured["double_precision_helpers"] == [] and measured["recursive"] == []


def test_cli_refuses_a_target_compile_error_in_one_line_and_writes_nothing(tmp_path, capsys):
    """Defect: a CompilationError reached the user as a Python traceback."""
    from dataclasses import replace

    from rpgeom.app.cli import main
    from rpgeom.compile import target as target_module

    broken = replace(TARGET, cflags=(*TARGET.cflags, "-include", "no/such/header.h"))
    saved = target_module.TARGETS["cortex-m4f"]
    target_module.TARGETS["cortex-m4f"] = broken
    try:
        code = main(["codegen", "heavy_top", "--target", "cortex-m4f", "--out",
                     str(tmp_path / "o")])
    finally:
        target_module.TARGETS["cortex-m4f"] = saved
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "does not compile for cortex-m4f" in err, err
    assert "no/such/header.h" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_trig_system_compiles_through_the_cli_with_float_math(tmp_path):
    """Defect: <tgmath.h> on newlib pulled csinl & co and nothing with sin compiled."""
    r = rpgeom_cli("codegen", "--file", str(TRIG_LOG), "--target", "cortex-m4f", "--out",
                   str(tmp_path))
    assert r.returncode == 0 and r.stderr == "", r.stderr
    text = (tmp_path / "trig_log_body.c").read_text()
    assert "<tgmath.h>" not in text and "#include <math.h>" in text
    for f in ("sinf(", "cosf(", "tanf(", "expf(", "sinhf(", "coshf(", "tanhf(", "acosf(",
              "powf(", "log1pf("):
        assert f in text, f
    assert not re.search(r"(?<![\w.])(sin|cos|exp|pow|log1p)\(", text)


def test_docs_figures_are_the_generated_ones(example):
    """Defect: docs/embedded.rst quoted stale, hand-typed heavy-top figures."""
    from rpgeom.compile.figures import BEGIN, END, figures_table

    table = figures_table(example["manifest"], {k: v[0] for k, v in costs(example["out"]).items()})
    doc = (ROOT / "docs" / "embedded.rst").read_text()
    block = doc[doc.index(BEGIN) + len(BEGIN):doc.index(END)].strip()
    assert block == table.strip(), (
        "docs/embedded.rst is stale: run PYTHONPATH=.:systems python "
        "tests/firmware/update_docs_figures.py")
