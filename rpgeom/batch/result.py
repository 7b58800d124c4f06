r"""The result of :func:`rpgeom.simulate_batch` and the per-trajectory statuses.

The statuses are those of :mod:`rpgeom.dynamics.status` (shared with single
trajectories, whose ``"completed"`` a batch refines by the field tolerance).

Statuses (per trajectory)
-------------------------
``"converged"``
    Stayed finite and in the domain, and :math:`|f(z(t_f))| <` ``field_tol``.
``"not_converged"``
    Stayed finite and in the domain, :math:`|f(z(t_f))| \ge` ``field_tol``.
``"entropy_decreased"``
    Stayed finite and in the domain, but the entropy fell below its running maximum at a
    check time by more than :data:`~rpgeom.dynamics.admissibility.ENTROPY_TOL`
    :math:`\cdot\max(1, \max|S|)` (a dissipation that is not semi-definite, run with
    ``allow_indefinite=True``).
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

from dataclasses import dataclass, field
from typing import Any, final

import numpy as np

from rpgeom.dynamics.status import (
    BATCH_STATUSES,
    CONVERGED,
    DIVERGED,
    FAILED,
    INTERRUPTED,
    LEFT_DOMAIN,
    NOT_CONVERGED,
    STATUS_OF_CODE,
    StopCode,
)

__all__ = ["BatchResult", "STATUSES", "CONVERGED", "NOT_CONVERGED", "LEFT_DOMAIN", "DIVERGED",
           "FAILED", "INTERRUPTED", "STATUS_DTYPE", "CODE_STATUS"]

#: The batch statuses (defined once, with single trajectories', in rpgeom.dynamics.status).
STATUSES = BATCH_STATUSES
STATUS_DTYPE = "<U17"  # the longest status word, "entropy_decreased"
#: Status of the codes the compiled trajectory function returns (``StopCode.RUNNING``: ran
#: to the end, then ``converged`` or ``not_converged`` by the field norm).
CODE_STATUS = {int(c): s for c, s in STATUS_OF_CODE.items() if c != StopCode.NOT_COMPUTED}


@final
@dataclass(frozen=True, eq=False)
class BatchResult:
    """Result of :func:`rpgeom.simulate_batch` (``N`` trajectories, state dimension ``n``).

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
