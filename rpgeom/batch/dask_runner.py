"""The dask runner of :func:`rpgeom.simulate_batch` (``dask=...``).

The chunks of a batch are submitted to dask workers (``pip install
"dask[distributed]"``); ``"local"`` starts a one-worker in-process cluster for the call.
The system is scattered to the workers once. It pickles by reference to the factory that
built it (:mod:`rpgeom.dynamics.recipe`; every system from :func:`rpgeom.systems.get`
records one) or, without one, by its declared fields; either way the worker re-derives
the equations and compiles (or loads from its cache) the same C through
:func:`rpgeom.batch.function.batch_function`, so the results equal the in-process ones bit
for bit. The worker never consults the plug-in registry. :func:`worker_chunk` stays at
module level: dask pickles it by reference.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from rpgeom.batch.function import batch_function

if TYPE_CHECKING:
    from rpgeom.dynamics.model import NumericModel

__all__ = ["run_on_dask", "worker_chunk", "CONNECT_TIMEOUT"]

#: Seconds to wait for a scheduler address before saying it does not answer (dask's own
#: default is 30 s, long for a mistyped address on the command line).
CONNECT_TIMEOUT = 5.0


def worker_chunk(system: NumericModel, options: dict[str, Any], z: np.ndarray,
                 p: np.ndarray, chunk: int, threads: int) -> dict[str, np.ndarray]:
    """Run on a dask worker: fetch the compiled function of ``system`` and run one chunk.

    ``options`` are the keyword arguments of :func:`~rpgeom.batch.function.batch_function`.
    """
    return batch_function(system, **options).run(z, p, chunk, threads)


def _client(dask: Any) -> tuple[Any, Callable[[], None]]:
    """The client for ``dask`` and a function closing what this call opened."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError('the dask path needs distributed: pip install "dask[distributed]"'
                          ) from err
    if not isinstance(dask, str):
        return dask, lambda: None
    cluster = None
    if dask == "local":
        cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                               dashboard_address=None)
    if cluster is not None:
        client = Client(cluster)
    else:
        try:
            client = Client(dask, timeout=CONNECT_TIMEOUT)
        except OSError as err:  # distributed raises OSError (TimeoutError) for no answer
            raise OSError(f"dask scheduler {dask!r} did not answer within "
                          f"{CONNECT_TIMEOUT:g} s ({type(err).__name__})") from None

    def close() -> None:
        client.close()
        if cluster is not None:
            cluster.close()

    return client, close


def run_on_dask(dask: Any, system: NumericModel, options: dict[str, Any], z: np.ndarray,
                p: np.ndarray, starts: Sequence[int], chunk: int, threads: int,
                on_chunk: Callable[[int, dict[str, np.ndarray]], None]) -> None:
    """Run the chunks starting at ``starts`` on dask; ``on_chunk(start, result)`` as each ends.

    Parameters
    ----------
    dask : ``distributed.Client``, scheduler address, or ``"local"``
    system : NumericModel
    options : dict
        Keyword arguments of :func:`~rpgeom.batch.function.batch_function`.
    z, p : (N, n), (N, n_p) arrays
        States and parameter rows of the whole batch.
    starts : sequence of int
        First row of each chunk; a chunk holds ``chunk`` rows (the last one fewer).
    chunk, threads : int
        As for :meth:`BatchFunction.run <rpgeom.batch.function.BatchFunction.run>`.
    on_chunk : callable
        Called in the caller's process, in completion order. A
        :class:`KeyboardInterrupt` (from it or the user) cancels the pending chunks.
    """
    from distributed import as_completed

    client, close = _client(dask)
    n_traj = z.shape[0]
    futures: dict[Any, int] = {}
    try:
        shared = client.scatter(system, broadcast=True)
        for lo in starts:
            hi = min(lo + chunk, n_traj)
            fut = client.submit(worker_chunk, shared, options, z[lo:hi], p[lo:hi], chunk,
                                threads, pure=False)
            futures[fut] = lo
        for fut in as_completed(list(futures)):
            on_chunk(futures[fut], fut.result())
    except KeyboardInterrupt:
        for fut in futures:
            fut.cancel()
        raise
    finally:
        close()
