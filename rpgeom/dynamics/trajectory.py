"""A computed trajectory: :class:`Trajectory`, what :func:`rpgeom.dynamics.integrate.simulate`
returns."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import IO, Any, final

import numpy as np

from rpgeom.core.files import atomic_write
from rpgeom.dynamics.sample_checks import check_invariants
from rpgeom.dynamics.status import COMPLETED

__all__ = ["Trajectory"]


@final
@dataclass(frozen=True, eq=False)
class Trajectory:
    """A computed trajectory.

    Attributes
    ----------
    t : (m,) array
    z : (m, n) array, rows are states at ``t``
    state_names : list of str
    invariants : dict name -> (m,) array (H, S and the monitored Casimirs)
    conserved : list of str, the names the flow must keep
    status : one of :data:`rpgeom.dynamics.status.TRAJECTORY_STATUSES`: ``"completed"``
        (reached ``t_final``), ``"left_domain"``, ``"diverged"`` or ``"failed"``
    message : str, what happened (and when) if not completed
    stats : dict, solver statistics

    No trajectory with a non-finite invariant is ``completed``
    (:func:`rpgeom.dynamics.sample_checks.check_invariants`, applied here): one ends before
    the first sample where an invariant is NaN (status ``left_domain``) or infinite
    (``diverged``), the message naming the invariant and the time. If that is the first
    sample (a start outside the set where the invariant is defined), the trajectory is
    that sample alone, its invariants as computed there.
    """

    t: np.ndarray
    z: np.ndarray
    state_names: list[str]
    invariants: dict[str, np.ndarray]
    conserved: list[str]
    status: str = COMPLETED
    message: str = ""
    stats: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        bad, status, message = check_invariants(self.t, self.invariants)
        if bad == len(self.t):
            return
        keep = max(bad, 1)  # a trajectory has its start
        object.__setattr__(self, "t", self.t[:keep])
        object.__setattr__(self, "z", self.z[:keep])
        object.__setattr__(self, "invariants", {k: v[:keep] for k, v in self.invariants.items()})
        object.__setattr__(self, "status", status)
        object.__setattr__(self, "message", message)

    @property
    def ok(self) -> bool:
        """Whether the run reached ``t_final`` (status ``"completed"``)."""
        return self.status == COMPLETED

    @property
    def final(self) -> np.ndarray:
        return self.z[-1]

    @property
    def entropy(self) -> np.ndarray:
        return self.invariants["S"]

    def drift(self, name: str, relative: bool = False) -> float:
        """Maximal :math:`|I(t) - I(0)|` along the trajectory.

        Relative to :math:`|I(0)|` if ``relative`` (and :math:`I(0) \\ne 0`). NaN when an
        invariant is not finite (``inf - inf``: a state near overflow), which the CLI's
        strict JSON reports as non-finite.
        """
        v = self.invariants[name]
        with np.errstate(invalid="ignore"):  # inf - inf is NaN, said in the docstring
            d = float(np.max(np.abs(v - v[0])))
        return d / abs(float(v[0])) if relative and v[0] != 0 else d

    def max_drifts(self) -> dict[str, float]:
        """Maximal absolute drift of each conserved invariant."""
        return {n: self.drift(n) for n in self.conserved}

    def entropy_monotone(self, tol: float = 1e-9) -> bool:
        """Whether S never decreases by more than ``tol * max(1, |S|)`` between samples."""
        s = self.entropy
        with np.errstate(invalid="ignore"):  # a non-finite S is not monotone: False
            return bool(np.all(np.diff(s) >= -tol * max(1.0, float(np.abs(s).max()))))

    def plot(self, log_time: bool = False) -> Any:
        """A matplotlib ``Figure``: each state component against t (and a notebook shows it).

        ``log_time`` puts t on a logarithmic axis (from the first positive sample), so an
        early transient is not squeezed into the start. Built without pyplot (no global
        figure state); save it with ``fig.savefig(path)``.
        """
        from matplotlib.figure import Figure

        n = self.z.shape[1]
        fig = Figure(figsize=(8, 1.6 * n + 0.6), layout="constrained")
        axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
        keep = self.t > 0 if log_time else np.ones(self.t.size, dtype=bool)
        for k, ax in enumerate(axes):
            ax.plot(self.t[keep], self.z[keep, k], lw=1)
            ax.set_ylabel(self.state_names[k])
            if log_time:
                ax.set_xscale("log")
        axes[-1].set_xlabel("t")
        fig.suptitle(f"status: {self.status}")
        return fig

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Write t, states and invariants as CSV (atomically, :mod:`rpgeom.core.files`)."""
        cols = ["t", *self.state_names, *self.invariants]
        data = np.column_stack([self.t, self.z, *self.invariants.values()])

        def write(fh: IO[bytes]) -> None:
            fh.write((",".join(cols) + "\n").encode())
            np.savetxt(fh, data, delimiter=",", fmt="%.17g")

        atomic_write(path, write)
