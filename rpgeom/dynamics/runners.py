r"""The integration loops behind the solver objects of :mod:`rpgeom.dynamics.solvers`.

Each ``run_*`` function integrates one model (:class:`rpgeom.dynamics.model.NumericModel`)
from ``z0`` over ``grid`` and returns ``(ts, zs, status, message, stats, invariants)``:
the times and states computed (every sample checked: finite, bounded, inside the domain),
a status of :class:`rpgeom.dynamics.status.Status` with its message, the solver
statistics, and the invariants at the samples when the compiled call computed them
(``None``: the caller evaluates them). A failure keeps what was computed.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from rpgeom.compile.compiled import BufferedCall, compiled_integrator, whole_grid_integrator
from rpgeom.dynamics.midpoint import (
    NEWTON_ITERATIONS,
    NEWTON_TARGET,
    compiled_midpoint,
    midpoint_solver,
    run_midpoint,
)
from rpgeom.dynamics.sample_checks import check_rows, classify_stop, first_line, memo
from rpgeom.dynamics.status import COMPLETED, FAILED
from rpgeom.dynamics.steps import midpoint_unrolled_step

if TYPE_CHECKING:
    from rpgeom.dynamics.model import NumericModel as NumericModel

__all__ = ["run_cvodes", "run_compiled", "run_midpoint_compiled", "run_unrolled"]

#: Steps per output interval of the uncompiled erk that locates a failure.
_FINE_STEPS = 500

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


def _run_whole(system: NumericModel, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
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


def _run_segments(system: NumericModel, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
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


def run_cvodes(system: NumericModel, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
               rtol: float, atol: float, max_num_steps: int, segments: int, max_norm: float,
               multistep: str = "adams"
               ) -> tuple[Any, Any, str, str, dict[str, Any], None]:
    """SUNDIALS CVODES (``multistep``: ``"adams"``, Adams–Moulton, or ``"bdf"``) over the
    whole grid, segments on failure.

    CVODES' own diagnostics ("t + h = t", "mxstep steps taken") and CasADi's warnings of a
    non-finite right-hand side ("Inf detected for output ode", once per failed attempt) are
    not printed: the failure reaches the status message through the exception CasADi raises.
    """
    # max_num_steps per output interval: far above what a regular trajectory needs, and it
    # keeps a run into a singularity from grinding for seconds
    opts = {"abstol": atol, "reltol": rtol, "linear_multistep_method": multistep,
            "max_num_steps": int(max_num_steps), "disable_internal_warnings": True,
            "show_eval_warnings": False}
    stats: dict[str, Any] = {"method": "cvodes", "rtol": rtol, "atol": atol}
    if multistep != "adams":
        stats["multistep"] = multistep

    def build(local: np.ndarray, o: dict[str, Any]) -> ca.Function:
        # an SX right-hand side stays SX inside CVODES; any other (MX) is called as it is
        rhs = system.rhs
        syms: list[Any] = rhs.sx_in() if rhs.is_a("SXFunction") else rhs.mx_in()
        dae = {"x": syms[0], "p": syms[1], "ode": rhs(*syms)}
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

    fine = {**opts, "max_num_steps": min(5_000, int(max_num_steps))}  # near a failure: fail fast
    return (*_run_whole(system, z0, p, grid, segments, max_norm, make, stats,
                        lambda local: make(local, fine)), None)


def run_compiled(system: NumericModel, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                 method: str, rtol: float, atol: float, step_size: float | None,
                 segments: int, max_norm: float, max_num_steps: int = 1_000_000,
                 max_total_steps: int = 5_000_000
                  ) -> tuple[Any, Any, str, str, dict[str, Any], np.ndarray | None]:
    """``"erk"`` (adaptive, ``step_size`` None) or ``"rk4"`` (fixed ``step_size``), compiled.

    The whole grid and the invariants at every sample in one compiled call, its samples
    checked after it (vectorised); if that call fails, :func:`_run_segments` recovers what
    it can (the invariants are then left to the caller, None). ``"erk"`` takes at most
    ``max_num_steps`` steps per output interval and, shared out evenly, ``max_total_steps``
    in all: a stiff problem fails in a bounded time instead of grinding."""
    stats: dict[str, Any] = ({"method": method, "rtol": rtol, "atol": atol} if step_size is None
                             else {"method": method, "dt": step_size})
    per = max(1, min(int(max_num_steps), math.ceil(max_total_steps / max(1, grid.size - 1))))

    def make(local: np.ndarray, compile: bool = True) -> Any:
        # uncompiled (the bisection near a failure): a step costs ~0.1 ms, so fail fast
        ci = compiled_integrator(system.rhs, grid=local, t0=0.0, method=method,
                                 rtol=rtol, atol=atol, step_size=step_size, compile=compile,
                                 max_num_steps=per if compile else min(per, _FINE_STEPS))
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

    whole = _compiled_whole(system, z0, p, grid, method, rtol, atol, step_size, stats, per)
    if whole is None:
        # bisection near a failure: not worth compiling
        ts, zs, status, msg, stats = _run_segments(system, z0, p, grid, segments, max_norm, make,
                                                   stats, lambda local: make(local, compile=False))
        if status == FAILED and step_size is None:
            msg += (f" (at most {per} steps per output interval: if the problem is stiff, "
                    "the dopri5 solver (the default; --method dopri5) switches to cvodes where "
                    "it is, and cvodes (--method cvodes) is implicit)")
        return ts, zs, status, msg, stats, None
    samples, inv = whole
    bad, status, msg = check_rows(system, grid[1:], samples[1:], p, max_norm)
    return grid[:bad + 1].copy(), samples[:bad + 1], status, msg, stats, inv[:, :bad + 1]


def _compiled_whole(system: NumericModel, z0: np.ndarray, p: np.ndarray,
                    grid: np.ndarray, method: str, rtol: float, atol: float,
                    step_size: float | None, stats: dict[str, Any], max_num_steps: int
                    ) -> tuple[np.ndarray, np.ndarray] | None:
    """(samples, invariants) of the whole grid from one call of the compiled integrator
    with the invariants as monitors (row ``k`` of ``invariants`` is output ``k`` of
    ``system.invariants`` at every sample), or None if the call failed."""
    ci, call = whole_grid_integrator(system.rhs, system.invariants, grid, method, rtol, atol,
                                     step_size, max_num_steps)
    stats["compiled"] = ci.compiled
    stats["cache_hit"] = ci.cache_hit
    samples = np.empty((grid.size, z0.size))  # the integrator writes rows 1.. in place
    samples[0] = z0
    inv = np.empty((len(system.invariant_names), grid.size))
    if not call.call([z0, p], [samples[1:], *inv]):
        return None
    return samples, inv


def run_midpoint_compiled(system: NumericModel, z0: np.ndarray, p: np.ndarray,
                          grid: np.ndarray, h: float, newton_tol: float, max_norm: float
                          ) -> tuple[Any, Any, str, str, dict[str, Any], Any]:
    """``"midpoint"``: the whole grid and the invariants at every sample in one compiled call,
    accepted if every Newton residual before the first bad sample is within ``newton_tol``;
    else the rootfinder (the invariants are then left to the caller, None)."""
    stats: dict[str, Any] = {"method": "midpoint", "newton_tol": newton_tol}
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


def run_unrolled(system: NumericModel, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                 h: float, iterations: int, max_norm: float
                 ) -> tuple[Any, Any, str, str, dict[str, Any], None]:
    """``"midpoint_unrolled"``: ``iterations`` unrolled Newton iterations per step of ``h``."""
    stats = {"method": "midpoint_unrolled", "newton_iterations": int(iterations)}
    step = memo((system.rhs, system.jac), ("unrolled", int(iterations)),
                lambda: midpoint_unrolled_step(system.rhs, system.jac, iterations))
    return (*run_midpoint(system, z0, p, grid, h, step, stats, max_norm), None)
