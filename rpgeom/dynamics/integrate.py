r"""Simulation of metriplectic systems: :func:`simulate`, one trajectory at a time.

The methods are those of :mod:`rpgeom.dynamics.methods` that ``simulate`` offers
(:data:`METHODS`): ``"cvodes"`` (default; SUNDIALS CVODES, Adams–Moulton: the heavy
top is not stiff, BDF is slower and less accurate there), ``"erk"`` and ``"rk4"``
(CasADi's ``erk`` integrator generated as C for the whole integration loop, compiled
and cached by :mod:`rpgeom.compile.cache`; with a warning, the same integrator
uncompiled when no C compiler is found), ``"midpoint"`` (implicit midpoint rule
:math:`z_1 = z_0 + h f(\tfrac{z_0+z_1}{2})`, step ``dt``, solved by CasADi's Newton
rootfinder to ``newton_tol``: it conserves every quadratic invariant of the flow up to
the solver tolerance and rounding, for the heavy top :math:`H` and :math:`|\Gamma|^2`)
and ``"midpoint_unrolled"`` (the same rule with ``newton_iterations`` unrolled Newton
iterations per step, the step the batches and the C export use).

A trajectory that leaves the state domain (e.g. :math:`\Gamma\cdot L \le 0` for a
logarithmic entropy), diverges (non-finite or :math:`|z| >` ``max_norm``) or whose
integrator fails stops there: the result keeps the part computed, ``status`` (one of
:data:`rpgeom.dynamics.status.TRAJECTORY_STATUSES`) says what happened and at which
time, and no NaN is ever returned as a state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from rpgeom.compile.compiled import BufferedCall, compiled_integrator, whole_grid_integrator
from rpgeom.dynamics.methods import SIMULATE_METHODS, check_method
from rpgeom.dynamics.midpoint import (
    NEWTON_ITERATIONS,
    NEWTON_TARGET,
    compiled_midpoint,
    midpoint_solver,
    run_midpoint,
)
from rpgeom.dynamics.sample_checks import check_rows, classify_stop, evaluate_rows, first_line, memo
from rpgeom.dynamics.status import COMPLETED
from rpgeom.dynamics.steps import midpoint_unrolled_step
from rpgeom.dynamics.trajectory import Trajectory

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem

# Trajectory is re-exported for callers of this module; it is documented in its own.
__all__ = ["simulate", "midpoint_solver", "METHODS"]

#: The method names :func:`simulate` accepts (see :mod:`rpgeom.dynamics.methods`).
METHODS = SIMULATE_METHODS


_GRIDS: dict[tuple[float, int], np.ndarray] = {}


def _grid(t_final: float, n_out: int) -> np.ndarray:
    """The output grid (memoised: callers copy what they hand out)."""
    grid = _GRIDS.get((t_final, n_out))
    if grid is None:
        if len(_GRIDS) >= 256:
            _GRIDS.clear()
        grid = _GRIDS[t_final, n_out] = np.linspace(0.0, t_final, n_out + 1)
    return grid


def _state(system: MetriplecticSystem, z0: Sequence[float] | np.ndarray) -> np.ndarray:
    """:meth:`~rpgeom.dynamics.system.MetriplecticSystem.check_state`, with the usual case
    (right length, finite, no domain constraints) checked by one numpy reduction."""
    arr = np.ascontiguousarray(z0, dtype=float).reshape(-1)
    # the sum of the entries is finite only if every entry is (an overflow falls through)
    if arr.size == system.dim and not system.state_constraints and math.isfinite(arr.sum()):
        return arr
    return np.ascontiguousarray(system.check_state(z0))


def simulate(system: MetriplecticSystem, z0: Sequence[float] | np.ndarray, t_final: float, *,
             method: str = "cvodes", rtol: float = 1e-10, atol: float = 1e-12,
             n_out: int = 1000, dt: float | None = None, newton_tol: float = 1e-15,
             newton_iterations: int = 4, max_norm: float = 1e8, segments: int = 20,
             params: dict[str, float] | None = None) -> Trajectory:
    """Integrate ``system`` from ``z0`` over ``[0, t_final]``.

    Parameters
    ----------
    method : {"cvodes", "erk", "rk4", "midpoint", "midpoint_unrolled"}
        See :mod:`rpgeom.dynamics.methods`.
    rtol, atol : tolerances of ``"cvodes"`` and ``"erk"``.
    n_out : number of output intervals (``n_out + 1`` samples including t = 0).
    dt : step of the fixed-step methods (default ``t_final / n_out / 10``).
    newton_tol : absolute tolerance of the ``"midpoint"`` Newton solve.
    newton_iterations : Newton iterations per ``"midpoint_unrolled"`` step.
    max_norm : a state with larger Euclidean norm counts as diverged.
    segments : the adaptive methods integrate the whole grid in one compiled call and check
        the samples after it; if that call fails, they run again segment by segment (this
        many) so a failure keeps what was computed.
    params : parameter values overriding the system's.
    """
    check_method(method, "simulate")
    if not (isinstance(t_final, (int, float)) and math.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final must be a positive finite number, got {t_final!r}")
    if not (rtol > 0 and atol > 0):
        raise ValueError(f"tolerances must be positive (rtol={rtol}, atol={atol})")
    if n_out < 1:
        raise ValueError(f"n_out must be >= 1, got {n_out}")
    if params:
        system = system.with_parameters(**params)
    z = _state(system, z0)
    p = np.ascontiguousarray(system.parameter_vector, dtype=float)
    grid = _grid(float(t_final), int(n_out))
    h = float(dt) if dt is not None else float(t_final) / n_out / 10
    if method != "cvodes" and method != "erk" and not (h > 0 and math.isfinite(h)):
        raise ValueError(f"dt must be positive, got {dt!r}")
    inv: Any = None  # the invariants, if the run computed them in its compiled call
    if method == "cvodes":
        ts, zs, status, msg, stats = _run_cvodes(system, z, p, grid, rtol, atol, segments,
                                                 max_norm)
    elif method in ("erk", "rk4"):
        ts, zs, status, msg, stats, inv = _run_compiled(system, z, p, grid, method, rtol, atol,
                                                        h if method == "rk4" else None,
                                                        segments, max_norm)
    elif method == "midpoint":
        stats = {"method": method, "newton_tol": newton_tol}
        ts, zs, status, msg, stats, inv = _run_midpoint_compiled(system, z, p, grid, h,
                                                                 newton_tol, stats, max_norm)
    else:
        stats = {"method": method, "newton_iterations": int(newton_iterations)}
        step = memo((system.rhs, system.jac), ("unrolled", int(newton_iterations)),
                    lambda: midpoint_unrolled_step(system.rhs, system.jac, newton_iterations))
        ts, zs, status, msg, stats = run_midpoint(system, z, p, grid, h, step, stats, max_norm)
    samples = np.asarray(zs, dtype=float).reshape(-1, system.dim)
    if inv is None:  # one compiled call for all samples, the parameters shared (not tiled)
        inv = evaluate_rows(system.invariants, samples, p)
    invariants = dict(zip(system.invariant_names, inv, strict=True))
    # state_names prints sympy symbols (~40 µs): once per system
    names = memo((system,), "state_names", lambda: system.state_names)
    return Trajectory(np.asarray(ts, dtype=float), samples, list(names), invariants,
                      list(system.conserved), status, msg, stats)


def _advance_until_failure(make_one: Any, z: np.ndarray, p: np.ndarray, t: float, span: float,
                           halvings: int = 12) -> tuple[float, np.ndarray]:
    """Greedy bisection: the furthest time in ``(t, t + span)`` reachable from ``z``.

    ``make_one(tau)(z, p)`` integrates over a duration ``tau``; steps of span/2, span/4, ...
    are taken from the furthest point reached so far, kept when they succeed.
    """
    done, z_cur, step = 0.0, z, span
    for _ in range(halvings):
        step /= 2
        try:
            z_new = make_one(step)(z_cur, p).reshape(-1)
        except RuntimeError:
            continue
        if np.all(np.isfinite(z_new)):
            done, z_cur = done + step, z_new
    return t + done, z_cur


def _run_whole(system: MetriplecticSystem, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
               segments: int, max_norm: float, make: Any, stats: dict[str, Any],
               make_fine: Any = None
               ) -> tuple[Any, Any, str, str, dict[str, Any]]:
    """The whole grid in one call of ``make(grid[1:] - grid[0])``, its samples checked
    after it (vectorised); if the call fails, :func:`_run_segments` recovers what it can."""
    samples = np.empty((grid.size, z0.size))  # the integrator writes rows 1.. in place
    samples[0] = z0
    body = samples[1:]
    try:
        got = make(grid[1:] - grid[0])(z0, p, body)
    except RuntimeError:
        return _run_segments(system, z0, p, grid, segments, max_norm, make, stats, make_fine)
    if got is not body:  # a fallback that returned its own array
        body[...] = got
    bad, status, msg = check_rows(system, grid[1:], body, p, max_norm)
    return grid[:bad + 1].copy(), samples[:bad + 1], status, msg, stats


def _run_segments(system: MetriplecticSystem, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                  segments: int, max_norm: float, make: Any, stats: dict[str, Any],
                  make_fine: Any = None
                  ) -> tuple[list[float], list[np.ndarray], str, str, dict[str, Any]]:
    """Run an integrator segment by segment; ``make(local_grid)`` gives ``f(z, p) -> (m, n)``.

    Segments keep what was computed when the integrator fails, and let every sample be
    checked (finite, bounded, inside the domain) before it is accepted. When a segment
    fails, the samples before the failure are recovered interval by interval, the last
    reachable time is found by bisection (with ``make_fine``, default ``make``), and the
    stop is classified: domain boundary reached, finite-time blow-up, or solver failure.
    """
    make_fine = make_fine or make
    n = len(grid) - 1
    per = max(1, math.ceil(n / max(1, segments)))
    ts, zs = [float(grid[0])], [z0.copy()]
    cache: dict[int, Any] = {}
    k = 0
    z = z0
    while k < n:
        m = min(per, n - k)
        # the grid is uniform, so segments of equal length share one integrator
        if m not in cache:
            cache[m] = make(grid[k + 1:k + m + 1] - grid[k])
        try:
            out = cache[m](z, p)
        except RuntimeError as err:
            reason = first_line(err, "integrator error")
            dt_out = float(grid[1] - grid[0])
            one = make_fine(np.array([dt_out]))
            for q in range(m):  # recover the whole output intervals before the failure
                try:
                    zq = one(z, p).reshape(-1)
                except RuntimeError:
                    break
                bad, status, msg = check_rows(system, grid[k + q + 1:k + q + 2], zq[None, :],
                                               p, max_norm)
                if status != COMPLETED:
                    return ts, zs, status, msg, stats
                ts.append(float(grid[k + q + 1]))
                zs.append(zq)
                z = zq
            t_last, z_last = _advance_until_failure(lambda tau: make_fine(np.array([tau])), z,
                                                    p, ts[-1], dt_out)
            if t_last > ts[-1] and np.all(np.isfinite(z_last)):
                ts.append(t_last)
                zs.append(z_last)
            status, msg = classify_stop(system, z0, zs[-1], p, ts[-1],
                                         f"{stats['method']}: {reason}", dt_out)
            return ts, zs, status, msg, stats
        seg_t = grid[k + 1:k + m + 1]
        bad, status, msg = check_rows(system, seg_t, out, p, max_norm)
        ts.extend(float(t) for t in seg_t[:bad])
        zs.extend(out[:bad])
        if status != COMPLETED:
            return ts, zs, status, msg, stats
        z = out[-1]
        k += m
    return ts, zs, COMPLETED, "", stats


def _run_cvodes(system: MetriplecticSystem, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                rtol: float, atol: float, segments: int, max_norm: float
                ) -> tuple[list[float], list[np.ndarray], str, str, dict[str, Any]]:
    # 10^5 steps per output interval is far above what a regular trajectory needs and
    # keeps a run into a singularity from grinding for seconds
    opts = {"abstol": atol, "reltol": rtol, "linear_multistep_method": "adams",
            "max_num_steps": 100_000}
    stats: dict[str, Any] = {"method": "cvodes", "rtol": rtol, "atol": atol}

    def build(local: np.ndarray, o: dict[str, Any]) -> ca.Function:
        zs_sym, ps_sym = system.rhs.sx_in()
        dae = {"x": zs_sym, "p": ps_sym, "ode": system.rhs(zs_sym, ps_sym)}
        return ca.integrator("F", "cvodes", dae, 0.0, list(local), o)

    def make(local: np.ndarray, o: dict[str, Any] = opts) -> Any:
        f = memo((system.rhs,), ("cvodes", local.tobytes(), tuple(sorted(o.items()))),
                 lambda: build(local, o))

        call = memo((f,), "buffered", lambda: BufferedCall(f, ["x0", "p"], ["xf"]))

        def run(z: np.ndarray, pp: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
            # the buffer interface writes into numpy directly (a DM conversion of 10^3
            # samples costs 0.2 ms) but leaves no CVODES statistics (n_steps) behind
            out = np.empty((local.size, z.size)) if out is None else out
            if call.call([z, pp], [out]):
                return out
            # on failure, the ordinary call raises with CVODES' message
            out = np.asarray(f(x0=z, p=pp)["xf"]).T
            stats["n_steps"] = stats.get("n_steps", 0) + int(f.stats().get("nsteps", 0) or 0)
            return out

        return run

    fine = {**opts, "max_num_steps": 5_000}  # bisection near a failure: fail fast
    return _run_whole(system, z0, p, grid, segments, max_norm, make, stats,
                      lambda local: make(local, fine))


def _run_compiled(system: MetriplecticSystem, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                  method: str, rtol: float, atol: float, step_size: float | None,
                  segments: int, max_norm: float
                  ) -> tuple[Any, Any, str, str, dict[str, Any], np.ndarray | None]:
    """``"erk"`` (adaptive, ``step_size`` None) or ``"rk4"`` (fixed ``step_size``), compiled.

    The whole grid and the invariants at every sample in one compiled call, its samples
    checked after it (vectorised); if that call fails, :func:`_run_segments` recovers what
    it can (the invariants are then left to the caller, None)."""
    stats: dict[str, Any] = ({"method": method, "rtol": rtol, "atol": atol} if step_size is None
                             else {"method": method, "dt": step_size})

    def make(local: np.ndarray, compile: bool = True) -> Any:
        ci = compiled_integrator(system.rhs, grid=local, t0=0.0, method=method,
                                 rtol=rtol, atol=atol, step_size=step_size, compile=compile)
        if not compile:
            return lambda z, pp, out=None: ci.integrate(z, pp)
        stats["compiled"] = ci.compiled
        stats["cache_hit"] = ci.cache_hit
        f = ci.function
        call = memo((f,), "buffered", lambda: BufferedCall(f, ["x0", "p"], ["xf"]))

        def run(z: np.ndarray, pp: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
            out = np.empty((local.size, z.size)) if out is None else out
            if call.call([z, pp], [out]):
                return out
            return ci(z, pp)  # the ordinary call raises with CasADi's message

        return run

    whole = _compiled_whole(system, z0, p, grid, method, rtol, atol, step_size, stats)
    if whole is None:
        # bisection near a failure: not worth compiling
        return (*_run_segments(system, z0, p, grid, segments, max_norm, make, stats,
                               lambda local: make(local, compile=False)), None)
    samples, inv = whole
    bad, status, msg = check_rows(system, grid[1:], samples[1:], p, max_norm)
    return grid[:bad + 1].copy(), samples[:bad + 1], status, msg, stats, inv[:, :bad + 1]


def _compiled_whole(system: MetriplecticSystem, z0: np.ndarray, p: np.ndarray,
                    grid: np.ndarray, method: str, rtol: float, atol: float,
                    step_size: float | None, stats: dict[str, Any]
                    ) -> tuple[np.ndarray, np.ndarray] | None:
    """(samples, invariants) of the whole grid from one call of the compiled integrator
    with the invariants as monitors (row ``k`` of ``invariants`` is output ``k`` of
    ``system.invariants`` at every sample), or None if the call failed."""
    ci, call = whole_grid_integrator(system.rhs, system.invariants, grid, method, rtol, atol,
                                     step_size)
    stats["compiled"] = ci.compiled
    stats["cache_hit"] = ci.cache_hit
    samples = np.empty((grid.size, z0.size))  # the integrator writes rows 1.. in place
    samples[0] = z0
    inv = np.empty((len(system.invariant_names), grid.size))
    if not call.call([z0, p], [samples[1:], *inv]):
        return None
    return samples, inv


def _run_midpoint_compiled(system: MetriplecticSystem, z0: np.ndarray, p: np.ndarray,
                           grid: np.ndarray, h: float, newton_tol: float, stats: dict[str, Any],
                           max_norm: float) -> tuple[Any, Any, str, str, dict[str, Any], Any]:
    """``"midpoint"``: the whole grid and the invariants at every sample in one compiled call,
    accepted if every Newton residual before the first bad sample is within ``newton_tol``;
    else the rootfinder (the invariants are then left to the caller, None)."""
    out_dt = float(grid[1] - grid[0])
    n = len(grid) - 1
    sub = max(1, int(round(out_dt / h)))
    step, target = np.array(out_dt / sub), np.array(NEWTON_TARGET * float(newton_tol))
    for iterations in NEWTON_ITERATIONS:
        call = compiled_midpoint(system, sub, n, iterations)
        if call is None:
            break
        samples = np.empty((n + 1, system.dim))  # the call writes rows 1.. in place
        samples[0] = z0
        res, inv = np.empty(n), np.empty((len(system.invariant_names), n + 1))
        if not call.call([z0, p, step, target], [samples[1:], res, *inv]):
            break
        bad, status, msg = check_rows(system, grid[1:], samples[1:], p, max_norm)
        if np.all(res[:bad] <= newton_tol):
            stats.update({"dt": out_dt / sub, "n_steps": bad * sub, "compiled": True,
                          "newton_iterations": iterations})
            return (grid[:bad + 1].copy(), samples[:bad + 1], status, msg, stats,
                    inv[:, :bad + 1])
    stats["compiled"] = False
    solver = memo((system.rhs,), ("solver", newton_tol),
                  lambda: midpoint_solver(system, newton_tol))
    return (*run_midpoint(system, z0, p, grid, h, solver, stats, max_norm), None)
