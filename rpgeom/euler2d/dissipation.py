r"""The metriplectic dissipation of the Zeitlin model: from the operator curvature.

On :math:`\mathfrak{su}(N)^* \cong \mathfrak{su}(N)` (Frobenius pairing
:math:`\langle X, Y\rangle = \mathrm{Re\,tr}(X^\dagger Y) = -\mathrm{tr}(XY)`) with the
trace-form metric, which is bi-invariant, the contravariant Levi-Civita connection is half
the bracket and the curvature is :math:`R(a, b)c = -\tfrac14[[a, b], c]`. The metriplectic
field of rpgeom, :math:`-\sharp R(D_H, D_S)D_H`, is then the double bracket

.. math::
   \dot W_{\mathrm{diss}} = \tfrac14\,[[D_H, D_S], D_H].

:func:`curvature_field` returns that field as rpgeom's operator curvature computes it
(:meth:`OperatorCurvature.metriplectic_field_matrix
<rpgeom.geometry.operator_curvature.OperatorCurvature.metriplectic_field_matrix>` on the
matrix representation of ``su``): for the trace form, certified bi-invariant, the curvature
itself selects this double bracket (two products, :mod:`rpgeom.geometry.skew_field`), so the
tests also compare :func:`curvature_field` with the exact curvature tensors;
:func:`double_bracket` is the formula written out, the second method they compare with.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import numpy as np

from rpgeom import algebras
from rpgeom.algebras.matrix_family import MatrixRepresentation
from rpgeom.geometry.metric_operator import TraceForm
from rpgeom.geometry.operator_curvature import OperatorCurvature

__all__ = ["MatrixField", "double_bracket", "curvature_field"]

#: ``field(D_H, D_S) -> matrix``: the metriplectic field at the gradients (matrices).
MatrixField = Callable[[np.ndarray, np.ndarray], np.ndarray]

_bracket = MatrixRepresentation.bracket  # the commutator AB - BA


def double_bracket(dh: np.ndarray, ds: np.ndarray) -> np.ndarray:
    r""":math:`\tfrac14[[D_H, D_S], D_H]`: the bi-invariant case written out (reference)."""
    return 0.25 * _bracket(_bracket(dh, ds), dh)


def curvature_field(n: int) -> tuple[MatrixField, str]:
    r"""The metriplectic field :math:`-\sharp R(D_H, D_S)D_H` of ``su(N)`` with the trace form.

    Built by :meth:`OperatorCurvature.for_matrices` on ``rpgeom.algebras.get("su", n=N)``'s
    matrix representation, Lie–Poisson sign -1. Returns the field and a one-line name of its
    source (recorded in run summaries). The construction is cheap (the representation builds
    its structure constants lazily, and the matrix backend never needs them); one evaluation
    is two :math:`N \times N` products, :math:`O(N^3)` (the double bracket, one product
    per commutator: :mod:`rpgeom.geometry.skew_field`).
    """
    algebra = algebras.get("su", n=n)
    curvature = OperatorCurvature.for_matrices(algebra.representation, metric=TraceForm(),
                                               sign=-1)
    # the model's D_H = -P, D_S = -W are su(N) elements (skew-Hermitian): no per-call check
    field: MatrixField = partial(curvature.metriplectic_field_matrix, in_algebra=True)
    return field, "OperatorCurvature.for_matrices(su(N), TraceForm(), sign=-1)"

