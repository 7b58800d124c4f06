r"""The numeric-model protocol: what every door (simulate, batches, maps, stability, export) reads.

A *model* is anything that offers the attributes of :class:`NumericModel`: the state
(its dimension, shape and names), the parameters (names, defaults, a vector in the order
of the CasADi parameter input ``p``), the vector field :math:`\dot z = f(z, p)` and its
Jacobian as CasADi functions, the monitored invariants (which of them the flow conserves,
which the dissipation drives), the state domain (constraints :math:`c(z, p) > 0` with their
messages), a hash of the exact source, and the admissibility verdict of its dissipation
(:class:`rpgeom.dynamics.admissibility.Admissibility`).

:class:`rpgeom.MetriplecticSystem` implements it from its exact derivation; a model on a
large matrix algebra implements it through the operator curvature. The integrators
(:mod:`rpgeom.dynamics.integrate`), the batches (:mod:`rpgeom.batch`) and the export read
nothing else, so every model enters every door, and the one gate
(:mod:`rpgeom.dynamics.gate`) applies the same rule at all of them.

Conventions
-----------
* ``rhs(z, p) -> zdot`` and ``jac(z, p) -> d zdot / dz`` are CasADi functions of a column
  ``z`` of length ``dim`` and a column ``p`` of length ``len(parameter_names)``; a state of
  shape ``state_shape`` (e.g. a matrix) is flattened in C order.
* ``invariants(z, p)`` has one scalar output per name of ``invariant_names``; ``"H"`` and
  ``"S"`` (the entropy, 0 without one) come first. ``conserved`` names the invariants the
  exact flow keeps (its values may be expressions; only the keys are read here).
* ``constraint_functions[i](z, p) > 0`` inside the domain; ``state_constraints[i]`` carries
  the description printed when it is violated.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    import casadi as ca

    from rpgeom.dynamics.admissibility import Admissibility

__all__ = ["NumericModel", "state_shape"]


@runtime_checkable
class NumericModel(Protocol):
    """The attributes the integrators, batches, maps and export use (see the module docstring)."""

    @property
    def name(self) -> str: ...

    @property
    def parameters(self) -> Mapping[str, float]: ...

    @property
    def dim(self) -> int: ...

    @property
    def state_names(self) -> list[str]: ...

    @property
    def parameter_names(self) -> list[str]: ...

    @property
    def parameter_vector(self) -> np.ndarray: ...

    @property
    def rhs(self) -> ca.Function: ...

    @property
    def jac(self) -> ca.Function: ...

    @property
    def invariants(self) -> ca.Function: ...

    @property
    def invariant_names(self) -> list[str]: ...

    @property
    def conserved(self) -> Mapping[str, Any]: ...

    @property
    def conserved_function(self) -> ca.Function: ...

    @property
    def conserved_jacobian(self) -> ca.Function: ...

    @property
    def constraint_functions(self) -> list[ca.Function]: ...

    @property
    def state_constraints(self) -> Sequence[Any]: ...

    @property
    def source_hash(self) -> str: ...

    @property
    def admissibility(self) -> Admissibility: ...

    def with_parameters(self, **values: float) -> NumericModel: ...

    def check_state(self, z: Any) -> np.ndarray: ...


def state_shape(model: Any) -> tuple[int, ...]:
    """The shape of one state of ``model``: its ``state_shape`` if declared, else ``(dim,)``."""
    shape = getattr(model, "state_shape", None)
    return tuple(int(k) for k in shape) if shape is not None else (int(model.dim),)
