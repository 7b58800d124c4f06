r"""Many trajectories at compiled speed: :func:`simulate_batch`.

Holds :func:`simulate_batch`, its result :class:`BatchResult`, the statuses
(:data:`STATUSES`) and the validation of the inputs. The compiled single-trajectory
function is built in :mod:`rpgeom.batch.function` (:func:`batch_function` and
:class:`BatchFunction` are re-exported here); the dask runner is
:mod:`rpgeom.batch.dask_runner`.

The batch runs chunk by chunk, so an interrupt (Ctrl-C, or a ``progress`` callback
raising :class:`KeyboardInterrupt`) keeps every finished chunk.

Statuses (per trajectory)
-------------------------
``"converged"``
    Stayed finite and in the domain, and :math:`|f(z(t_f))| <` ``field_tol``.
``"not_converged"``
    Stayed finite and in the domain, :math:`|f(z(t_f))| \ge` ``field_tol``.
``"left_domain"``
    A state constraint (e.g. :math:`\Gamma\cdot L > 0` for a logarithmic entropy) was
    violated at a check time or, for the fixed-step methods, after any step.
``"diverged"``
    A state became non-finite or :math:`|z| >` ``max_norm`` at a check time.
``"failed"``
    The adaptive integrator (``"erk"``) reported an error (step-size underflow,
    too many steps).
``"interrupted"``
    Not computed: the run was interrupted first.

For every status ``z_final`` is a genuine state, never NaN: the state at ``t_end`` (the
final time; for ``left_domain``/``diverged``/``failed`` the last good check time; for
``interrupted`` 0, i.e. ``z_final = z0``).

The number of check times is ``n_samples`` if ``n_samples > 0`` (the samples are the
check states) and ``n_checks`` (default 20) otherwise. ``invariant_drift`` is the
maximum of :math:`|I(t_k) - I(0)|` over the good check times.
"""

from __future__ import annotations

import math
import os
import sys
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, final

import numpy as np

from rpgeom.batch.dask_runner import (
    _fresh_copy as _fresh_copy,  # re-exported (used by the tests)
)
from rpgeom.batch.dask_runner import _run_dask
from rpgeom.batch.function import DEFAULT_DT, METHODS, BatchFunction, batch_function

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["simulate_batch", "BatchResult", "BatchFunction", "batch_function", "STATUSES",
           "CONVERGED", "NOT_CONVERGED", "LEFT_DOMAIN", "DIVERGED", "FAILED", "INTERRUPTED",
           "METHODS", "DEFAULT_DT"]

CONVERGED = "converged"
NOT_CONVERGED = "not_converged"
LEFT_DOMAIN = "left_domain"
DIVERGED = "diverged"
FAILED = "failed"
INTERRUPTED = "interrupted"
STATUSES = (CONVERGED, NOT_CONVERGED, LEFT_DOMAIN, DIVERGED, FAILED, INTERRUPTED)
_CODE = {0: None, 1: LEFT_DOMAIN, 2: DIVERGED}
_STATUS_DTYPE = "<U13"


