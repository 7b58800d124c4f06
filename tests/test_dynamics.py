"""Tests of the simulation layer on the plug-in systems.

Expected values are invariants of the exact flow (H and the conserved Casimirs), the sign
of the entropy production, closed-form solutions (a linear test system whose solution is
e^{(1-i)t}, the rigid body's relaxed states at fixed energy) and a second integrator.
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np
import pytest
import sympy
from helpers import cached_system

import rpgeom.systems as rs
from rpgeom import EuclideanMetric, LiePoisson, algebras
from rpgeom.dynamics.system import Constraint, MetriplecticSystem, parameter_symbols

Z0 = np.array([1.0, 0.0, 4.2, 1.0, 0.0, 2.8])  # the paper's L(0) = (1,0,4.2), Γ(0) = (1,0,2.8)
ENTROPIES = ("linear", "log", "quadratic")


@pytest.fixture(scope="module")
def heavy():
    return {e: cached_system("heavy_top", entropy=e) for e in ENTROPIES}


def _cvodes_drift_bound(traj, system, name, rtol, atol):
    r"""Bound on |I(t) − I(0)| implied by CVODES' local error control.

    CVODES accepts a step when the WRMS norm of its local error estimate e is ≤ 1 with
    weights 1/(rtol|z_i| + atol), hence |e_i| ≤ √n (rtol|z_i| + atol). A conserved I changes
    per step by at most |∇I|·|e| ≤ |∇I| √n (rtol|z| + √n atol), so over N steps
    |ΔI| ≤ N · max|∇I| · √n (rtol max|z| + √n atol).
    """
    n = system.dim
    grad = sympy.lambdify([*system.coords, *system.parameter_symbols],
                          [sympy.diff(system.conserved[name], x) for x in system.coords])
    p = system.parameter_vector
    gmax = max(float(np.linalg.norm(np.asarray(grad(*row, *p), float))) for row in traj.z)
    zmax = float(np.max(np.linalg.norm(traj.z, axis=1)))
    steps = traj.stats.get("n_steps") or _cvodes_steps(system, traj.z[0], traj.t[-1], rtol, atol)
    assert steps > 0
    return steps * gmax * math.sqrt(n) * (rtol * zmax + math.sqrt(n) * atol)


def _cvodes_steps(system, z0, t_final, rtol, atol) -> int:
    """Steps CVODES (Adams, as rpgeom configures it) takes over [0, t_final] in one go; the
    segmented run restarts and takes at least as many, so this makes the bound stricter."""
    z, p = ca.SX.sym("z", system.dim), ca.SX.sym("p", len(system.parameters))
    f = ca.integrator("F", "cvodes", {"x": z, "p": p, "ode": system.rhs(z, p)}, 0.0, t_final,
                      {"abstol": atol, "reltol": rtol, "linear_multistep_method": "adams",
                       "max_num_steps": 1_000_000})
    f(x0=z0, p=system.parameter_vector)
    return int(f.stats()["nsteps"])


CASES = [("heavy_top", {"entropy": e, "lam": 0.1}, Z0) for e in ENTROPIES] + [
    ("rigid_body", {"lam": 0.2}, np.array([1.0, 0.5, 2.0])),
    ("kirchhoff", {}, np.array([1.0, 0.3, -0.5, 0.2, 1.0, 0.4])),
    ("so4_top", {}, np.array([1.0, 0.5, -0.3, 0.8, 0.2, -0.6])),
]


@pytest.mark.parametrize("name,opts,z0", CASES,
                         ids=[f"{n}-{o.get('entropy', '')}" for n, o, _ in CASES])
def test_cvodes_conserves_invariants_within_tolerance_bound(name, opts, z0):
    system = cached_system(name, **opts)
    rtol, atol = 1e-10, 1e-12
    traj = system.simulate(z0, 50.0, rtol=rtol, atol=atol, n_out=250)
    assert traj.ok, traj.message
    assert set(traj.conserved) == set(system.conserved)
    for inv in system.conserved:
        bound = _cvodes_drift_bound(traj, system, inv, rtol, atol)
        assert traj.drift(inv) <= bound, (inv, traj.drift(inv), bound)
        # in practice far inside the bound: within a few hundred rtol relative
        assert traj.drift(inv, relative=True) <= 300 * rtol, inv
    assert traj.entropy_monotone()
    assert np.all(np.diff(traj.entropy) >= -1e-9 * max(1.0, np.abs(traj.entropy).max()))
    # the driven Casimirs really move (otherwise "conserved" above would be vacuous)
    for inv in system.driven:
        assert traj.drift(inv) > 1e-6


def test_cvodes_drift_scales_with_rtol(heavy):
    system = heavy["linear"]
    drifts = {}
    for rtol in (1e-6, 1e-10):
        traj = system.simulate(Z0, 200.0, rtol=rtol, atol=rtol * 1e-2, n_out=400)
        assert traj.ok
        drifts[rtol] = traj.max_drifts()
    for inv in ("H", "Gamma^2"):
        assert drifts[1e-10][inv] < drifts[1e-6][inv] / 100


@pytest.mark.parametrize("entropy", ENTROPIES)
def test_midpoint_conserves_quadratic_invariants(heavy, entropy):
    """H and |Γ|² are quadratic first integrals, kept by the implicit midpoint rule
    up to the Newton tolerance and rounding."""
    system = heavy[entropy]
    traj = system.simulate(Z0, 200.0, method="midpoint", dt=0.02, n_out=400)
    assert traj.ok, traj.message
    assert traj.t[-1] == pytest.approx(200.0)
    for inv in ("H", "Gamma^2"):
        assert traj.drift(inv, relative=True) < 1e-12, inv
    assert traj.entropy_monotone()
    assert traj.drift("Gamma.L") > 1e-3  # the entropy's argument is driven


def test_midpoint_is_second_order_against_cvodes(heavy):
    system = heavy["linear"]
    ref = system.simulate(Z0, 10.0, rtol=1e-12, atol=1e-14, n_out=10).final
    err = {dt: np.linalg.norm(system.simulate(Z0, 10.0, method="midpoint", dt=dt, n_out=10).final
                              - ref) for dt in (0.02, 0.01)}
    assert 3.5 < err[0.02] / err[0.01] < 4.5
    assert err[0.01] < 1e-2


@pytest.mark.slow  # 2e5 implicit steps (~5 s, and a wall-clock bound): CI step 3; the
# quadratic invariants under the midpoint rule are checked in the quick run above (t = 200)
def test_long_midpoint_run(heavy):
    system = heavy["linear"]
    start = time.perf_counter()
    traj = system.simulate(Z0, 1e4, method="midpoint", dt=0.05, n_out=2000)
    elapsed = time.perf_counter() - start
    assert traj.ok, traj.message
    assert traj.t[-1] == pytest.approx(1e4)
    assert traj.drift("H", relative=True) < 1e-10
    assert traj.drift("Gamma^2", relative=True) < 1e-10
    assert np.all(np.isfinite(traj.z))
    assert elapsed < 20.0


def test_entropy_grows_for_negative_lambda_too():
    """Ṡ = λ²Q ≥ 0 whatever the sign of λ: with λ < 0, S = λΓ·L grows while Γ·L falls."""
    system = rs.get("heavy_top", entropy="linear", lam=-0.05)
    traj = system.simulate(Z0, 5.0, n_out=100)
    assert traj.ok
    assert traj.entropy_monotone()
    x = traj.invariants["Gamma.L"]
    assert np.all(np.diff(x) <= 1e-12) and x[-1] < x[0]


# -- relaxation of the rigid body -------------------------------------------------------------
@pytest.mark.parametrize("lam,axis", [(1.0, 2), (-1.0, 0)])
def test_rigid_body_relaxes_to_extreme_axis(lam, axis):
    """At fixed H = Σ L_i²/(2I_i), |L|² is largest on the axis of largest I and smallest on the
    axis of smallest I: λ > 0 (|L|² grows) ends on I3 = 3, λ < 0 on I1 = 1, with
    |L_axis| = √(2 H I_axis)."""
    inertia = (1.0, 2.0, 3.0)
    system = rs.get("rigid_body", I1=inertia[0], I2=inertia[1], I3=inertia[2], lam=lam)
    z0 = np.array([1.0, 0.5, 2.0])
    h0 = sum(z0[i] ** 2 / (2 * inertia[i]) for i in range(3))
    traj = system.simulate(z0, 60.0, n_out=300)
    assert traj.ok
    assert traj.drift("H", relative=True) < 1e-8
    assert traj.entropy_monotone()
    final = traj.final
    others = [i for i in range(3) if i != axis]
    assert np.all(np.abs(final[others]) < 1e-6)
    assert abs(final[axis]) == pytest.approx(math.sqrt(2 * h0 * inertia[axis]), rel=1e-8)
    eq = system.relax(z0)
    assert eq.converged, eq.message
    assert abs(eq.z[axis]) == pytest.approx(math.sqrt(2 * h0 * inertia[axis]), rel=1e-10)
    assert np.all(np.abs(eq.z[others]) < 1e-9)


# -- leaving the domain --------------------------------------------------------------------
def _heavy_top_linear_with_domain(lam: float) -> MetriplecticSystem:
    """The heavy top with C(x) = λx but the domain Γ·L > 0 declared: the flow crosses the
    boundary smoothly (ẋ = λ|ω×Γ|² is finite), so 'left_domain' is reachable."""
    poisson = LiePoisson(algebras.get("heavy_top"))
    l1, l2, l3, g1, g2, g3 = poisson.coords
    i1, i3, xi, lam_s = parameter_symbols(["I1", "I3", "xi", "lam"])
    x = g1 * l1 + g2 * l2 + g3 * l3
    return MetriplecticSystem(
        name="ht_domain", poisson=poisson, metric=EuclideanMetric(6),
        hamiltonian=(l1**2 / i1 + l2**2 / i1 + l3**2 / i3) / 2 + xi * g3, entropy=lam_s * x,
        parameters={"I1": 1.0, "I3": 2.0, "xi": 1.0, "lam": lam}, dissipation_scale=4,
        casimirs={"Gamma^2": g1**2 + g2**2 + g3**2, "Gamma.L": x},
        state_constraints=(Constraint(x, "Gamma.L > 0"),))


@pytest.mark.parametrize("method", ["cvodes", "midpoint"])
def test_left_domain_keeps_what_was_computed(method):
    z0 = [1.0, 0.0, 0.4, 0.0, 1.0, 0.5]  # Γ·L = 0.2
    bounded = _heavy_top_linear_with_domain(-0.5)
    free = rs.get("heavy_top", entropy="linear", lam=-0.5)  # same field, no domain
    t_final, n_out = 2.0, 200
    traj = bounded.simulate(z0, t_final, method=method, n_out=n_out, dt=0.001)
    ref = free.simulate(z0, t_final, n_out=n_out, rtol=1e-12, atol=1e-14)
    assert ref.ok
    x_ref = ref.invariants["Gamma.L"]
    first_out = int(np.argmax(x_ref <= 0))
    assert first_out > 0, "the reference never crossed Γ·L = 0"
    assert traj.status == "left_domain", traj.message
    assert "Gamma.L > 0" in traj.message
    # everything up to the last grid point inside the domain is kept, nothing after
    assert len(traj.t) == first_out
    np.testing.assert_allclose(traj.t, ref.t[:first_out])
    np.testing.assert_allclose(traj.z, ref.z[:first_out], rtol=1e-6, atol=1e-6)
    assert np.all(traj.invariants["Gamma.L"] > 0)
    assert np.all(np.isfinite(traj.z))


def test_log_entropy_reaching_boundary_reports_left_domain_midpoint(capfd):
    """With λ < 0, x = Γ·L obeys d(x²)/dt = 2λ|ω×Γ|² < 0 for C = λ log x: x reaches 0 in
    finite time (here about t ≈ 0.01), where the field ~ 1/x is singular.

    LIBRARY BUG (rpgeom/integrate.py, _run_midpoint): the run stops with status "failed"
    (Newton failure) instead of "left_domain"; the exact solution never crosses Γ·L = 0, it
    ends on it, so the documented 'left_domain' status is unreachable for this example.
    """
    system = cached_system("heavy_top", entropy="log", lam=-0.1)
    z0 = [1.0, 0.0, 0.1, 0.0, 1.0, 0.5]  # Γ·L = 0.05, |ω×Γ|² = 1.25
    traj = system.simulate(z0, 0.05, method="midpoint", dt=0.001, n_out=50)
    capfd.readouterr()
    assert np.all(np.isfinite(traj.z)) and np.all(traj.invariants["Gamma.L"] > 0)
    # x² = 0.0025 - 0.25 t at first order: the boundary is reached near t = 0.01
    assert traj.t[-1] < 0.012
    assert traj.status == "left_domain", f"status {traj.status!r}: {traj.message}"


def test_log_entropy_reaching_boundary_reports_left_domain_dopri5(capfd):
    """The same with the default solver (compiled Dormand-Prince): its step size collapses
    before the singular boundary, and the stop is classified as reaching the boundary."""
    system = cached_system("heavy_top", entropy="log", lam=-0.1)
    z0 = [1.0, 0.0, 0.1, 0.0, 1.0, 0.5]
    traj = system.simulate(z0, 0.05, method="dopri5", n_out=50)
    capfd.readouterr()
    assert np.all(np.isfinite(traj.z)) and np.all(traj.invariants["Gamma.L"] > 0)
    assert traj.t[-1] < 0.012
    assert traj.status == "left_domain", f"status {traj.status!r}: {traj.message[:200]}"


def test_log_entropy_reaching_boundary_reports_left_domain_cvodes(capfd):
    """The same with CVODES. LIBRARY BUG (rpgeom/integrate.py, _run_cvodes): CVODES grinds
    through max_num_steps = 10⁶ steps at the singularity (~5 s, a flood of warnings) and the
    run ends "failed" (CV_TOO_MUCH_WORK), keeping only the samples before the failing
    segment."""
    system = cached_system("heavy_top", entropy="log", lam=-0.1)
    z0 = [1.0, 0.0, 0.1, 0.0, 1.0, 0.5]
    traj = system.simulate(z0, 0.05, method="cvodes", n_out=50)
    capfd.readouterr()
    assert np.all(np.isfinite(traj.z))
    assert traj.status == "left_domain", f"status {traj.status!r}: {traj.message[:200]}"


# -- divergence ------------------------------------------------------------------------------
def _exponential_system() -> MetriplecticSystem:
    """so(3), H = L3, S = λ|L|²/2, scale 1: ω = e3, M = ¼(δ − e3e3), so with λ = 4
    L̇1 = L1 + L2, L̇2 = L2 − L1, L̇3 = 0, i.e. L1 + iL2 = e^{(1−i)t}(L1 + iL2)(0)."""
    poisson = LiePoisson(algebras.get("so3"))
    l1, l2, l3 = poisson.coords
    (lam,) = parameter_symbols(["lam"])
    return MetriplecticSystem(
        name="exp_growth", poisson=poisson, metric=EuclideanMetric(3), hamiltonian=l3,
        entropy=lam * (l1**2 + l2**2 + l3**2) / 2, parameters={"lam": 4.0},
        casimirs={"L^2": l1**2 + l2**2 + l3**2})


def test_exponential_system_equations():
    system = _exponential_system()
    l1, l2, l3 = system.coords
    lam = system.parameter_symbols[0]
    assert [sympy.simplify(e.subs(lam, 4) - w)
            for e, w in zip(system.equations, [l1 + l2, l2 - l1, 0], strict=True)] == [0, 0, 0]


@pytest.mark.parametrize("method", ["dopri5", "cvodes", "midpoint"])
def test_diverging_run_stops_with_diverged(method, capfd):
    """|z(t)| = e^t from (1, 0, 0): the first sample beyond max_norm = 1e8 is at
    t > ln 1e8 = 18.42; everything before is kept, equal to the closed form, no NaN.

    With method="midpoint" this currently FAILS: LIBRARY BUG (rpgeom/integrate.py,
    midpoint_solver): the Newton solve uses an absolute tolerance (abstol = newton_tol =
    1e-15 on the residual, abstolStep = 1e-17) that cannot be met once the increment d is
    large (rounding of d ~ |d|·1e-16), so the run ends "failed" near |z| ~ 1e6 even though
    this is a linear ODE.
    """
    system = _exponential_system()
    traj = system.simulate([1.0, 0.0, 0.0], 30.0, method=method, n_out=300, dt=0.01)
    capfd.readouterr()
    assert np.all(np.isfinite(traj.z))
    assert traj.status == "diverged", f"status {traj.status!r}: {traj.message[:200]}"
    t_div = math.log(1e8)
    assert traj.t[-1] <= t_div < traj.t[-1] + 0.1 + 1e-12
    t = traj.t
    want = np.column_stack([np.exp(t) * np.cos(t), -np.exp(t) * np.sin(t), 0 * t])
    tol = 1e-3 if method == "midpoint" else 1e-7  # midpoint: O(dt²) phase error over t ≈ 18
    np.testing.assert_allclose(traj.z / np.exp(t)[:, None], want / np.exp(t)[:, None],
                               atol=tol)
    assert np.linalg.norm(traj.final) <= 1e8


def test_midpoint_handles_large_states(heavy, capfd):
    """LIBRARY BUG (rpgeom/integrate.py, midpoint_solver): the same absolute Newton tolerance
    makes the midpoint rule fail on the heavy top scaled to L(0) = 100·(1, 0, 4.2) even with a
    tiny step (h·|∂f/∂z| ≈ 0.2, an easy implicit solve). Expected: ok, H kept."""
    system = heavy["linear"]
    z0 = Z0 * np.array([100, 100, 100, 1, 1, 1])
    traj = system.simulate(z0, 0.1, method="midpoint", dt=0.001, n_out=10)
    capfd.readouterr()
    assert traj.status == "completed", f"status {traj.status!r}: {traj.message[:200]}"
    assert traj.drift("H", relative=True) < 1e-12
