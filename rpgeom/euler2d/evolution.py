r"""Run the Zeitlin model to a final time or to a steady state, recording the invariants.

:func:`evolve` steps a :class:`~rpgeom.euler2d.zeitlin.ZeitlinModel` with a solver of
:mod:`rpgeom.euler2d.integrators` and records, every ``record_every`` steps (default
:data:`RECORD_EVERY`) and at the last, the time, the energy
:math:`H`, the entropy :math:`S`, the Casimirs :math:`c_2..c_K` and the steadiness
:math:`\|[P, W]\|/(\|P\|\|W\|)`. It stops at ``t_final`` or, with ``steady_tol``, as soon as
the steadiness (then computed after every step) is below it (a steady Euler flow:
:math:`[P, W] = 0`, the relaxed state of selective decay). A non-finite state is an error
(:class:`NonFiniteStateError`), never a result. The step budget is ``max_steps`` and the
steps run with ``blas_threads`` BLAS threads (:class:`rpgeom.core.limits.Limits`).

``relax`` has one meaning in rpgeom, :func:`rpgeom.dynamics.stability.relax` (integrate,
then polish to an :class:`~rpgeom.dynamics.stability.Equilibrium`); this module *evolves* a
field and returns the record of the run, a :class:`FieldRun`.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, final

import numpy as np
from threadpoolctl import threadpool_limits

from rpgeom.core.limits import limits
from rpgeom.euler2d.initial import check_vorticity
from rpgeom.euler2d.integrators import FieldSolver, NonFiniteStateError, as_field_solver
from rpgeom.euler2d.zeitlin import ZeitlinModel

__all__ = ["FieldRun", "evolve", "Progress", "blas_thread_limit", "RECORD_EVERY"]

#: Default of ``evolve(record_every=...)``: the invariants every 10 steps.
RECORD_EVERY = 10

#: ``progress(step, n_steps, t, steadiness)`` called after every step.
Progress = Callable[[int, int, float, float], None]


@final
@dataclass(frozen=True, eq=False)
class FieldRun:
    """A recorded run.

    Attributes
    ----------
    t, energy, entropy, steadiness : ndarray, shape (n,)
        At the initial state and after every ``record_every``-th step and the last.
    casimirs : ndarray, shape (n, K - 1)
        :math:`c_k = \\mathrm{tr}((-iW)^k)`, columns ``k = 2..K``.
    initial, final : ndarray, shape (N, N)
        The first and last states.
    converged : bool
        The steadiness fell below ``steady_tol`` (False if no ``steady_tol`` was given).
    method : str
    iterations : int
        Total solver iterations.
    min_entropy_change : float
        The smallest per-step change of S (>= minus the tolerance, by construction).
    n_steps : int
        The steps taken (-1: one per recorded row after the first).
    """

    t: np.ndarray
    energy: np.ndarray
    entropy: np.ndarray
    casimirs: np.ndarray
    steadiness: np.ndarray
    initial: np.ndarray
    final: np.ndarray
    converged: bool
    steady_tol: float | None
    method: str
    iterations: int
    min_entropy_change: float
    n_steps: int = -1

    @property
    def steps(self) -> int:
        """The steps taken (the record has fewer rows when it was taken every k steps)."""
        return int(self.t.size - 1) if self.n_steps < 0 else self.n_steps

    def relative_changes(self) -> dict[str, float]:
        """Final minus initial over ``|initial|`` of H, S and each :math:`c_k`."""
        out = {"H": _rel(self.energy), "S": _rel(self.entropy)}
        for j in range(self.casimirs.shape[1]):
            out[f"c{j + 2}"] = _rel(self.casimirs[:, j])
        return out

    def energy_drift(self) -> float:
        """:math:`\\max_n |H_n - H_0| / |H_0|`."""
        return float(np.max(np.abs(self.energy - self.energy[0])) / abs(self.energy[0]))

    def summary(self) -> dict[str, Any]:
        """The run in plain numbers (JSON-ready)."""
        return {"method": self.method, "steps": self.steps, "t_final": float(self.t[-1]),
                "converged": self.converged, "steady_tol": self.steady_tol,
                "steadiness": {"initial": float(self.steadiness[0]),
                               "final": float(self.steadiness[-1])},
                "energy": {"initial": float(self.energy[0]), "final": float(self.energy[-1]),
                           "max_relative_drift": self.energy_drift()},
                "entropy": {"initial": float(self.entropy[0]),
                            "final": float(self.entropy[-1]),
                            "min_step_change": self.min_entropy_change,
                            "monotone": bool(np.all(np.diff(self.entropy) >= 0)
                                             or self.min_entropy_change >= 0)},
                "casimirs": {f"c{j + 2}": {"initial": float(self.casimirs[0, j]),
                                           "final": float(self.casimirs[-1, j])}
                             for j in range(self.casimirs.shape[1])},
                "relative_change": self.relative_changes(),
                "solver_iterations": self.iterations}


def _rel(x: np.ndarray) -> float:
    return float((x[-1] - x[0]) / abs(x[0])) if x[0] != 0 else float(x[-1] - x[0])


def blas_thread_limit() -> contextlib.AbstractContextManager[Any]:
    """A ``with`` block in which BLAS uses ``limits().blas_threads`` threads (0: unchanged).

    The products of a relaxation are small (N x N, N <= 256): more BLAS threads contend
    more than they help, on a shared machine several times over (see docs/limits.rst for
    the measured ratio).
    """
    n = limits().blas_threads
    return threadpool_limits(limits=n, user_api="blas") if n > 0 else contextlib.nullcontext()


def _check_times(t_final: float, dt: float) -> int:
    if not (math.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final must be a finite number > 0, got {t_final}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a finite number > 0, got {dt}")
    steps = math.ceil(t_final / dt - 1e-9)
    most = limits().max_steps  # checked before anything is allocated
    if steps > most:
        raise ValueError(f"t_final / dt = {steps} steps exceeds the budget of {most} "
                         "(RPGEOM_MAX_STEPS)")
    return max(steps, 1)


def evolve(model: ZeitlinModel, w0: np.ndarray, t_final: float, dt: float,
          method: FieldSolver | str = "midpoint", steady_tol: float | None = None,
          progress: Progress | None = None, record_every: int = RECORD_EVERY) -> FieldRun:
    """Step from ``w0`` to ``t_final`` (the last step shortened to land on it) or to steadiness.

    Parameters
    ----------
    model : ZeitlinModel
    w0 : ndarray, shape (N, N)
        Initial vorticity (checked: skew-Hermitian, traceless, finite).
    t_final, dt : float
        Final time and step, both > 0.
    method : FieldSolver or {"midpoint", "isospectral"}
        A field solver of :mod:`rpgeom.euler2d.integrators` (``FixedPointMidpoint(tol)``,
        ``Isospectral(tol)``) or its name.
    steady_tol : float, optional
        Stop once :math:`\\|[P, W]\\|/(\\|P\\|\\|W\\|)` < ``steady_tol`` (tested after every
        step).
    progress : callable, optional
        ``progress(step, n_steps, t, steadiness)`` after every recorded step.
    record_every : int >= 1
        H, S, the Casimirs and the steadiness are recorded at the start, every
        ``record_every`` steps and at the last step (the record costs about a quarter of an
        isospectral step: recorded every step, it would be most of the overhead of a run
        over its steps).

    Raises
    ------
    NonFiniteStateError, EntropyDecreaseError, SolverError
        From the steps (see :mod:`rpgeom.euler2d.integrators`).
    """
    solver = as_field_solver(method)
    if steady_tol is not None and not (math.isfinite(steady_tol) and steady_tol > 0):
        raise ValueError(f"steady_tol must be a finite number > 0, got {steady_tol}")
    if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 1:
        raise ValueError(f"record_every must be an integer >= 1, got {record_every!r}")
    n_steps = _check_times(t_final, dt)
    w = check_vorticity(w0, "initial vorticity")
    if w.shape[0] != model.n:
        raise ValueError(f"initial vorticity is {w.shape[0]} x {w.shape[0]}, the model has "
                         f"N = {model.n}")
    with blas_thread_limit():
        return _run(model, solver, w, np.array(w0), t_final, dt, n_steps, steady_tol,
                    progress, record_every)


def _run(model: ZeitlinModel, solver: FieldSolver, w: np.ndarray, w0: np.ndarray,
         t_final: float, dt: float, n_steps: int, steady_tol: float | None,
         progress: Progress | None, every: int) -> FieldRun:
    """The step loop of :func:`evolve` (its arguments checked)."""
    step = solver.step
    iterations, min_ds, t, converged, k = 0, math.inf, 0.0, False, 0
    previous: np.ndarray | None = None
    history: list[np.ndarray] = []  # the iterates of the last steps of size dt, newest first
    rows = [_record(model, w, 0.0)]
    for k in range(1, n_steps + 1):
        h = min(dt, t_final - t) if k == n_steps else dt
        # the extrapolated starting guesses assume equal steps (the last one may be shorter)
        same = h == dt
        new, info = step(model, w, h, previous=previous if same else None,
                         history=history if same else ())
        previous, w = w, new
        if not np.all(np.isfinite(w)):
            raise NonFiniteStateError(f"step {k} (t = {t + h:.6g}): the state has "
                                      "non-finite entries")
        if info.iterate is not None and same:
            history.insert(0, info.iterate)
            del history[3:]
        t = t_final if k == n_steps else k * dt
        iterations += info.iterations
        min_ds = min(min_ds, info.entropy_change)
        steady = None if steady_tol is None else model.steadiness(w)
        converged = steady is not None and steady_tol is not None and steady < steady_tol
        if k % every == 0 or k == n_steps or converged:
            rows.append(_record(model, w, t, steady))
            if progress is not None:
                progress(k, n_steps, t, rows[-1][-1])
        if converged:
            break
    data = np.array(rows)
    return FieldRun(t=data[:, 0], energy=data[:, 1], entropy=data[:, 2],
                    casimirs=data[:, 3:-1], steadiness=data[:, -1], initial=w0, final=w,
                    converged=converged, steady_tol=steady_tol, method=solver.name,
                    iterations=iterations, min_entropy_change=float(min_ds), n_steps=k)


def _record(model: ZeitlinModel, w: np.ndarray, t: float,
            steady: float | None = None) -> list[float]:
    row = [t, model.energy(w), model.entropy(w), *model.casimirs(w),
           model.steadiness(w) if steady is None else steady]
    if not all(math.isfinite(x) for x in row):
        raise NonFiniteStateError(f"t = {t:.6g}: non-finite invariants")
    return row
