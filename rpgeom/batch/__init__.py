"""Many trajectories at compiled speed: the settings, the compiled batch function, the batch
driver, its result and its Dask runner.
"""

from rpgeom.batch.function import BatchFunction, batch_function
from rpgeom.batch.result import (
    CONVERGED,
    DIVERGED,
    FAILED,
    INTERRUPTED,
    LEFT_DOMAIN,
    NOT_CONVERGED,
    STATUSES,
    BatchResult,
)
from rpgeom.batch.run import simulate_batch
from rpgeom.batch.settings import BatchSettings

__all__ = ["simulate_batch", "BatchSettings", "BatchResult", "BatchFunction", "batch_function",
           "STATUSES", "CONVERGED", "NOT_CONVERGED", "LEFT_DOMAIN", "DIVERGED", "FAILED",
           "INTERRUPTED"]