@final
@dataclass(frozen=True, eq=False)
class BatchResult:
    """Result of :func:`simulate_batch` (``N`` trajectories, state dimension ``n``).

    Attributes
    ----------
    z0 : (N, n) array
        Initial states.
    params : (N, n_p) array
        Parameter vector of each trajectory (order ``parameter_names``).
    z_final : (N, n) array
        State at ``t_end`` (see the module docstring); never NaN.
    t_end : (N,) array
        Time of ``z_final``.
    status : (N,) array of str
        One of :data:`STATUSES`.
    field_norm : (N,) array
        :math:`|f(z_{final})|` (NaN where not computed).
    invariant_drift : dict name -> (N,) array
        :math:`\\max_k |I(t_k) - I(0)|` over the good check times, for each conserved
        invariant (NaN where not computed).
    samples : (N, K + 1, n) array or None
        States at ``t_samples`` when ``n_samples > 0``; NaN after ``t_end``.
    t_samples : (K + 1,) array or None
    completed : int
        Number of trajectories computed (the others are ``"interrupted"``).
    timing : dict
        ``build_s`` (graph + C generation), ``compile_s`` (0 on a cache hit), ``run_s``,
        ``trajectories_per_s``, ``chunks``, ``chunk_size``, ``threads``, ``cache_hit``,
        ``backend`` ("compiled", "uncompiled" or "dask").
    """

    z0: np.ndarray
    params: np.ndarray
    z_final: np.ndarray
    t_end: np.ndarray
    status: np.ndarray
    field_norm: np.ndarray
    invariant_drift: dict[str, np.ndarray]
    samples: np.ndarray | None
    t_samples: np.ndarray | None
    completed: int
    t_final: float
    method: str
    dt: float | None
    state_names: list[str]
    parameter_names: list[str]
    timing: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.status.shape[0])

    @property
    def interrupted(self) -> bool:
        return self.completed < len(self)

    def counts(self) -> dict[str, int]:
        """Number of trajectories per status (every status listed, zeros included)."""
        return {s: int(np.sum(self.status == s)) for s in STATUSES}

    def mask(self, *statuses: str) -> np.ndarray:
        """Boolean mask of the trajectories with one of ``statuses``."""
        unknown = [s for s in statuses if s not in STATUSES]
        if unknown:
            raise ValueError(f"unknown status {unknown[0]!r} (statuses: {', '.join(STATUSES)})")
        return np.isin(self.status, statuses)

    def summary(self) -> str:
        c = {k: v for k, v in self.counts().items() if v}
        rate = self.timing.get("trajectories_per_s")
        tail = f", {rate:,.0f} trajectories/s" if rate else ""
        return (f"{len(self)} trajectories to t = {self.t_final:g} ({self.method}"
                f"{f', dt = {self.dt:g}' if self.dt else ''}): "
                + ", ".join(f"{k} {v}" for k, v in c.items()) + tail)



# -- inputs -----------------------------------------------------------------------------------
def _states(system: MetriplecticSystem, z0s: Any) -> np.ndarray:
    z = np.asarray(z0s, dtype=float)
    if z.ndim == 1:
        z = z[None, :]
    if z.ndim != 2 or z.shape[1] != system.dim:
        raise ValueError(f"z0s must have shape (N, {system.dim}) "
                         f"({', '.join(system.state_names)}), got {np.shape(z0s)}")
    if z.shape[0] == 0:
        raise ValueError("z0s is empty")
    bad = np.flatnonzero(~np.all(np.isfinite(z), axis=1))
    if bad.size:
        raise ValueError(f"initial state {bad[0]} is not finite: {z[bad[0]]}")
    return z


