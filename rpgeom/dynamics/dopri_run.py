r"""The loop behind :class:`rpgeom.dynamics.solvers.Dopri5`: compiled Dormand–Prince 5(4),
dense output, and a switch to CVODES where the problem turns out stiff.

:func:`run_dopri` integrates the whole grid and the invariants at every sample in one call
of the compiled loop (:mod:`rpgeom.compile.dopri`) and checks the samples after it. Where
the loop's stiffness test fires (Hairer's estimate of :math:`h|\lambda|` along the accepted
steps, see :mod:`rpgeom.compile.dopri_c`), the rest of the grid is integrated by CVODES
with BDF from the last sample, and the trajectory's stats say so
(``stiff_switch``: the time and the estimate). Without a C compiler (and no cached
library), for a right-hand side CasADi cannot write as C, or above
:data:`~rpgeom.compile.dopri.MAX_DIM` states, the whole run is CVODES
(``stats["fallback"]`` says why).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from rpgeom.compile.dopri import MAX_DIM, DopriRun, dopri_loop
from rpgeom.dynamics.runners import run_cvodes
from rpgeom.dynamics.sample_checks import check_rows, classify_stop
from rpgeom.dynamics.status import COMPLETED, FAILED

if TYPE_CHECKING:
    from rpgeom.dynamics.model import NumericModel

__all__ = ["run_dopri"]

_REASONS = {
    "budget": "step budget spent ({steps} steps; more than max_num_steps={per} between two "
              "samples or {total} in all) at t = {t:.6g}: the problem may be stiff or the "
              "tolerances too tight (method='cvodes' is implicit)",
    "small_step": "step size too small at t = {t:.6g} (the solution may be singular there)",
    "rhs_failed": "the right-hand side failed at t = {t:.6g}",
    "stiff": "stiff at t = {t:.6g}: h*|lambda| = {hl:.3g} > 3.25 for 15 steps (the step size "
             "is bounded by stability, not accuracy); method='cvodes' is implicit",
}


def run_dopri(system: NumericModel, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
              rtol: float, atol: float, max_num_steps: int, max_total_steps: int,
              switch: bool, segments: int, max_norm: float
              ) -> tuple[Any, Any, str, str, dict[str, Any], Any]:
    """``"dopri5"`` over ``grid``; ``switch``: continue with CVODES (BDF) where stiff, else
    stop there (status ``failed``). See the module docstring."""
    stats: dict[str, Any] = {"method": "dopri5", "rtol": rtol, "atol": atol}
    try:
        loop = dopri_loop(system.rhs, system.invariants) if system.dim <= MAX_DIM else None
    except RuntimeError as err:  # CasADi cannot generate this RHS as C, or gcc failed on it
        loop, why = None, f"cannot compile the loop ({str(err).strip().splitlines()[-1]})"
    else:
        why = "no C compiler" if system.dim <= MAX_DIM else f"more than {MAX_DIM} states"
    if loop is None:
        ts, zs, status, msg, rest, inv = run_cvodes(system, z0, p, grid, rtol, atol,
                                                    max_num_steps, segments, max_norm)
        return ts, zs, status, msg, {**rest, "fallback": f"dopri5: {why}: cvodes"}, inv
    run = loop.run(z0, p, grid, rtol, atol, max_steps=max_num_steps,
                   max_total_steps=max_total_steps, max_norm=max_norm)
    stats.update(run.stats, compiled=True, cache_hit=loop.cache_hit)
    k = run.written
    if run.status == "ok" and not system.state_constraints:
        # the loop checked every sample (finite, |z| <= max_norm): nothing else to check
        return grid.copy(), run.samples, COMPLETED, "", stats, run.monitors
    bad, status, msg = check_rows(system, grid[1:k + 1], run.samples[1:k + 1], p, max_norm)
    if status != COMPLETED or run.status in ("ok", "diverged"):
        # a bad sample ends the trajectory before anything the loop says about later times
        return (grid[:bad + 1].copy(), run.samples[:bad + 1], status, msg, stats,
                run.monitors[:, :bad + 1])
    reason = _REASONS[run.status].format(steps=run.stats["n_steps"], per=max_num_steps,
                                         total=max_total_steps, t=run.t_reached,
                                         hl=run.stats["h_lambda"])
    if run.status == "stiff" and switch:
        return _switch(system, run, p, grid, rtol, atol, max_num_steps, segments, max_norm,
                       stats)
    ts, zs = grid[:k + 1].copy(), run.samples[:k + 1]
    if run.t_reached > ts[-1] and np.all(np.isfinite(run.z_reached)):
        ts, zs = np.append(ts, run.t_reached), np.vstack([zs, run.z_reached])
    if run.status == "stiff":
        return ts, zs, FAILED, f"dopri5: {reason}", stats, None
    status, msg = classify_stop(system, z0, zs[-1], p, float(ts[-1]), f"dopri5: {reason}",
                                float(grid[1] - grid[0]))
    return ts, zs, status, msg, stats, None


def _switch(system: NumericModel, run: DopriRun, p: np.ndarray, grid: np.ndarray,
            rtol: float, atol: float, max_num_steps: int, segments: int, max_norm: float,
            stats: dict[str, Any]) -> tuple[Any, Any, str, str, dict[str, Any], Any]:
    """The grid from the last sample of ``run`` on by CVODES (BDF), joined to ``run``."""
    k = run.written
    stats["stiff_switch"] = {"t": run.t_reached, "h_lambda": run.stats["h_lambda"],
                             "from_sample": k, "to": "cvodes(bdf)"}
    ts, zs, status, msg, rest, _ = run_cvodes(system, run.samples[k], p, grid[k:], rtol, atol,
                                              max_num_steps, segments, max_norm, "bdf")
    if "n_steps" in rest:
        stats["cvodes_n_steps"] = rest["n_steps"]
    zs = np.vstack([run.samples[:k], np.asarray(zs, dtype=float).reshape(-1, run.samples.shape[1])])
    return np.concatenate([grid[:k], np.asarray(ts, dtype=float)]), zs, status, msg, stats, None
