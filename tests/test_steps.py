"""Tests of rpgeom.dynamics.steps: RK4 and unrolled-Newton implicit midpoint as SX graphs.

This file also defines the two test systems (metriplectic heavy top and free
rigid body) built directly in CasADi; tests/test_codegen.py and
tests/test_compiled.py import them from here so that all three files test the
same expressions.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rpgeom.dynamics.steps import midpoint_step, rk4_step

# Figure-1 initial state and parameters of the heavy top: L, Gamma; (I1, I3, xi, lam).
HEAVY_TOP_Z0 = np.array([1.0, 0.0, 4.2, 1.0, 0.0, 2.8])
HEAVY_TOP_P = np.array([1.0, 2.0, 1.0, 0.1])
RIGID_BODY_Z0 = np.array([1.0, 0.5, 2.0])
RIGID_BODY_P = np.array([1.0, 2.0, 3.0, 0.05])


def _system(name, z, p, zdot_h, zdot_d, invariants, state, parameters):
    """The function set of a system, as documented for rpgeom systems: inputs (z, p)."""
    zdot = zdot_h + zdot_d
    io = (["z", "p"],)
    inv_names = list(invariants)
    return {
        "name": name,
        "state": state,
        "parameters": parameters,
        "functions": {
            "rhs": ca.Function("rhs", [z, p], [zdot], *io, ["zdot"]),
            # "jac" itself is a reserved CasADi function name.
            "jac": ca.Function("jacobian", [z, p], [ca.densify(ca.jacobian(zdot, z))], *io, ["J"]),
            "hamiltonian_part": ca.Function("ham", [z, p], [zdot_h], *io, ["zdot_H"]),
            "dissipative_part": ca.Function("dis", [z, p], [zdot_d], *io, ["zdot_D"]),
            "invariants": ca.Function(
                "invariants", [z, p], [invariants[k] for k in inv_names], *io, inv_names
            ),
        },
    }


def heavy_top():
    r"""Metriplectic heavy top, z = (L, Gamma), p = (I1, I3, xi, lam).

    omega = (L1/I1, L2/I1, L3/I3), C(x) = lam x with x = Gamma.L, and
    dL/dt = L x omega + xi (G2, -G1, 0) + lam (|omega|^2 Gamma - (omega.Gamma) omega),
    dGamma/dt = Gamma x omega.
    """
    z = ca.SX.sym("z", 6)
    p = ca.SX.sym("p", 4)
    L, G = z[0:3], z[3:6]
    i1, i3, xi, lam = p[0], p[1], p[2], p[3]
    w = ca.vertcat(L[0] / i1, L[1] / i1, L[2] / i3)
    dl_h = ca.cross(L, w) + xi * ca.vertcat(G[1], -G[0], 0)
    dl_d = lam * (ca.dot(w, w) * G - ca.dot(w, G) * w)
    zdot_h = ca.vertcat(dl_h, ca.cross(G, w))
    zdot_d = ca.vertcat(dl_d, ca.SX.zeros(3))
    H = 0.5 * (L[0] ** 2 / i1 + L[1] ** 2 / i1 + L[2] ** 2 / i3) + xi * G[2]
    inv = {"H": H, "S": lam * ca.dot(G, L), "C1": ca.dot(G, G), "C2": ca.dot(G, L)}
    return _system(
        "heavy_top", z, p, zdot_h, zdot_d, inv,
        ["L1", "L2", "L3", "G1", "G2", "G3"], ["I1", "I3", "xi", "lam"],
    )


def rigid_body():
    r"""Free rigid body with double-bracket dissipation, z = L, p = (I1, I2, I3, lam).

    dL/dt = L x omega + lam (|omega|^2 L - (omega.L) omega); H conserved, |L|^2 grows.
    """
    z = ca.SX.sym("z", 3)
    p = ca.SX.sym("p", 4)
    w = z / p[0:3]
    zdot_h = ca.cross(z, w)
    zdot_d = p[3] * (ca.dot(w, w) * z - ca.dot(w, z) * w)
    inv = {"H": 0.5 * ca.dot(z, w), "S": p[3] * ca.dot(z, z), "C1": ca.dot(z, z)}
    return _system("rigid_body", z, p, zdot_h, zdot_d, inv, ["L1", "L2", "L3"],
                   ["I1", "I2", "I3", "lam"])


def random_points(system, count, seed):
    """Random states and physically sensible parameters (positive inertias, |lam| small)."""
    rng = np.random.default_rng(seed)
    n = len(system["state"])
    zs = rng.normal(size=(count, n)) * 2
    ps = rng.uniform(0.5, 3.0, size=(count, 4))
    ps[:, 3] = rng.uniform(-0.3, 0.3, size=count)
    return zs, ps


def run_steps(step, z0, p, dt, n):
    z = ca.DM(z0)
    for _ in range(n):
        z = step(z, p, dt)
    return np.array(z).ravel()


def reference(system, z0, p, t_end):
    rhs = system["functions"]["rhs"]
    sol = solve_ivp(lambda t, z: np.array(rhs(z, p)).ravel(), (0, t_end), z0,
                    method="DOP853", rtol=1e-13, atol=1e-14)
    assert sol.success
    return sol.y[:, -1]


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
    step = midpoint_step(f["rhs"], f["jac"], newton_iterations=4)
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
    step = midpoint_step(f["rhs"], f["jac"], newton_iterations=4)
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
    step = midpoint_step(f["rhs"], f["jac"], newton_iterations=4)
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
    coarse = midpoint_step(f["rhs"], f["jac"], newton_iterations=1)
    fine = midpoint_step(f["rhs"], f["jac"], newton_iterations=6)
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
    step = midpoint_step(f["rhs"], f["jac"], newton_iterations=4)
    z0, p, dt = HEAVY_TOP_Z0, HEAVY_TOP_P, 0.05
    z1 = np.array(step(z0, p, dt)).ravel()
    residual = z1 - z0 - dt * np.array(f["rhs"]((z0 + z1) / 2, p)).ravel()
    assert np.linalg.norm(residual) < 1e-14 * np.linalg.norm(z0)


def test_step_rejects_bad_input():
    system = rigid_body()
    f = system["functions"]
    with pytest.raises(ValueError, match="newton_iterations"):
        midpoint_step(f["rhs"], f["jac"], newton_iterations=0)
    with pytest.raises(TypeError):
        rk4_step(lambda z, p: z)
    with pytest.raises(ValueError, match="jac"):
        midpoint_step(f["rhs"], f["rhs"])


def test_mx_rhs_is_expanded():
    system = rigid_body()
    rhs = system["functions"]["rhs"]
    z, p = ca.MX.sym("z", 3), ca.MX.sym("p", 4)
    rhs_mx = ca.Function("rhs_mx", [z, p], [rhs(z, p)])
    a = rk4_step(rhs)(RIGID_BODY_Z0, RIGID_BODY_P, 0.1)
    b = rk4_step(rhs_mx)(RIGID_BODY_Z0, RIGID_BODY_P, 0.1)
    assert np.array_equal(np.array(a), np.array(b))
