r"""Many trajectories at compiled speed: :func:`simulate_batch` (= :func:`rpgeom.simulate_batch`).

The numerics are a :class:`~rpgeom.batch.settings.BatchSettings`; the result is a
:class:`~rpgeom.batch.result.BatchResult` whose statuses are described in
:mod:`rpgeom.batch.result`. The compiled single-trajectory function is built in
:mod:`rpgeom.batch.function`; the dask runner is :mod:`rpgeom.batch.dask_runner`.

The batch runs chunk by chunk, so an interrupt (Ctrl-C, or a ``progress`` callback
raising :class:`KeyboardInterrupt`) keeps every finished chunk.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from rpgeom.batch.dask_runner import run_on_dask
from rpgeom.batch.function import BatchFunction, batch_function
from rpgeom.batch.inputs import in_domain, initial_states, parameter_rows
from rpgeom.batch.result import (
    CODE_STATUS,
    CONVERGED,
    INTERRUPTED,
    LEFT_DOMAIN,
    NOT_CONVERGED,
    STATUS_DTYPE,
    BatchResult,
)
from rpgeom.batch.settings import BatchSettings
from rpgeom.dynamics.admissibility import ENTROPY_TOL
from rpgeom.dynamics.gate import admit_run
from rpgeom.dynamics.solvers import Solver, as_solver
from rpgeom.dynamics.status import ENTROPY_DECREASED, StopCode

if TYPE_CHECKING:
    from rpgeom.dynamics.model import NumericModel

__all__ = ["simulate_batch"]


def simulate_batch(system: NumericModel, z0s: Any, t_final: float,
                   solver: Solver | str | None = None, *, params: Any = None,
                   settings: BatchSettings | None = None,
                   progress: bool | Callable[[int, int], Any] | None = None,
                   dask: Any = None, allow_indefinite: bool = False,
                   **options: Any) -> BatchResult:
    r"""Integrate many initial states (and parameter sets) of ``system`` over ``[0, t_final]``.

    The gate of :mod:`rpgeom.dynamics.gate` applies first (``allow_indefinite``), and every
    trajectory is watched by the entropy monitor at the check times (status
    ``entropy_decreased``).

    Parameters
    ----------
    system : NumericModel
    solver : Solver or str, optional
        A batch solver of :mod:`rpgeom.dynamics.solvers` (default ``RK4()``), or its name;
        the same as ``settings=BatchSettings(solver=...)``.
    z0s : (N, n) array_like
        Initial states (a single state is accepted as ``(n,)``).
    t_final : float
    params : None, (n_p,) vector, (N, n_p) array, or mapping name -> number or (N,) array
        Parameters per trajectory (order ``system.parameter_names``); default the
        system's. Rows violating the parameter constraints are refused.
    settings : BatchSettings, optional
        The numerics (method, step, checks, threads, tolerances, ...).
    progress : None, bool or callable ``progress(done, total)``
        None: a tqdm bar when N >= 20000 and stderr is a terminal. A callable is called
        after every chunk; if it raises :class:`KeyboardInterrupt` the run stops there.
    dask : None, ``distributed.Client``, scheduler address, or ``"local"``
        Run the chunks on dask workers (``pip install "dask[distributed]"``); ``"local"``
        starts a one-worker in-process cluster for the call. Workers rebuild the system
        from its pickle (by reference to its factory, see :mod:`rpgeom.dynamics.recipe`)
        and compile (or load from their cache) the same C, so results equal the in-process
        ones bit for bit.
    **options
        Fields of :class:`BatchSettings` given as keywords (``method="erk"``,
        ``dt=0.01``, ...), overriding those of ``settings``.

    Returns
    -------
    BatchResult
    """
    if solver is not None:
        options["solver"] = as_solver(solver)
    cfg = _settings(settings, options)
    admit_run(system, "simulate_batch", allow_indefinite)
    if not (isinstance(t_final, (int, float)) and math.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final must be a positive finite number, got {t_final!r}")
    z = initial_states(system, z0s)
    p = parameter_rows(system, params, z.shape[0])
    inside = in_domain(system, z, p)
    z_run = _stand_ins(system, z, inside, cfg.on_invalid)
    fn_options = cfg.function_options(t_final)
    bf = batch_function(system, **fn_options)
    out = _Outputs.empty(z, len(bf.conserved), cfg.check_count if cfg.with_samples else 0)
    chunk = cfg.chunk_for(z.shape[0])
    starts = list(range(0, z.shape[0], chunk))
    runner = _Runner(bf, z_run, p, chunk, cfg.threads, cfg.check_count, cfg.with_samples)
    t_run = time.perf_counter()
    interrupted = _drive(system, cfg, runner, out, starts, progress, dask, fn_options)
    run_s = time.perf_counter() - t_run
    completed = int(out.done.sum())
    if interrupted:
        warnings.warn(f"simulate_batch interrupted: {completed} of {z.shape[0]} trajectories "
                      "finished; the rest are marked 'interrupted'", RuntimeWarning,
                      stacklevel=2)
    timing = {"build_s": bf.build_s, "compile_s": bf.compile_s, "run_s": run_s,
              "trajectories_per_s": completed / run_s if run_s > 0 else float("nan"),
              "chunks": len(starts), "chunk_size": chunk, "threads": cfg.threads,
              "cache_hit": bf.cache_hit,
              "backend": "dask" if dask is not None else
              ("compiled" if bf.compiled else "uncompiled"),
              "library": bf.library}
    return _result(system, bf, cfg, float(t_final), z, p, inside, out, timing)


# the option fields of BatchSettings that spell its solver
_SPELLING = ("method", "dt", "rtol", "atol", "newton_iterations", "max_num_steps")


def _settings(settings: BatchSettings | None, options: dict[str, Any]) -> BatchSettings:
    if settings is None:
        return BatchSettings(**options)
    if not isinstance(settings, BatchSettings):
        raise TypeError(f"settings must be a BatchSettings, got {type(settings).__name__}")
    if "solver" not in options and any(k in options for k in _SPELLING):
        options = {**options, "solver": None}  # spelled anew: the solver follows the spelling
    return replace(settings, **options) if options else settings


def _stand_ins(system: NumericModel, z: np.ndarray, inside: np.ndarray,
               on_invalid: str) -> np.ndarray:
    """The states to integrate: ``z`` with a harmless stand-in for each invalid start."""
    if on_invalid == "raise" and not inside.all():
        i = int(np.flatnonzero(~inside)[0])
        system.check_state(z[i])  # raises with the constraint's description
        raise ValueError(f"initial state {i} is outside the domain of {system.name}")
    z_run = z.copy()
    if not inside.all():  # its result is overwritten ("left_domain" at t_end = 0)
        z_run[~inside] = z[np.flatnonzero(inside)[0]] if inside.any() else z[~inside]
    return z_run


@dataclass(eq=False)
class _Outputs:
    """The per-trajectory arrays, filled chunk by chunk."""

    z: np.ndarray
    t: np.ndarray
    code: np.ndarray
    fnorm: np.ndarray
    drift: np.ndarray
    sdrop: np.ndarray
    samples: np.ndarray | None
    done: np.ndarray

    @classmethod
    def empty(cls, z0: np.ndarray, n_conserved: int, n_samples: int) -> _Outputs:
        n_traj, dim = z0.shape
        return cls(z=z0.copy(), t=np.zeros(n_traj),
                   code=np.full(n_traj, float(StopCode.NOT_COMPUTED)),
                   fnorm=np.full(n_traj, np.nan), drift=np.full((n_conserved, n_traj), np.nan),
                   sdrop=np.zeros(n_traj),
                   samples=np.full((n_traj, n_samples, dim), np.nan) if n_samples else None,
                   done=np.zeros(n_traj, dtype=bool))

    def store(self, lo: int, res: dict[str, np.ndarray]) -> None:
        hi = lo + res["z"].shape[0]
        self.z[lo:hi], self.t[lo:hi], self.code[lo:hi] = res["z"], res["t"], res["code"]
        self.fnorm[lo:hi], self.drift[:, lo:hi] = res["fnorm"], res["drift"]
        self.sdrop[lo:hi] = res["sdrop"]
        if self.samples is not None:
            self.samples[lo:hi] = res["samples"]
        self.done[lo:hi] = True


@dataclass(frozen=True, eq=False)
class _Runner:
    """Runs one chunk in this process, isolating a failing ``erk`` trajectory."""

    bf: BatchFunction
    z: np.ndarray
    p: np.ndarray
    chunk: int
    threads: int
    n_checks: int
    with_samples: bool

    def __call__(self, lo: int) -> dict[str, np.ndarray]:
        hi = min(lo + self.chunk, self.z.shape[0])
        try:
            return self.bf.run(self.z[lo:hi], self.p[lo:hi], self.chunk, self.threads)
        except RuntimeError:
            # erk can fail on one trajectory; redo the chunk one by one to isolate it
            rows = [self._one(i) for i in range(lo, hi)]
            return {key: (np.concatenate([r[key] for r in rows], axis=1) if key == "drift"
                          else np.concatenate([r[key] for r in rows], axis=0))
                    for key in rows[0]}

    def _one(self, i: int) -> dict[str, np.ndarray]:
        r = self.bf.run_unmapped(self.z[i], self.p[i])
        if r is not None:
            return r
        r = {"z": self.z[i][None], "t": np.zeros(1), "code": np.array([float(StopCode.FAILED)]),
             "drift": np.full((len(self.bf.conserved), 1), np.nan), "fnorm": np.full(1, np.nan),
             "sdrop": np.zeros(1)}
        if self.with_samples:
            r["samples"] = np.full((1, self.n_checks, self.z.shape[1]), np.nan)
        return r


def _drive(system: NumericModel, cfg: BatchSettings, runner: _Runner, out: _Outputs,
           starts: list[int], progress: Any, dask: Any, fn_options: dict[str, Any]) -> bool:
    """Run every chunk (in process or on dask); True if interrupted."""
    n_traj = out.z.shape[0]
    callback = progress if callable(progress) else None
    show = (n_traj >= 20_000 and sys.stderr.isatty()) if progress is None else \
        bool(progress) and callback is None
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=n_traj, unit="traj", desc=f"{system.name} {cfg.method}",
                   file=sys.stderr, leave=False)

    def on_chunk(lo: int, res: dict[str, np.ndarray]) -> None:
        out.store(lo, res)
        if bar is not None:
            bar.update(res["z"].shape[0])
        if callback is not None:
            callback(int(out.done.sum()), n_traj)

    try:
        if dask is not None:
            run_on_dask(dask, system, fn_options, runner.z, runner.p, starts, runner.chunk,
                        runner.threads, on_chunk)
        else:
            for lo in starts:
                on_chunk(lo, runner(lo))
    except KeyboardInterrupt:
        return True
    finally:
        if bar is not None:
            bar.close()
    return False


def _result(system: NumericModel, bf: BatchFunction, cfg: BatchSettings, t_final: float,
            z: np.ndarray, p: np.ndarray, inside: np.ndarray, out: _Outputs,
            timing: dict[str, Any]) -> BatchResult:
    """Statuses from the codes and field norms; invalid starts reset to ``z0`` at 0."""
    done = out.done
    status = np.empty(z.shape[0], dtype=STATUS_DTYPE)
    status[:] = INTERRUPTED
    ok = done & (out.code == StopCode.RUNNING)
    status[ok & (out.fnorm < cfg.field_tol)] = CONVERGED
    status[ok & ~(out.fnorm < cfg.field_tol)] = NOT_CONVERGED
    status[ok & (out.sdrop > ENTROPY_TOL)] = ENTROPY_DECREASED
    for code, name in CODE_STATUS.items():
        status[done & (out.code == code)] = name
    outside = done & ~inside
    status[outside] = LEFT_DOMAIN
    out.z[outside], out.t[outside] = z[outside], 0.0
    out.fnorm[outside] = np.nan
    out.drift[:, outside] = np.nan
    t_checks = bf.t_checks
    samples = None
    if out.samples is not None:
        samples = np.concatenate([z[:, None, :], out.samples], axis=1)
        samples[~done, 1:] = np.nan
        samples[outside, 1:] = np.nan
        late = t_checks[None, :] > out.t[:, None] + 1e-12 * t_final
        samples[late] = np.nan
    return BatchResult(
        z0=z, params=p, z_final=out.z, t_end=out.t, status=status, field_norm=out.fnorm,
        invariant_drift={k: out.drift[j] for j, k in enumerate(bf.conserved)},
        samples=samples, t_samples=t_checks if cfg.with_samples else None,
        completed=int(done.sum()), t_final=t_final, method=cfg.method, dt=bf.dt,
        state_names=system.state_names, parameter_names=system.parameter_names,
        timing=timing)
