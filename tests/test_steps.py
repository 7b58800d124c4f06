"""Tests of rpgeom.dynamics.steps: RK4 and unrolled-Newton implicit midpoint as SX graphs.

The two test systems (metriplectic heavy top and free rigid body) are built directly
in CasADi in tests/helpers.py, shared with tests/test_codegen.py and
tests/test_compiled.py so that all three files test the same expressions.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from helpers import (
    HEAVY_TOP_P,
    HEAVY_TOP_Z0,
    RIGID_BODY_P,
    RIGID_BODY_Z0,
    heavy_top,
    random_points,
    reference,
    rigid_body,
    run_steps,
)

from rpgeom.dynamics.steps import midpoint_unrolled_step, rk4_step

SYSTEMS = {
    "heavy_top": (heavy_top, HEAVY_TOP_Z0, HEAVY_TOP_P),
    "rigid_body": (rigid_body, RIGID_BODY_Z0, RIGID_BODY_P),
}


@pytest.fixture(params=sorted(SYSTEMS), scope="module")
def case(request):
    build, z0, p = SYSTEMS[request.param]
    return build(), z0, p


def _convergence_ratio(step, system, z0, p, t_end, n):
    ref = reference(system, z0, p, t_end)
    e1 = np.linalg.norm(run_steps(step, z0, p, t_end / n, n) - ref)
    e2 = np.linalg.norm(run_steps(step, z0, p, t_end / (2 * n), 2 * n) - ref)
    # Stay well above the reference's own error, else the ratio is meaningless.
    assert e2 > 1e-10
    return e1 / e2


def test_rk4_is_fourth_order(case):
    system, z0, p = case
    step = rk4_step(system["functions"]["rhs"])
    assert step.name_in() == ["z", "p", "dt"] and step.name_out() == ["z_next"]
    assert step.is_a("SXFunction")
    ratio = _convergence_ratio(step, system, z0, p, t_end=2.0, n=40)
    assert 14.0 < ratio < 18.0, ratio


def test_midpoint_is_second_order(case):
    system, z0, p = case
    f = system["functions"]
    step = midpoint_unrolled_step(f["rhs"], f["jac"], newton_iterations=4)
    ratio = _convergence_ratio(step, system, z0, p, t_end=2.0, n=100)
    assert 3.7 < ratio < 4.3, ratio


def _invariants(system, z, p):
    return {k: float(v) for k, v in system["functions"]["invariants"].call(
        {"z": z, "p": p}).items()}


@pytest.mark.parametrize("dt", [0.01, 0.05])
def test_midpoint_conserves_quadratic_invariants_per_step(dt):
    """H and |Gamma|^2 are quadratic first integrals, conserved by the exact midpoint root."""
    system = heavy_top()
    f = system["functions"]
    step = midpoint_unrolled_step(f["rhs"], f["jac"], newton_iterations=4)
    zs, ps = random_points(system, 50, seed=1)
    worst = {"H": 0.0, "C1": 0.0}
    for z, p in zip(zs, ps, strict=True):
        before = _invariants(system, z, p)
        after = _invariants(system, step(z, p, dt), p)
        for k in worst:
            scale = max(abs(before[k]), 1.0)
            worst[k] = max(worst[k], abs(after[k] - before[k]) / scale)
    assert worst["H"] < 1e-13 and worst["C1"] < 1e-13, worst


def test_midpoint_trajectory_drift_and_dissipation():
    system = heavy_top()
    f = system["functions"]
    step = midpoint_unrolled_step(f["rhs"], f["jac"], newton_iterations=4)
    z = run_steps(step, HEAVY_TOP_Z0, HEAVY_TOP_P, 0.01, 500)
    before = _invariants(system, HEAVY_TOP_Z0, HEAVY_TOP_P)
    after = _invariants(system, z, HEAVY_TOP_P)
    assert abs(after["H"] - before["H"]) < 1e-12 * abs(before["H"])
    assert abs(after["C1"] - before["C1"]) < 1e-12 * abs(before["C1"])
    # Gamma.L is the entropy Casimir: lam > 0 makes it grow.
    assert after["C2"] > before["C2"] + 1e-3


def test_conservation_depends_on_newton_convergence():
    """One Newton iteration is not the midpoint root: the energy error is visible."""
    system = heavy_top()
    f = system["functions"]
    coarse = midpoint_unrolled_step(f["rhs"], f["jac"], newton_iterations=1)
    fine = midpoint_unrolled_step(f["rhs"], f["jac"], newton_iterations=6)
    dt = 0.1
    h0 = _invariants(system, HEAVY_TOP_Z0, HEAVY_TOP_P)["H"]
    err = {}
    for key, step in (("coarse", coarse), ("fine", fine)):
        err[key] = abs(_invariants(system, step(HEAVY_TOP_Z0, HEAVY_TOP_P, dt),
                                   HEAVY_TOP_P)["H"] - h0) / abs(h0)
    assert err["fine"] < 1e-14
    assert err["coarse"] > 1e3 * max(err["fine"], 1e-16)


def test_midpoint_root_residual():
    system = heavy_top()
    f = system["functions"]
    step = midpoint_unrolled_step(f["rhs"], f["jac"], newton_iterations=4)
    z0, p, dt = HEAVY_TOP_Z0, HEAVY_TOP_P, 0.05
    z1 = np.array(step(z0, p, dt)).ravel()
    residual = z1 - z0 - dt * np.array(f["rhs"]((z0 + z1) / 2, p)).ravel()
    assert np.linalg.norm(residual) < 1e-14 * np.linalg.norm(z0)


def test_step_rejects_bad_input():
    system = rigid_body()
    f = system["functions"]
    with pytest.raises(ValueError, match="newton_iterations"):
        midpoint_unrolled_step(f["rhs"], f["jac"], newton_iterations=0)
    with pytest.raises(TypeError):
        rk4_step(lambda z, p: z)
    with pytest.raises(ValueError, match="jac"):
        midpoint_unrolled_step(f["rhs"], f["rhs"])


def test_mx_rhs_is_expanded():
    system = rigid_body()
    rhs = system["functions"]["rhs"]
    z, p = ca.MX.sym("z", 3), ca.MX.sym("p", 4)
    rhs_mx = ca.Function("rhs_mx", [z, p], [rhs(z, p)])
    a = rk4_step(rhs)(RIGID_BODY_Z0, RIGID_BODY_P, 0.1)
    b = rk4_step(rhs_mx)(RIGID_BODY_Z0, RIGID_BODY_P, 0.1)
    assert np.array_equal(np.array(a), np.array(b))


# ------------------------------------------------ one method vocabulary (simulate and batch)


def test_method_table_names_each_algorithm_once():
    from rpgeom.dynamics.solvers import SOLVERS, as_solver

    batch = {n for n, c in SOLVERS.items() if c.batch}
    assert batch == {"rk4", "erk", "midpoint_unrolled"}
    assert len({c.meaning for c in SOLVERS.values()}) == len(SOLVERS)
    assert all(as_solver(n).name == n for n in SOLVERS)
    with pytest.raises(ValueError, match="simulate only"):
        as_solver("midpoint").require_batch()
    with pytest.raises(ValueError, match="unknown method 'rk5'.*midpoint_unrolled"):
        as_solver("rk5")


@pytest.mark.parametrize("method", ["rk4", "midpoint_unrolled"])
def test_a_method_name_means_the_same_in_simulate_and_in_batches(method):
    """Same name, same step, same grid: simulate and simulate_batch agree to rounding."""
    from rpgeom import simulate_batch, systems
    from rpgeom.dynamics.status import COMPLETED, NOT_CONVERGED

    top = systems.get("heavy_top", entropy="linear")
    z0 = np.array([1.0, 0.0, 4.2, 1.0, 0.0, 2.8])
    traj = top.simulate(z0, 2.0, method=method, dt=0.01, n_out=10)
    assert traj.status == COMPLETED and traj.stats["dt"] == pytest.approx(0.01)
    batch = simulate_batch(top, z0[None, :], 2.0, method=method, dt=0.01, n_samples=10,
                           compile=False)
    assert batch.status[0] == NOT_CONVERGED  # completed, still moving at t = 2
    np.testing.assert_allclose(batch.samples[0], traj.z, rtol=1e-12, atol=1e-13)


def test_midpoint_unrolled_in_simulate_conserves_quadratic_invariants():
    from rpgeom import systems

    top = systems.get("heavy_top", entropy="linear")
    traj = top.simulate([1.0, 0.0, 4.2, 1.0, 0.0, 2.8], 20.0, method="midpoint_unrolled",
                        dt=0.01, n_out=20)
    assert traj.ok and traj.stats["newton_iterations"] == 4
    assert traj.drift("H", relative=True) < 1e-12
    assert traj.drift("Gamma^2", relative=True) < 1e-12
