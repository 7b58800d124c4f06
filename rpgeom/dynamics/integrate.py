r"""Simulation of a model: :func:`simulate`, one trajectory at a time.

``simulate(model, z0, t_final, solver)`` integrates any
:class:`~rpgeom.dynamics.model.NumericModel` (a :class:`rpgeom.MetriplecticSystem`, a
model on a large matrix algebra, ...) with a solver object of
:mod:`rpgeom.dynamics.solvers` (default :class:`~rpgeom.dynamics.solvers.Dopri5`); the
keyword spelling ``method="erk", rtol=...`` names the same objects
(:func:`~rpgeom.dynamics.solvers.as_solver`).

Before it runs, the gate (:func:`rpgeom.dynamics.gate.admit_run`) applies the
admissibility rule; after it, the entropy monitor
(:func:`rpgeom.dynamics.admissibility.monitor_entropy`) gives a trajectory whose entropy
fell the status ``entropy_decreased``. A trajectory that leaves the state domain (e.g.
:math:`\Gamma\cdot L \le 0` for a logarithmic entropy), diverges (non-finite or
:math:`|z| >` ``max_norm``), whose invariants become non-finite, or whose integrator fails
stops there: the result keeps the part computed, ``status`` (a
:class:`rpgeom.dynamics.status.Status`) says what happened and at which time, and no NaN is
ever returned as a state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from rpgeom.dynamics.admissibility import monitor_entropy
from rpgeom.dynamics.gate import admit_run
from rpgeom.dynamics.model import NumericModel
from rpgeom.dynamics.sample_checks import evaluate_rows, memo
from rpgeom.dynamics.solvers import Solver, as_solver
from rpgeom.dynamics.trajectory import Trajectory

__all__ = ["simulate"]


_GRIDS: dict[tuple[float, int], np.ndarray] = {}


def _grid(t_final: float, n_out: int) -> np.ndarray:
    """The output grid (memoised: callers copy what they hand out)."""
    grid = _GRIDS.get((t_final, n_out))
    if grid is None:
        if len(_GRIDS) >= 256:
            _GRIDS.clear()
        grid = _GRIDS[t_final, n_out] = np.linspace(0.0, t_final, n_out + 1)
    return grid


def _state(system: NumericModel, z0: Sequence[float] | np.ndarray) -> np.ndarray:
    """:meth:`~rpgeom.dynamics.system.MetriplecticSystem.check_state`, with the usual case
    (right length, finite, no domain constraints) checked by one numpy reduction."""
    arr = np.ascontiguousarray(z0, dtype=float).reshape(-1)
    # the sum of the entries is finite only if every entry is (an overflow falls through)
    if arr.size == system.dim and not system.state_constraints and math.isfinite(arr.sum()):
        return arr
    return np.ascontiguousarray(system.check_state(z0))


def simulate(system: NumericModel, z0: Sequence[float] | np.ndarray, t_final: float,
             solver: Solver | str | None = None, *, n_out: int = 1000, max_norm: float = 1e8,
             segments: int = 20, params: dict[str, float] | None = None,
             allow_indefinite: bool = False, method: str | None = None,
             **options: Any) -> Trajectory:
    """Integrate ``system`` from ``z0`` over ``[0, t_final]``.

    Parameters
    ----------
    system : NumericModel
    z0 : array_like, the initial state (length ``system.dim``)
    t_final : float > 0
    solver : Solver or str, optional
        A solver object of :mod:`rpgeom.dynamics.solvers` (default ``Dopri5()``, which
        switches to CVODES where the problem is stiff) or its name.
    n_out : number of output intervals (``n_out + 1`` samples including t = 0).
    max_norm : a state with larger Euclidean norm counts as diverged.
    segments : the adaptive methods integrate the whole grid in one compiled call and check
        the samples after it; if that call fails, they run again segment by segment (this
        many) so a failure keeps what was computed.
    params : parameter values overriding the system's.
    allow_indefinite : run although the dissipation is proven indefinite (the gate,
        :mod:`rpgeom.dynamics.gate`).
    method, **options
        The keyword spelling of the solver (``method="rk4", dt=0.01``; ``rtol``, ``atol``,
        ``newton_tol``, ``newton_iterations``): see :func:`~rpgeom.dynamics.solvers.as_solver`.
    """
    if method is not None and solver is not None:
        raise ValueError("give either solver or method, not both")
    run_with = as_solver(solver if solver is not None else method, **options)
    if not (isinstance(t_final, (int, float)) and math.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final must be a positive finite number, got {t_final!r}")
    if isinstance(n_out, bool) or not isinstance(n_out, (int, np.integer)) or n_out < 1:
        raise ValueError(f"n_out must be an integer >= 1, got {n_out!r}")
    admit_run(system, "simulate", allow_indefinite)
    if params:
        system = system.with_parameters(**params)
    z = _state(system, z0)
    p = np.ascontiguousarray(system.parameter_vector, dtype=float)
    grid = _grid(float(t_final), int(n_out))
    ts, zs, status, msg, stats, inv = run_with.integrate(system, z, p, grid, max_norm, segments)
    samples = np.asarray(zs, dtype=float).reshape(-1, system.dim)
    if inv is None:  # one compiled call for all samples, the parameters shared (not tiled)
        inv = evaluate_rows(system.invariants, samples, p)
    invariants = dict(zip(system.invariant_names, inv, strict=True))
    # state_names prints sympy symbols (~40 µs): once per system
    names = memo((system,), "state_names", lambda: system.state_names)
    stats = {**stats, "solver": run_with.describe()}
    traj = Trajectory(np.asarray(ts, dtype=float), samples, list(names), invariants,
                      list(system.conserved), status, msg, stats)
    return monitor_entropy(traj)
