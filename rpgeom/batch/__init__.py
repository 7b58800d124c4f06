"""Many trajectories at compiled speed: the compiled batch function, the batch driver and
its Dask runner.
"""

from rpgeom.batch.run import (
    CONVERGED,
    DEFAULT_DT,
    DIVERGED,
    FAILED,
    INTERRUPTED,
    LEFT_DOMAIN,
    METHODS,
    NOT_CONVERGED,
    STATUSES,
    BatchFunction,
    BatchResult,
    batch_function,
    simulate_batch,
)

__all__ = ["simulate_batch", "BatchResult", "BatchFunction", "batch_function", "STATUSES",
           "CONVERGED", "NOT_CONVERGED", "LEFT_DOMAIN", "DIVERGED", "FAILED", "INTERRUPTED",
           "METHODS", "DEFAULT_DT"]
