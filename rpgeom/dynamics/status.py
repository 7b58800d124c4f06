r"""The one status vocabulary of single trajectories and batches.

Every run reports *how it ended* with one of these words.  A single trajectory
(:class:`rpgeom.dynamics.trajectory.Trajectory`, from ``simulate``) ends
:data:`COMPLETED`, :data:`LEFT_DOMAIN`, :data:`DIVERGED` or :data:`FAILED`
(:data:`TRAJECTORY_STATUSES`), or :data:`ENTROPY_DECREASED` when it completed but its
entropy fell (the entropy monitor, applied by every door that integrates: ``simulate``,
batches and maps).
A batch (``simulate_batch``) also knows a field
tolerance and can be interrupted, so it refines :data:`COMPLETED` into
:data:`CONVERGED` / :data:`NOT_CONVERGED` and adds :data:`INTERRUPTED`
(:data:`BATCH_STATUSES`); the other words mean the same in both.

=====================  ======================================================================
status                 meaning
=====================  ======================================================================
``completed``          reached ``t_final``, finite, bounded and inside the domain at every check
``converged``          completed, and :math:`|f(z(t_f))| <` ``field_tol`` (batches)
``not_converged``      completed, but :math:`|f(z(t_f))| \ge` ``field_tol`` (batches)
``left_domain``        a state constraint (e.g. :math:`\Gamma\cdot L > 0`) was violated, or an
                       invariant became NaN at a finite state (it left the set where that
                       invariant is defined; an infinite invariant is ``diverged``)
``diverged``           a state became non-finite or :math:`|z| >` ``max_norm``
``entropy_decreased``  completed, but the entropy fell below its running maximum by more
                       than the tolerance (a dissipation that is not semi-definite; the message
                       gives the time; :func:`rpgeom.dynamics.admissibility.monitor_entropy`;
                       in batches, at the check times)
``failed``             the integrator reported an error (step-size underflow, too many steps,
                       Newton not converging)
``interrupted``        not computed: the run was interrupted first (batches)
=====================  ======================================================================

The compiled batch graph carries the outcome as a number, :class:`StopCode`; the code
is sticky (the first non-zero code at a check time is kept) and :data:`STATUS_OF_CODE`
turns it into a status.
"""

from __future__ import annotations

from enum import IntEnum

from rpgeom.core.words import Word

__all__ = ["Status", "COMPLETED", "CONVERGED", "NOT_CONVERGED", "LEFT_DOMAIN", "DIVERGED",
           "FAILED", "INTERRUPTED", "ENTROPY_DECREASED", "TRAJECTORY_STATUSES", "BATCH_STATUSES",
           "StopCode", "STATUS_OF_CODE"]


class Status(Word):
    """The one status enum (see the table above). A member equals its word
    (``Status.COMPLETED == "completed"``), prints as it and is written as it to JSON, so
    files and the command line show the words."""

    COMPLETED = "completed"
    CONVERGED = "converged"
    NOT_CONVERGED = "not_converged"
    LEFT_DOMAIN = "left_domain"
    DIVERGED = "diverged"
    ENTROPY_DECREASED = "entropy_decreased"
    FAILED = "failed"
    INTERRUPTED = "interrupted"


COMPLETED = Status.COMPLETED
CONVERGED = Status.CONVERGED
NOT_CONVERGED = Status.NOT_CONVERGED
LEFT_DOMAIN = Status.LEFT_DOMAIN
DIVERGED = Status.DIVERGED
FAILED = Status.FAILED
INTERRUPTED = Status.INTERRUPTED
ENTROPY_DECREASED = Status.ENTROPY_DECREASED

#: The statuses of a single trajectory.
TRAJECTORY_STATUSES = (COMPLETED, ENTROPY_DECREASED, LEFT_DOMAIN, DIVERGED, FAILED)
#: The statuses of a batch trajectory (``completed`` refined by the field tolerance).
BATCH_STATUSES = (CONVERGED, NOT_CONVERGED, ENTROPY_DECREASED, LEFT_DOMAIN, DIVERGED, FAILED,
                  INTERRUPTED)


class StopCode(IntEnum):
    """Integer outcome codes of the compiled batch graph (its ``code`` output).

    ``RUNNING`` (0) means finite, bounded and in the domain at every check so far;
    a trajectory whose final code is 0 completed.  ``FAILED`` (3) is set outside the
    graph, for a trajectory whose adaptive integrator raised.  ``NOT_COMPUTED`` (-1)
    marks results never filled in (an interrupted batch).
    """

    NOT_COMPUTED = -1
    RUNNING = 0
    LEFT_DOMAIN = 1
    DIVERGED = 2
    FAILED = 3


#: The status of a trajectory whose final code is not ``RUNNING``.
STATUS_OF_CODE = {StopCode.LEFT_DOMAIN: LEFT_DOMAIN, StopCode.DIVERGED: DIVERGED,
                  StopCode.FAILED: FAILED, StopCode.NOT_COMPUTED: INTERRUPTED}
