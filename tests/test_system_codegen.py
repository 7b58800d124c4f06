"""C export of every registered system: -Werror clean, and equal to the sympy equations.

The generated C is compiled with the strict flags the export promises, loaded back, and
each function is compared with an independent evaluation: the exact sympy equations of
motion (lambdified with numpy), not the CasADi graph the C was generated from.
"""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
import sympy
from helpers import cached_system

import rpgeom.systems as systems
from rpgeom.compile.codegen import compile_shared, load
from rpgeom.dynamics.export import with_residual
from rpgeom.dynamics.steps import midpoint_unrolled_step

GCC = shutil.which("gcc")
pytestmark = pytest.mark.skipif(GCC is None, reason="no C compiler (gcc) on PATH")
STRICT = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]


def _states(system, rng, n=50):
    """Random states inside the system's domain."""
    out = []
    while len(out) < n:
        z = rng.uniform(-2, 2, system.dim)
        try:
            system.check_state(z)
        except ValueError:
            continue
        out.append(z)
    return out


@pytest.fixture(scope="module", params=sorted(systems.names()))
def exported(request, tmp_path_factory):
    system = cached_system(request.param)
    d = tmp_path_factory.mktemp(request.param)
    paths = system.codegen(d)
    c_file = next(p for p in paths if p.suffix == ".c")
    for precision in ("double",):
        r = subprocess.run([GCC, *STRICT, "-c", str(c_file), "-o", str(d / "obj.o")],
                           capture_output=True, text=True)
        assert r.returncode == 0, f"{precision}: {r.stderr}"
    so = compile_shared(paths)
    return system, so


