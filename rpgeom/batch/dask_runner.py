"""The dask runner of :func:`rpgeom.batch.run.simulate_batch` (``dask=...``).

The chunks of a batch are submitted to dask workers (``pip install
"dask[distributed]"``); ``"local"`` starts a one-worker in-process cluster for the call.
Each worker rebuilds the system from a recipe ``(name, options)`` for
:func:`rpgeom.systems.get` if one is given, else from a pickled fresh copy of the system
(``_fresh_copy``, without the CasADi caches, which do not pickle), and compiles (or
loads from its cache) the same C through :func:`rpgeom.batch.function.batch_function`,
so the results equal the in-process ones bit for bit. The worker function
``_worker_chunk`` stays at module level: dask pickles it by reference.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from rpgeom.batch.function import batch_function

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem

__all__: list[str] = []


def _fresh_copy(system: MetriplecticSystem) -> MetriplecticSystem:
    """A copy without the cached CasADi objects (which do not pickle)."""
    return replace(system, casimirs=system.casimirs)


def _worker_chunk(spec: Any, settings: dict, z: np.ndarray, p: np.ndarray, chunk: int,
                  threads: int) -> dict[str, np.ndarray]:
    """Run on a dask worker: rebuild the system, fetch the compiled function, run a chunk."""
    if isinstance(spec, tuple):
        from rpgeom.systems import get

        key = ("recipe", spec[0], tuple(sorted(spec[1].items())))
        system = _WORKER_SYSTEMS.get(key)
        if system is None:
            system = _WORKER_SYSTEMS[key] = get(spec[0], **dict(spec[1]))
    else:
        key = ("pickled", spec.source_hash, tuple(spec.parameter_vector))
        system = _WORKER_SYSTEMS.setdefault(key, spec)
    bf = batch_function(system, **settings)
    return bf.run(z, p, chunk, threads)


_WORKER_SYSTEMS: dict[tuple, Any] = {}


def _run_dask(dask: Any, system: MetriplecticSystem, recipe: Any, settings: dict,
              z: np.ndarray, p: np.ndarray, starts: list[int], chunk: int, threads: int,
              store: Callable, bar: Any, callback: Any, n_traj: int, done: np.ndarray) -> None:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError('the dask path needs distributed: pip install "dask[distributed]"'
                          ) from err
    own: tuple[Client, LocalCluster | None] | None = None
    if isinstance(dask, str):
        if dask == "local":
            cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                   dashboard_address=None)
            own = (Client(cluster), cluster)
        else:
            own = (Client(dask), None)
        client = own[0]
    else:
        client = dask
    if recipe is not None:
        name, opts = recipe
        spec: Any = (str(name), dict(opts))
        if spec[1] is None:
            spec = (spec[0], {})
    else:
        spec = _fresh_copy(system)
    futures = {}
    try:
        sp = client.scatter(spec, broadcast=True) if not isinstance(spec, tuple) else spec
        for lo in starts:
            hi = min(lo + chunk, n_traj)
            fut = client.submit(_worker_chunk, sp, settings, z[lo:hi], p[lo:hi], chunk, threads,
                                pure=False)
            futures[fut] = lo
        for fut in as_completed(list(futures)):
            res = fut.result()
            store(futures[fut], res)
            if bar is not None:
                bar.update(res["z"].shape[0])
            if callback is not None:
                callback(int(done.sum()), n_traj)
    except KeyboardInterrupt:
        for fut in futures:
            fut.cancel()
        raise
    finally:
        if own is not None:
            own[0].close()
            if own[1] is not None:
                own[1].close()