def _parameters(system: MetriplecticSystem, params: Any, n_traj: int) -> np.ndarray:
    names = system.parameter_names
    base = system.parameter_vector
    if params is None:
        p = np.tile(base, (n_traj, 1))
    elif isinstance(params, Mapping):
        unknown = [k for k in params if k not in names]
        if unknown:
            raise KeyError(f"system {system.name!r} has no parameter {unknown[0]!r} "
                           f"(parameters: {', '.join(names)})")
        p = np.tile(base, (n_traj, 1))
        for k, v in params.items():
            v = np.asarray(v, dtype=float)
            if v.ndim > 1 or (v.ndim == 1 and v.size != n_traj):
                raise ValueError(f"parameter {k}: give a number or {n_traj} values")
            p[:, names.index(k)] = v
    else:
        p = np.asarray(params, dtype=float)
        if p.ndim == 1:
            if p.size != len(names):
                raise ValueError(f"a parameter vector has {len(names)} entries "
                                 f"({', '.join(names)}), got {p.size}")
            p = np.tile(p, (n_traj, 1))
        elif p.shape != (n_traj, len(names)):
            raise ValueError(f"params must have shape ({n_traj}, {len(names)}) "
                             f"({', '.join(names)}), got {p.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(p), axis=1))
    if bad.size:
        raise ValueError(f"parameter row {bad[0]} is not finite: {p[bad[0]]}")
    if system.parameter_constraints:
        import sympy

        for c in system.parameter_constraints:
            fn = sympy.lambdify(system.parameter_symbols, c.expression, "numpy")
            val = np.broadcast_to(np.asarray(fn(*p.T), dtype=float), (n_traj,))
            bad = np.flatnonzero(~(val > 0))
            if bad.size:
                raise ValueError(f"invalid parameters in row {bad[0]}: {c.description} "
                                 f"(got {c.expression} = {val[bad[0]]:g})")
    return np.ascontiguousarray(p)


def _in_domain(system: MetriplecticSystem, z: np.ndarray, p: np.ndarray) -> np.ndarray:
    ok = np.ones(z.shape[0], dtype=bool)
    for f in system.constraint_functions:
        val = np.asarray(f.map(z.shape[0])(z.T, p.T)).reshape(-1)
        ok &= val > 0
    return ok


def _show_progress(progress: Any, n_traj: int) -> bool:
    if progress is None:
        return n_traj >= 20_000 and sys.stderr.isatty()
    return bool(progress) and not callable(progress)


# -- the public entry point ---------------------------------------------------------------------
def simulate_batch(system: MetriplecticSystem, z0s: Any, t_final: float, *, params: Any = None,
                   method: str = "rk4", dt: float | None = None, n_samples: int = 0,
                   n_checks: int = 20, threads: int = 2, chunk_size: int | None = None,
                   progress: bool | Callable[[int, int], Any] | None = None,
                   field_tol: float = 1e-6, max_norm: float = 1e8, rtol: float = 1e-10,
                   atol: float = 1e-12, newton_iterations: int = 4,
                   max_num_steps: int = 100_000, on_invalid: str = "raise",
                   compile: bool = True, cache_dir: str | os.PathLike | None = None,
                   dask: Any = None, recipe: tuple[str, Mapping[str, Any]] | None = None
                   ) -> BatchResult:
    r"""Integrate many initial states (and parameter sets) of ``system`` over ``[0, t_final]``.

    Parameters
    ----------
    system : MetriplecticSystem
    z0s : (N, n) array_like
        Initial states (a single state is accepted as ``(n,)``).
    t_final : float
    params : None, (n_p,) vector, (N, n_p) array, or mapping name -> number or (N,) array
        Parameters per trajectory (order ``system.parameter_names``); default the
        system's. Rows violating the parameter constraints are refused.
    method : {"rk4", "erk", "midpoint"}
        Fixed-step RK4 (:func:`rpgeom.dynamics.steps.rk4_step`), CasADi's adaptive RK 5(4) with
        ``rtol``/``atol``, or the unrolled-Newton implicit midpoint rule
        (:func:`rpgeom.dynamics.steps.midpoint_step`, ``newton_iterations``), which keeps the
        quadratic invariants.
    dt : float, optional
        Fixed step (default :data:`~rpgeom.batch.function.DEFAULT_DT`), shortened so that
        each check interval holds a whole number of steps; the step used is ``result.dt``.
    n_samples : int
        If > 0, also return the states at ``n_samples + 1`` equally spaced times.
    n_checks : int
        Number of check times when ``n_samples == 0``.
    threads : int
        Threads of ``Function.map(chunk, "thread", threads)``.
    chunk_size : int, optional
        Trajectories per call (default: about ``N / 20``, between 64 and 4096, a
        multiple of ``threads``). An interrupt keeps every finished chunk.
    progress : None, bool or callable ``progress(done, total)``
        None: a tqdm bar when N >= 20000 and stderr is a terminal. A callable is called
        after every chunk; if it raises :class:`KeyboardInterrupt` the run stops there.
    field_tol : float
        ``"converged"`` iff :math:`|f(z(t_f))| <` ``field_tol``.
    max_norm : float
        ``"diverged"`` once :math:`|z| >` ``max_norm`` (or non-finite) at a check time.
    rtol, atol, max_num_steps : options of ``"erk"``.
    on_invalid : {"raise", "mark"}
        Initial states outside the domain: refuse them, or mark them ``"left_domain"``
        at ``t_end = 0`` (they are not integrated meaningfully).
    compile : bool
        False: evaluate the CasADi graph uncompiled (a reference; slow).
    cache_dir : path-like, optional
        Where compiled libraries are kept (default :func:`rpgeom.compile.compiled.cache_directory`).
    dask : None, ``distributed.Client``, scheduler address, or ``"local"``
        Run the chunks on dask workers (``pip install "dask[distributed]"``); ``"local"``
        starts a one-worker in-process cluster for the call. Workers rebuild the system
        from ``recipe`` = ``(name, options)`` for :func:`rpgeom.systems.get` if given,
        else from a pickled fresh copy of ``system``, and compile (or load from their
        cache) the same C, so results equal the in-process ones bit for bit.

    Returns
    -------
    BatchResult
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r} (methods: {', '.join(METHODS)})")
    if not (isinstance(t_final, (int, float)) and math.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final must be a positive finite number, got {t_final!r}")
    if int(n_samples) < 0:
        raise ValueError(f"n_samples must be >= 0, got {n_samples}")
    if on_invalid not in ("raise", "mark"):
        raise ValueError(f"on_invalid must be 'raise' or 'mark', got {on_invalid!r}")
    threads = max(1, int(threads))
    z = _states(system, z0s)
    n_traj = z.shape[0]
    p = _parameters(system, params, n_traj)
    inside = _in_domain(system, z, p)
    if on_invalid == "raise" and not inside.all():
        i = int(np.flatnonzero(~inside)[0])
        system.check_state(z[i])  # raises with the constraint's description
        raise ValueError(f"initial state {i} is outside the domain of {system.name}")
    z_run = z.copy()
    if not inside.all():  # integrate a harmless stand-in and overwrite its result
        z_run[~inside] = z[np.flatnonzero(inside)[0]] if inside.any() else z[~inside]
    with_samples = int(n_samples) > 0
    k_checks = int(n_samples) if with_samples else int(n_checks)
    if chunk_size is None:
        chunk = int(min(4096, max(64, math.ceil(n_traj / 20))))
        chunk = int(math.ceil(chunk / threads) * threads)
    else:
        chunk = int(chunk_size)
        if chunk < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    chunk = min(chunk, n_traj)
    settings: dict[str, Any] = dict(
        t_final=float(t_final), method=method, dt=dt, n_checks=k_checks,
        with_samples=with_samples, max_norm=float(max_norm), rtol=rtol, atol=atol,
        newton_iterations=newton_iterations, max_num_steps=max_num_steps,
        compile=compile, cache_dir=None if cache_dir is None else str(cache_dir))
    bf = batch_function(system, **settings)
    starts = list(range(0, n_traj, chunk))

    out_z = z.copy()
    out_t = np.zeros(n_traj)
    out_code = np.full(n_traj, -1.0)  # -1: not computed
    out_fn = np.full(n_traj, np.nan)
    out_dr = np.full((len(bf.conserved), n_traj), np.nan)
    out_s = np.full((n_traj, k_checks, system.dim), np.nan) if with_samples else None
    done = np.zeros(n_traj, dtype=bool)

    def store(lo: int, res: dict[str, np.ndarray]) -> None:
        hi = lo + res["z"].shape[0]
        out_z[lo:hi], out_t[lo:hi], out_code[lo:hi] = res["z"], res["t"], res["code"]
        out_fn[lo:hi], out_dr[:, lo:hi] = res["fnorm"], res["drift"]
        if out_s is not None:
            out_s[lo:hi] = res["samples"]
        done[lo:hi] = True

    def run_chunk(lo: int) -> dict[str, np.ndarray]:
        hi = min(lo + chunk, n_traj)
        try:
            return bf.run(z_run[lo:hi], p[lo:hi], chunk, threads)
        except RuntimeError:
            # erk can fail on one trajectory; redo the chunk one by one to isolate it
            rows = []
            for i in range(lo, hi):
                r = bf.run_unmapped(z_run[i], p[i])
                if r is None:
                    r = {"z": z_run[i][None], "t": np.zeros(1), "code": np.array([3.0]),
                         "drift": np.full((len(bf.conserved), 1), np.nan),
                         "fnorm": np.full(1, np.nan)}
                    if with_samples:
                        r["samples"] = np.full((1, k_checks, system.dim), np.nan)
                rows.append(r)
            return {key: (np.concatenate([r[key] for r in rows], axis=1) if key == "drift"
                          else np.concatenate([r[key] for r in rows], axis=0))
                    for key in rows[0]}

    show = _show_progress(progress, n_traj)
    callback = progress if callable(progress) else None
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=n_traj, unit="traj", desc=f"{system.name} {method}", file=sys.stderr,
                   leave=False)
    backend = "compiled" if bf.compiled else "uncompiled"
    t_run = time.perf_counter()
    interrupted = False
    try:
        if dask is not None:
            backend = "dask"
            _run_dask(dask, system, recipe, settings, z_run, p, starts, chunk, threads, store,
                      bar, callback, n_traj, done)
        else:
            for lo in starts:
                res = run_chunk(lo)
                store(lo, res)
                if bar is not None:
                    bar.update(res["z"].shape[0])
                if callback is not None:
                    callback(int(done.sum()), n_traj)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
    run_s = time.perf_counter() - t_run
    completed = int(done.sum())
    if interrupted:
        warnings.warn(f"simulate_batch interrupted: {completed} of {n_traj} trajectories "
                      "finished; the rest are marked 'interrupted'", RuntimeWarning,
                      stacklevel=2)

    status = np.empty(n_traj, dtype=_STATUS_DTYPE)
    status[:] = INTERRUPTED
    ok = done & (out_code == 0)
    status[ok & (out_fn < field_tol)] = CONVERGED
    status[ok & ~(out_fn < field_tol)] = NOT_CONVERGED
    status[done & (out_code == 1)] = LEFT_DOMAIN
    status[done & (out_code == 2)] = DIVERGED
    status[done & (out_code == 3)] = FAILED
    outside = done & ~inside
    status[outside] = LEFT_DOMAIN
    out_z[outside], out_t[outside] = z[outside], 0.0
    out_fn[outside] = np.nan
    out_dr[:, outside] = np.nan
    t_checks = bf.t_checks
    samples = None
    if out_s is not None:
        samples = np.concatenate([z[:, None, :], out_s], axis=1)
        samples[~done, 1:] = np.nan
        samples[outside, 1:] = np.nan
        late = t_checks[None, :] > out_t[:, None] + 1e-12 * t_final
        samples[late] = np.nan
    timing = {"build_s": bf.build_s, "compile_s": bf.compile_s, "run_s": run_s,
              "trajectories_per_s": completed / run_s if run_s > 0 else float("nan"),
              "chunks": len(starts), "chunk_size": chunk, "threads": threads,
              "cache_hit": bf.cache_hit, "backend": backend, "library": bf.library}
    return BatchResult(
        z0=z, params=p, z_final=out_z, t_end=out_t, status=status, field_norm=out_fn,
        invariant_drift={k: out_dr[j] for j, k in enumerate(bf.conserved)},
        samples=samples, t_samples=t_checks if with_samples else None, completed=completed,
        t_final=float(t_final), method=method, dt=bf.dt, state_names=system.state_names,
        parameter_names=system.parameter_names, timing=timing)
