r"""State families and printed criteria: the hooks a system offers to the stability maps.

A stability map (:func:`rpgeom.app.stability_map.stability_map`) integrates a grid of
initial states and classifies where each one ends. Which states, which end states count
as "on target", and which published criteria to compare with are specific to a system, so
the system carries them: :attr:`MetriplecticSystem.families
<rpgeom.dynamics.system.MetriplecticSystem.families>` (name -> :class:`Family`) and
:attr:`~rpgeom.dynamics.system.MetriplecticSystem.criteria` (a :data:`Criteria` callable).
The map uses only these hooks and knows nothing about any particular system.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, final

import numpy as np

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["Family", "Criteria"]

#: ``criteria(system, z, p) -> {name: (predicted_stable, applies)}``: published
#: linear-stability criteria at the equilibria ``z`` (``(N, n)``) with parameter rows ``p``
#: (``(N, n_p)``); both values are ``(N,)`` boolean arrays, ``applies`` marking where the
#: source states the criterion. Return ``{}`` where none applies (e.g. other parameters).
Criteria = Callable[["MetriplecticSystem", np.ndarray, np.ndarray],
                    dict[str, tuple[np.ndarray, np.ndarray]]]


@final
@dataclass(frozen=True)
class Family:
    """A two-parameter family of initial states of one system, and how to judge its ends.

    Parameters
    ----------
    name : str
        Key in the system's ``families``.
    a_label, b_label : str
        Axis labels of the two family parameters.
    states : callable ``states(a, b, **options) -> (z0, z_eq)``
        For flat arrays ``a``, ``b`` of length ``N``: initial states ``(N, n)`` and either
        the equilibria ``(N, n)`` the family perturbs (the linear stability is taken
        there) or None (it is taken at the relaxed end states).
    description : str
        One line for the docs and the CLI.
    defaults : mapping name -> float
        The keyword options of ``states`` and their defaults (the only options accepted).
    aligned : callable ``aligned(z, tol) -> (N,) bool``
        Whether end states ``z`` ``(N, n)`` are aligned with the target orientation
        within the relative tolerance ``tol`` (the map's ``align_tol``).
    side : callable ``side(z) -> (N,) float``
        Signed orientation of states (> 0 on the target side); a perturbed equilibrium
        "returned" if its end state is aligned and on the same side as its start.
    target : str
        Name of the outcome class "converged, aligned, ``side > 0``" (e.g. ``"upright"``).
    other : str
        Name of the outcome class "converged elsewhere" (e.g. ``"inverted/other"``).
    """

    name: str
    a_label: str
    b_label: str
    states: Callable[..., tuple[np.ndarray, np.ndarray | None]]
    description: str
    aligned: Callable[[np.ndarray, float], np.ndarray]
    side: Callable[[np.ndarray], np.ndarray]
    defaults: Mapping[str, float] = field(default_factory=dict)
    target: str = "on_target"
    other: str = "other"

    def build(self, a: np.ndarray, b: np.ndarray, options: Mapping[str, float] | None = None
              ) -> tuple[np.ndarray, np.ndarray | None, dict[str, float]]:
        """``(z0, z_eq, options)`` for the grid points ``a``, ``b`` (options checked)."""
        opts = {**self.defaults, **dict(options or {})}
        unknown = [k for k in opts if k not in self.defaults]
        if unknown:
            raise ValueError(f"family {self.name!r} has no option {unknown[0]!r} "
                             f"(options: {', '.join(self.defaults) or 'none'})")
        z0, z_eq = self.states(a, b, **opts)
        return z0, z_eq, opts
