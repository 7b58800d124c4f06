"""How a batch is integrated: :class:`BatchSettings` (one frozen object, documented fields).

:func:`rpgeom.simulate_batch` takes either ``settings=BatchSettings(...)`` or the same
fields as keywords (``simulate_batch(system, z0s, 50.0, method="erk")``); the settings
hold the numerics, while the data (states, parameters) and the run-time hooks
(``progress``, ``dask``) stay arguments of the call.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, final

from rpgeom.compile.compiled import ADAPTIVE_ATOL, ADAPTIVE_RTOL
from rpgeom.dynamics.solvers import Solver, as_solver
from rpgeom.dynamics.steps import UNROLLED_ITERATIONS

__all__ = ["BatchSettings"]


@final
@dataclass(frozen=True)
class BatchSettings:
    """The numerics of a batch (validated on construction).

    Parameters
    ----------
    solver : Solver, optional
        A batch solver of :mod:`rpgeom.dynamics.solvers` (``RK4``, ``Erk``,
        ``UnrolledMidpoint``). Without it, ``method`` and the option fields below spell it
        (:func:`~rpgeom.dynamics.solvers.as_solver`); with it, those fields are set from it.
    method : {"rk4", "erk", "midpoint_unrolled"}
        Fixed-step RK4 (:func:`rpgeom.dynamics.steps.rk4_step`), CasADi's adaptive RK 5(4)
        with ``rtol``/``atol``, or the unrolled-Newton implicit midpoint rule
        (:func:`rpgeom.dynamics.steps.midpoint_unrolled_step`, ``newton_iterations``), which keeps
        the quadratic invariants.
    dt : float, optional
        Fixed step (default :data:`~rpgeom.dynamics.solvers.BATCH_DT`), shortened so that
        each check interval holds a whole number of steps; the step used is ``result.dt``.
    n_samples : int
        If > 0, also return the states at ``n_samples + 1`` equally spaced times (the
        samples are then the check times).
    n_checks : int
        Number of check times when ``n_samples == 0``.
    threads : int
        Threads of ``Function.map(chunk, "thread", threads)`` (at least 1).
    chunk_size : int, optional
        Trajectories per call (default: about ``N / 20``, between 64 and 4096, a
        multiple of ``threads``). An interrupt keeps every finished chunk.
    field_tol : float
        ``"converged"`` iff :math:`|f(z(t_f))| <` ``field_tol``.
    max_norm : float
        ``"diverged"`` once :math:`|z| >` ``max_norm`` (or non-finite) at a check time.
    rtol, atol, max_num_steps : float, float, int
        Options of ``"erk"``.
    newton_iterations : int
        Newton iterations per ``"midpoint_unrolled"`` step.
    on_invalid : {"raise", "mark"}
        Initial states outside the domain: refuse them, or mark them ``"left_domain"``
        at ``t_end = 0`` (they are not integrated meaningfully).
    compile : bool
        False: evaluate the CasADi graph uncompiled (a reference; slow).
    cache_dir : path-like, optional
        Where compiled libraries are kept (default
        :func:`rpgeom.compile.compiled.cache_directory`).
    """

    method: str = "rk4"
    dt: float | None = None
    n_samples: int = 0
    n_checks: int = 20
    threads: int = 2
    chunk_size: int | None = None
    field_tol: float = 1e-6
    max_norm: float = 1e8
    rtol: float = ADAPTIVE_RTOL
    atol: float = ADAPTIVE_ATOL
    newton_iterations: int = UNROLLED_ITERATIONS
    max_num_steps: int = 100_000
    on_invalid: str = "raise"
    compile: bool = True
    cache_dir: str | os.PathLike | None = None
    solver: Solver | None = None

    def __post_init__(self) -> None:
        if self.solver is None:
            solver = as_solver(self.method, dt=self.dt, rtol=self.rtol, atol=self.atol,
                               newton_iterations=self.newton_iterations,
                               max_num_steps=self.max_num_steps)
            solver.require_batch()
            object.__setattr__(self, "solver", solver)
        else:
            # the solver object is the source: the spelling fields mirror it
            for key, value in as_solver(self.solver).batch_options().items():
                object.__setattr__(self, key, value)
        if int(self.n_samples) < 0:
            raise ValueError(f"n_samples must be >= 0, got {self.n_samples}")
        if self.on_invalid not in ("raise", "mark"):
            raise ValueError(f"on_invalid must be 'raise' or 'mark', got {self.on_invalid!r}")
        if self.chunk_size is not None and int(self.chunk_size) < 1:
            raise ValueError(f"chunk_size must be >= 1, got {self.chunk_size}")
        object.__setattr__(self, "threads", max(1, int(self.threads)))

    @property
    def with_samples(self) -> bool:
        return int(self.n_samples) > 0

    @property
    def check_count(self) -> int:
        """Number of check times: ``n_samples`` if sampling, else ``n_checks``."""
        return int(self.n_samples) if self.with_samples else int(self.n_checks)

    def chunk_for(self, n_traj: int) -> int:
        """Trajectories per call for a batch of ``n_traj`` (see ``chunk_size``)."""
        if self.chunk_size is None:
            chunk = int(min(4096, max(64, math.ceil(n_traj / 20))))
            chunk = int(math.ceil(chunk / self.threads) * self.threads)
        else:
            chunk = int(self.chunk_size)
        return min(chunk, n_traj)

    def function_options(self, t_final: float) -> dict[str, Any]:
        """Keyword arguments of :func:`rpgeom.batch.function.batch_function`."""
        assert self.solver is not None  # set by __post_init__
        return dict(t_final=float(t_final), **self.solver.batch_options(),
                    n_checks=self.check_count, with_samples=self.with_samples,
                    max_norm=float(self.max_norm), compile=self.compile,
                    cache_dir=None if self.cache_dir is None else str(self.cache_dir))
