"""Solver objects: one object per algorithm, the same at every door, the keyword spelling a
second name for the same object."""

from __future__ import annotations

import numpy as np
import pytest

from rpgeom import BatchSettings, simulate_batch, systems
from rpgeom.dynamics.integrate import simulate
from rpgeom.dynamics.solvers import (
    DEFAULT_SOLVER,
    RK4,
    SOLVERS,
    Cvodes,
    Dopri5,
    Erk,
    Midpoint,
    UnrolledMidpoint,
    as_solver,
)

Z0 = [1.0, 0.0, 4.2, 1.0, 0.0, 2.8]


@pytest.fixture(scope="module")
def top():
    return systems.get("heavy_top", entropy="linear", I1=1, I3=2, xi=1, lam=0.1)


@pytest.mark.parametrize("spelling, obj", [
    (("dopri5", {"rtol": 1e-8, "max_total_steps": 10}), Dopri5(rtol=1e-8, max_total_steps=10)),
    (("cvodes", {"rtol": 1e-8}), Cvodes(rtol=1e-8)),
    (("erk", {"atol": 1e-9, "dt": 0.3}), Erk(atol=1e-9)),  # dt is not Erk's: ignored
    (("rk4", {"dt": 0.01, "rtol": 1e-3}), RK4(dt=0.01)),
    (("midpoint", {"newton_tol": 1e-13}), Midpoint(newton_tol=1e-13)),
    (("midpoint_unrolled", {"newton_iterations": 3}), UnrolledMidpoint(iterations=3)),
])
def test_the_keyword_spelling_names_the_object(spelling, obj):
    name, options = spelling
    assert as_solver(name, **options) == obj
    assert as_solver(obj) is obj
    assert SOLVERS[name] is type(obj)


def test_default_solver_and_bad_options_are_refused_by_name():
    # the default is the compiled Dormand-Prince pair (it switches to CVODES where stiff)
    assert as_solver() == Dopri5() and DEFAULT_SOLVER == "dopri5"
    assert as_solver() is as_solver(None, rtol=None)  # one object for the default spelling
    assert as_solver(None, default="rk4") == RK4()
    with pytest.raises(ValueError, match="rtol must be a positive finite number"):
        Cvodes(rtol=-1.0)
    with pytest.raises(ValueError, match="max_total_steps must be an integer >= 1"):
        Dopri5(max_total_steps=0)
    with pytest.raises(ValueError, match="switch must be True or False"):
        Dopri5(switch=1)
    with pytest.raises(ValueError, match="dt must be a positive finite number"):
        RK4(dt=float("nan"))
    with pytest.raises(ValueError, match="iterations must be an integer >= 1"):
        UnrolledMidpoint(iterations=0)
    with pytest.raises(ValueError, match="set them on the object"):
        as_solver(RK4(dt=0.1), dt=0.2)
    with pytest.raises(TypeError, match="unknown solver option 'tol'"):
        as_solver("rk4", tol=1.0)


@pytest.mark.parametrize("obj", [RK4(dt=0.01), UnrolledMidpoint(dt=0.02, iterations=3),
                                 Cvodes(rtol=1e-9), Dopri5(rtol=1e-9)])
def test_simulate_with_the_object_equals_the_keyword_spelling(top, obj):
    spelled = {_key(k): v for k, v in obj.options.items()
               if k not in ("max_num_steps", "max_total_steps", "switch")}
    a = simulate(top, Z0, 2.0, obj, n_out=40)
    b = top.simulate(Z0, 2.0, method=obj.name, n_out=40, **spelled)
    assert a.status == b.status == "completed"
    np.testing.assert_array_equal(a.z, b.z)  # the same algorithm: the same numbers, bit for bit
    assert a.stats["solver"] == obj.describe()


def _key(field: str) -> str:
    return "newton_iterations" if field == "iterations" else field


def test_batches_take_the_same_objects(top):
    z0 = np.array([Z0, [0.5, 0.0, 5.2, 0.3, 0.0, 3.0]])
    a = simulate_batch(top, z0, 2.0, RK4(dt=0.02), n_checks=4)
    b = simulate_batch(top, z0, 2.0, method="rk4", dt=0.02, n_checks=4)
    c = simulate_batch(top, z0, 2.0, settings=BatchSettings(solver=RK4(dt=0.02), n_checks=4))
    np.testing.assert_array_equal(a.z_final, b.z_final)
    np.testing.assert_array_equal(a.z_final, c.z_final)
    assert a.method == "rk4" and a.dt == pytest.approx(0.02)
    # one fixed step of the batch equals the single-trajectory RK4 of the same object:
    # both are the SX step of rpgeom.dynamics.steps, so they agree to rounding
    one = simulate(top, Z0, 2.0, RK4(dt=0.02), n_out=4)
    np.testing.assert_allclose(a.z_final[0], one.final, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="simulate only.*batch solvers: erk, rk4"):
        simulate_batch(top, z0, 2.0, Midpoint())
    # a settings object spelled anew follows its new spelling
    s = BatchSettings(solver=RK4(dt=0.02))
    from dataclasses import replace
    assert replace(s, solver=None, method="erk").solver == Erk()


def test_erk_on_the_stiff_heavy_top_fails_fast_with_a_hint():
    """Issue 24, defect 3: erk has no stiffness test; its step budget (5e6 steps in all,
    shared over the intervals) makes it fail within seconds, naming the way out."""
    import time

    stiff = systems.get("heavy_top", lam=1e8)
    stiff.simulate(Z0, 10.0, method="erk")  # compile, load, the gate's proofs
    t0 = time.perf_counter()
    traj = stiff.simulate(Z0, 10.0, method="erk")
    assert time.perf_counter() - t0 < 10.0
    assert traj.status == "failed"
    assert "steps per output interval" in traj.message and "dopri5" in traj.message
    assert np.all(np.isfinite(traj.z))