def test_single_precision_export_is_werror_clean(tmp_path):
    system = systems.get("heavy_top")
    paths = system.codegen(tmp_path, precision="single")
    c_file = next(p for p in paths if p.suffix == ".c")
    r = subprocess.run([GCC, *STRICT, "-c", str(c_file), "-o", str(tmp_path / "o.o")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_rhs_in_c_equals_sympy_equations(exported):
    system, so = exported
    f_c = load(so, f"{system.name}_rhs")
    syms = list(system.coords) + list(system.parameter_symbols)
    f_sym = sympy.lambdify(syms, system.equations, "numpy")
    rng = np.random.default_rng(1)
    p = system.parameter_vector
    for z in _states(system, rng):
        ref = np.array(f_sym(*z, *p), dtype=float)
        got = np.asarray(f_c(z, p)).reshape(-1)
        # 1e-12 relative to the largest term of the vector field (cancellation-safe)
        assert np.allclose(got, ref, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(ref).max()))


def test_jacobian_in_c_against_finite_differences(exported):
    system, so = exported
    j_c = load(so, f"{system.name}_jac")
    f_c = load(so, f"{system.name}_rhs")
    p = system.parameter_vector
    rng = np.random.default_rng(2)

    def f(x: np.ndarray) -> np.ndarray:
        return np.asarray(f_c(x, p)).ravel()

    for z in _states(system, rng, 10):
        jac = np.asarray(j_c(z, p))
        h = 1e-6
        fd = np.column_stack([(f(z + h * e) - f(z - h * e)) / (2 * h) for e in np.eye(system.dim)])
        # central differences: truncation O(h^2 |f'''|), rounding O(eps |f| / h) ~ 1e-9
        assert np.allclose(jac, fd, rtol=1e-6, atol=1e-7)


def test_invariants_and_parts_in_c(exported):
    system, so = exported
    inv_c = load(so, f"{system.name}_invariants")
    ham_c = load(so, f"{system.name}_hamiltonian_field")
    dis_c = load(so, f"{system.name}_dissipative_field")
    p = system.parameter_vector
    syms = list(system.coords) + list(system.parameter_symbols)
    inv_exprs = [system.hamiltonian, system.entropy if system.entropy is not None else 0,
                 *system.casimirs.values()]
    inv_sym = sympy.lambdify(syms, inv_exprs, "numpy")
    ham_sym = sympy.lambdify(syms, system.hamiltonian_field, "numpy")
    rng = np.random.default_rng(3)
    for z in _states(system, rng, 20):
        got = np.array([float(v) for v in inv_c(z, p)])
        assert np.allclose(got, np.array(inv_sym(*z, *p), float), rtol=1e-12, atol=1e-12)
        h = np.asarray(ham_c(z, p)).ravel()
        d = np.asarray(dis_c(z, p)).ravel()
        assert np.allclose(h, np.array(ham_sym(*z, *p), float), rtol=1e-12, atol=1e-12)
        # the two parts add up to the full vector field
        full = np.asarray(load(so, f"{system.name}_rhs")(z, p)).ravel()
        assert np.allclose(h + d, full, rtol=1e-13, atol=1e-13)


def test_steps_in_c_reproduce_python_steps(exported):
    system, so = exported
    steps = system.step_functions()
    p = system.parameter_vector
    rng = np.random.default_rng(4)
    for name in ("step_rk4", "step_midpoint"):
        c = load(so, f"{system.name}_{name}")
        for z in _states(system, rng, 10):
            a = [np.asarray(x).ravel() for x in _outputs(c(z, p, 0.01))]
            b = [np.asarray(x).ravel() for x in _outputs(steps[name](z, p, 0.01))]
            assert len(a) == len(b) == (2 if name == "step_midpoint" else 1)
            for x, y in zip(a, b, strict=True):
                assert np.allclose(x, y, rtol=1e-13, atol=1e-13)
        if name == "step_midpoint":  # (z_next, residual): a converged step, small residual
            assert 0 <= float(a[1][0]) <= 1e-12


def _outputs(result):
    return result if isinstance(result, tuple) else (result,)


def test_midpoint_residual_is_the_midpoint_equation():
    """The exported step's residual output, recomputed from its own z_next."""
    system = systems.get("rigid_body")
    step = system.step_functions()["step_midpoint"]
    p, z, dt = system.parameter_vector, np.array([1.0, 0.5, 0.2]), 0.3
    z1, residual = (np.asarray(x).ravel() for x in step(z, p, dt))
    r = z1 - z - dt * np.asarray(system.rhs((z + z1) / 2, p)).ravel()
    assert float(residual[0]) == pytest.approx(np.abs(r).sum() / (1 + np.abs(z1).sum()),
                                               rel=1e-12, abs=1e-18)
    # one Newton iteration from z leaves a residual orders above four iterations' residual
    one = with_residual(midpoint_unrolled_step(system.rhs, system.jac, 1), system.rhs)
    assert float(one(z, p, dt)[1]) > 1e3 * max(float(residual[0]), 1e-16)


def test_controls_in_c_equal_the_dissipative_block(exported):
    system, so = exported
    p = system.parameter_vector
    rng = np.random.default_rng(5)
    for name, block in system.controls.items():
        c = load(so, f"{system.name}_{name}")
        idx = list(system.blocks[block])
        for z in _states(system, rng, 20):
            ins = [z[list(system.blocks[b])] for b in system.blocks]
            got = np.asarray(c(*ins, p)).ravel()
            ref = np.asarray(system.dissipative_field_function(z, p)).ravel()[idx]
            assert np.allclose(got, ref, rtol=1e-13, atol=1e-13)


def test_heavy_top_exports_a_torque_of_L_and_Gamma():
    system = systems.get("heavy_top")
    f = system.control_function("torque")
    assert f.name_in() == ["L", "Gamma", "p"] and f.size_out(0) == (3, 1)
    # the torque does no work: omega . torque = 0 (energy conserving), at random states
    rng = np.random.default_rng(6)
    for _ in range(20):
        z = rng.normal(size=6)
        tau = np.asarray(f(z[:3], z[3:], system.parameter_vector)).ravel()
        omega = z[:3] / np.array([1.0, 1.0, 2.0])
        assert abs(omega @ tau) < 1e-12 * max(1.0, np.abs(tau).max())


@pytest.mark.parametrize("blocks, controls, fragment", [
    ({"L": (0, 1, 2), "Gamma": (3, 4)}, {}, "cover the indices"),
    ({"L": (0, 1, 2), "Gamma": (2, 3, 4, 5)}, {}, "cover the indices"),
    ({"L": (0, 1, 2), "Gamma": (3, 4, 5)}, {"torque": "X"}, "unknown state block 'X'"),
])
def test_bad_blocks_and_controls_are_refused(blocks, controls, fragment):
    from dataclasses import replace

    base = systems.get("heavy_top")
    with pytest.raises(ValueError, match=fragment):
        replace(base, blocks=blocks, controls=controls)


# ------------------------------------------------ baking, missing tools, the float bound


@pytest.mark.parametrize("flags", [["--target", "cortex-m4f"], ["--bake"]])
def test_a_non_finite_baked_constant_is_refused_naming_the_parameter(tmp_path, capsys, flags):
    """Defect: I1 = 1e-320 (subnormal) baked 1/I1 = inf into the C, exit 0."""
    from rpgeom.app.cli import main

    out = tmp_path / "o"
    code = main(["codegen", "heavy_top", *flags, "--set", "I1=1e-320", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "I1 = 1e-320" in err, err
    assert not out.exists()


def test_baking_names_the_parameter_whose_folded_constant_overflows():
    import casadi as ca

    from rpgeom.compile.target import bake_parameters

    x, p = ca.SX.sym("x"), ca.SX.sym("p", 2)
    f = ca.Function("f", [x, p], [x / (p[0] * p[0]) + p[1]], ["x", "p"], ["y"])
    with pytest.raises(ValueError, match=r"cannot bake a = 1e-200 into f"):
        bake_parameters(f, {"p": [1e-200, 2.0]}, {"p": ["a", "b"]})
    baked = bake_parameters(f, {"p": [1e-100, 2.0]}, {"p": ["a", "b"]})
    assert baked.name_in() == ["x", "p"]  # the layout does not change with baking
    assert float(baked(3.0, [0.0, 0.0])) == pytest.approx(3e200 + 2.0)


def test_a_missing_cross_compiler_is_a_warning_not_silence(tmp_path, capsys, monkeypatch):
    """Defect: without arm-none-eabi-gcc the files were written unchecked, silently."""
    from dataclasses import replace

    from rpgeom.app.cli import main
    from rpgeom.compile import target as target_module

    tgt = target_module.TARGETS["cortex-m4f"]
    monkeypatch.setitem(target_module.TARGETS, "cortex-m4f",
                        replace(tgt, compiler="rpgeom-no-such-gcc"))
    code = main(["codegen", "rigid_body", "--target", "cortex-m4f", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 0
    assert "warning" in err and "not compiled for cortex-m4f" in err, err
    manifest = (tmp_path / "manifest.json").read_text()
    assert '"skipped"' in manifest


def test_log_of_one_plus_is_exported_as_log1p_and_the_bound_covers_libm(tmp_path):
    """Defect: log(1 + x) lost x in float and the running bound did not cover log."""
    import json

    import casadi as ca

    from rpgeom.compile.codegen import export_c
    from rpgeom.compile.float_error import running_error_bound, uncovered_outputs

    x = ca.SX.sym("x", 2)
    f = ca.Function("f", [x], [ca.log(1 + x[0] ** 2 + x[1]), ca.sin(x[0]) * ca.exp(x[1]),
                               ca.erf(x[0])], ["x"], ["a", "b", "c"])
    export_c("lg", {"f": f}, tmp_path, metadata={}, precision="single")
    entry = json.loads((tmp_path / "manifest.json").read_text())["functions"]["lg_f"]
    assert entry["rewrites"] == {"log(1+x) -> log1p(x)": 1}
    assert entry["error_bound_uncovered"] == {"c": ["erf"]}
    assert "log1pf(" in (tmp_path / "lg.c").read_text()
    assert uncovered_outputs(f) == {"c": ["erf"]}
    # the bound of log(1 + x) at x = 1e-6: the rounding of 1 + x (u) over the result
    # (~1e-6) is a relative error near 6%: covered, and visibly large
    g = ca.Function("g", [x], [ca.log(1 + x[0])])
    (value,), (bound,) = running_error_bound(g, [[1e-6, 0.0]])
    assert 0.03 < bound[0] / value[0] < 0.1
    h = ca.Function("h", [x], [ca.sin(x[0]) + ca.tan(x[1])])
    (value,), (bound,) = running_error_bound(h, [[0.5, 0.3]])
    assert 0 < bound[0] < 1e-6


def test_named_entry_point_parameters_are_c_identifiers():
    from rpgeom.compile.c_api import c_parameter_names

    assert c_parameter_names(["z", "p", "Gamma^2", "Gamma.L", "w", "int", "Gamma_2", "2x"]) \
        == ["z", "p", "Gamma_2", "Gamma_L", "w_", "int_", "Gamma_2_", "_2x"]


def test_microcontroller_export_is_cut_down_to_its_api(tmp_path):
    """Two global functions per exported function, both prefixed; no ABI macro, no
    CasADi boilerplate, no ## prefix machinery, no null tests, one declarator per
    declaration (the cheap classes of cppcheck's MISRA C:2012 findings: 20.10, 12.3)."""
    import re
    import warnings

    system = systems.get("heavy_top")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # without the cross compiler: "not compiled"
        system.codegen(tmp_path, target="cortex-m4f")
    c = (tmp_path / "heavy_top.c").read_text()
    h = (tmp_path / "heavy_top.h").read_text()
    suffixes = list(system.export_functions())
    public = re.findall(r"^(?:CASADI_SYMBOL_EXPORT )?int (\w+)\(", c, re.M)
    assert sorted(public) == sorted([f"heavy_top_{s}" for s in suffixes]
                                    + [f"heavy_top_{s}_eval" for s in suffixes])
    for text in (c, h):
        assert "casadi_real" not in text and "casadi_int" not in text
        assert "##" not in text and "CASADI_PREFIX" not in text
        assert not re.search(r"_(checkout|release|incref|decref|sparsity_in|work)\(", text)
    assert "arg[0]?" not in c and "!=0) res" not in c
    assert not re.search(r"^ +float \w+, ", c, re.M)
    assert "#define HEAVY_TOP_P_DEFAULTS {1.0f, 2.0f, 1.0f, 0.1f}" in h
    assert "int heavy_top_torque(const float *const *arg, float *const *res," in h
