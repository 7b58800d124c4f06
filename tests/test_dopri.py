"""The compiled Dormand-Prince 5(4) loop (rpgeom.compile.dopri) and the default solver built on
it (rpgeom.dynamics.solvers.Dopri5): order, dense output, invariants, budget, stiffness switch.

References are independent integrators: CVODES (BDF or Adams, SUNDIALS) at tight tolerance,
and closed forms where there is one.
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np
import pytest

from rpgeom import systems
from rpgeom.compile.dopri import MAX_DIM, dopri_loop, dopri_source
from rpgeom.dynamics.sample_checks import evaluate_rows
from rpgeom.dynamics.solvers import Cvodes, Dopri5

Z0 = np.array([1.0, 0.0, 4.2, 1.0, 0.0, 2.8])


@pytest.fixture(scope="module")
def top():
    return systems.get("heavy_top", entropy="linear", I1=1, I3=2, xi=1, lam=0.1)


def _cvodes(system, z0, grid, rtol=1e-13, atol=1e-15, lmm="adams"):
    z, p = system.rhs.sx_in()
    f = ca.integrator("ref", "cvodes", {"x": z, "p": p, "ode": system.rhs(z, p)}, grid[0],
                      list(grid[1:]), {"abstol": atol, "reltol": rtol, "max_num_steps": 10**6,
                                       "linear_multistep_method": lmm})
    out = np.asarray(f(x0=z0, p=system.parameter_vector)["xf"]).T
    return np.vstack([z0, out])


def _fixed(loop, system, grid, h):
    """Fixed steps of h: a tolerance nothing rejects, first and largest step h."""
    return loop.run(Z0, system.parameter_vector, grid, 1e30, 1e30, h0=h, hmax=h,
                    stiffness=False)


def test_fixed_step_error_is_fifth_order(top):
    """Global error at t = 2 (a step point) and at the output points between step points
    (dense output, order 4 locally, order 5 globally with the step error): halving h
    divides the end error by about 2^5."""
    loop = dopri_loop(top.rhs, top.invariants)
    grid = np.linspace(0.0, 2.0, 8)  # outputs at 2/7, 4/7, ...: never a step point but t = 2
    ref = _cvodes(top, Z0, grid)
    err = {}
    for h in (0.1, 0.05, 0.025):
        run = _fixed(loop, top, grid, h)
        assert run.status == "ok" and run.stats["n_steps"] == round(2.0 / h)
        err[h] = (np.abs(run.samples[-1] - ref[-1]).max(),
                  np.abs(run.samples[1:-1] - ref[1:-1]).max())
    for big, small in ((0.1, 0.05), (0.05, 0.025)):
        assert 25 < err[big][0] / err[small][0] < 40, err
        assert err[big][1] / err[small][1] > 16, err  # the interpolant: at least order 4
    assert err[0.025][0] < 1e-8


def test_dense_output_meets_the_tolerance_on_the_figure_1_grid(top):
    """t = 200, 1001 samples, the default tolerances: every sample within 1e-8 of CVODES at
    rtol 1e-13, with far fewer steps than samples would force on a stepper that stops at
    each one."""
    traj = top.simulate(Z0, 200.0)
    grid = np.linspace(0.0, 200.0, 1001)
    ref = _cvodes(top, Z0, grid)
    assert traj.status == "completed" and traj.stats["method"] == "dopri5"
    np.testing.assert_array_equal(traj.t, grid)
    assert np.abs(traj.z - ref).max() <= 1e-8
    assert traj.stats["n_steps"] < 1500 and "stiff_switch" not in traj.stats


def test_invariants_are_kept_to_tolerance_and_computed_in_the_loop(top):
    traj = top.simulate(Z0, 200.0)
    for name in ("H", "Gamma^2"):
        assert traj.drift(name, relative=True) <= 300 * 1e-10, name
    assert traj.entropy_monotone()
    assert traj.drift("Gamma.L") > 1e-3  # the dissipation moves it: the check is not vacuous
    # the monitors the C loop evaluated are the invariants at the samples
    again = evaluate_rows(top.invariants, traj.z, top.parameter_vector)
    for name, values in zip(top.invariant_names, again, strict=True):
        np.testing.assert_allclose(traj.invariants[name], values, rtol=1e-14, atol=1e-14)


def test_tolerance_controls_the_error(top):
    grid = np.linspace(0.0, 20.0, 101)
    ref = _cvodes(top, Z0, grid)
    errs = [np.abs(top.simulate(Z0, 20.0, Dopri5(rtol=r, atol=r * 1e-2), n_out=100).z
                   - ref).max() for r in (1e-6, 1e-8, 1e-10)]
    assert errs[0] > 10 * errs[1] > 100 * errs[2] and errs[2] < 1e-8, errs


def test_stiff_heavy_top_switches_to_cvodes_and_says_so():
    """lam = 1e8: the dissipation's eigenvalue ~ -lam |omega x Gamma|^2 bounds an explicit
    step at ~1e-8. Hairer's test fires within a few hundred steps; CVODES (BDF) does the rest,
    and agrees with CVODES from the start."""
    stiff = systems.get("heavy_top", lam=1e8)
    stiff.simulate(Z0, 10.0)  # compile (or load) once
    t0 = time.perf_counter()
    traj = stiff.simulate(Z0, 10.0)
    took = time.perf_counter() - t0
    assert traj.status == "completed", traj.message
    switch = traj.stats["stiff_switch"]
    assert switch["to"] == "cvodes(bdf)" and switch["h_lambda"] > 3.25
    assert switch["t"] < 1e-3 and traj.stats["n_steps"] < 1000
    ref = stiff.simulate(Z0, 10.0, Cvodes())
    np.testing.assert_allclose(traj.z, ref.z, atol=1e-6)
    assert took < 5.0


def test_stiff_without_switch_fails_fast_and_clearly():
    stiff = systems.get("heavy_top", lam=1e8)
    t0 = time.perf_counter()
    traj = stiff.simulate(Z0, 10.0, Dopri5(switch=False))
    assert time.perf_counter() - t0 < 5.0
    assert traj.status == "failed"
    assert "stiff at t =" in traj.message and "method='cvodes'" in traj.message
    assert np.all(np.isfinite(traj.z)) and traj.t[-1] > 0


def test_step_budget_stops_the_run_with_what_was_computed(top):
    traj = top.simulate(Z0, 200.0, Dopri5(max_total_steps=50, switch=False))
    assert traj.status == "failed" and "step budget spent" in traj.message
    assert 0 < traj.t[-1] < 200.0
    full = top.simulate(Z0, 200.0)
    k = len(traj.t) - 1  # the last point is where the loop stopped, the others are samples
    np.testing.assert_array_equal(traj.z[:k], full.z[:k])


def test_a_sample_beyond_max_norm_ends_the_run(top):
    """The run ends at the first sample of norm above max_norm, as the vectorised check of the
    samples computed without the bound says (a bound halfway between |z0| and the largest
    norm on the trajectory)."""
    free = top.simulate(Z0, 50.0, n_out=500)
    norms = np.linalg.norm(free.z, axis=1)
    assert norms.max() > norms[0] * 1.001  # |z| moves (L changes length)
    bound = float(norms[0] + norms.max()) / 2
    first = int(np.argmax(norms > bound))
    traj = top.simulate(Z0, 50.0, n_out=500, max_norm=bound)
    assert traj.status == "diverged"
    assert len(traj.t) == first
    np.testing.assert_array_equal(traj.z, free.z[:first])


def test_source_is_refused_for_a_bad_rhs(top):
    z = ca.SX.sym("z", 3)
    bad = ca.Function("bad", [z], [z])
    with pytest.raises(ValueError, match="rhs must be"):
        dopri_source(bad, top.invariants)
    assert "rpgeom_dopri5_rhs" in dopri_source(top.rhs, top.invariants)


def test_loop_is_cached(top):
    a = dopri_loop(top.rhs, top.invariants)
    b = dopri_loop(top.rhs, top.invariants)
    assert b is a or b.library == a.library
    assert b.cache_hit and math.isfinite(b.dim)


def test_the_loop_refuses_more_states_than_its_stack_holds():
    z, p = ca.SX.sym("z", MAX_DIM + 1), ca.SX.sym("p", 1)
    big = ca.Function("big", [z, p], [-z])
    with pytest.raises(ValueError, match="at most"):
        dopri_source(big, ca.Function("m", [z, p], [ca.sum1(z)]))
