r"""(Pseudo-)metrics on 1-forms (cometrics) :math:`g^{ij} = g(dz^i, dz^j)`.

:math:`g_{ij}` denotes the inverse matrix. Indefinite metrics are allowed, singular
ones are refused. A metric is *constant* when its entries do not depend on the
coordinates; the fast exact paths of rpgeom apply to constant metrics.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property
from typing import Any, final

import numpy as np
import sympy

from rpgeom.algebras.lie_algebra import LieAlgebra
from rpgeom.core.exact import is_zero, to_exact
from rpgeom.core.exact_linalg import is_rational_matrix, rational_determinant, rational_inverse
from rpgeom.geometry.metric_operator import CoordinateMetric

__all__ = ["Metric", "EuclideanMetric", "ConstantMetric", "KillingMetric", "MetricField"]


class Metric(ABC):
    """A nondegenerate symmetric bilinear form on 1-forms."""

    @abstractmethod
    def matrix(self) -> sympy.Matrix:
        """:math:`g^{ij}`, a symmetric sympy matrix (constant or in the coordinates)."""

    @property
    def dim(self) -> int:
        return int(self.matrix().shape[0])

    def free_symbols(self) -> set[sympy.Symbol]:
        """The symbols in :math:`g^{ij}` (coordinates and parameters)."""
        return set(self.matrix().free_symbols)

    def nonzero_entries(self) -> dict[tuple[int, int], sympy.Expr]:
        """``{(i, j): g^{ij}}`` of the nonzero entries (without touching the zeros)."""
        return dict(self.matrix().todok())

    def inverse_nonzero_entries(self) -> dict[tuple[int, int], sympy.Expr]:
        """``{(i, j): g_{ij}}`` of the nonzero entries of the inverse."""
        return dict(self.inverse().todok())

    def inverse(self) -> sympy.Matrix:
        """:math:`g_{ij}`, the inverse of :math:`g^{ij}`."""
        return self._inverse

    @cached_property
    def _inverse(self) -> sympy.Matrix:
        # cached on the metric (frozen dataclasses keep cached_property values in __dict__)
        m = self.matrix()
        if is_rational_matrix(m):
            return rational_inverse(m)  # FLINT's exact rational inverse
        inv = m.inv() if self.is_constant() else m.inv(method="LU")
        return inv.applyfunc(sympy.cancel) if not self.is_constant() else inv

    def is_constant(self, coords: tuple[sympy.Symbol, ...] | None = None) -> bool:
        """Whether :math:`g^{ij}` is independent of ``coords`` (all symbols if omitted)."""
        free = self.free_symbols()
        return not free if coords is None else not (free & set(coords))

    def signature(self) -> tuple[int, int]:
        """(number of positive, number of negative) eigenvalues of a constant metric."""
        if not self.is_constant():
            raise ValueError("the signature of a metric field depends on the point")
        ev = np.linalg.eigvalsh(np.array(self.matrix().evalf(), dtype=float))
        return int((ev > 0).sum()), int((ev < 0).sum())

    def operator(self, representation: Any) -> CoordinateMetric:
        r"""The float representation of this constant metric on a matrix algebra: the
        :class:`~rpgeom.geometry.metric_operator.MetricOperator` with the same :math:`g^{ij}`
        in the representation's basis (one metric, two number types: exact here, floats for
        the operator curvature of large algebras).

        Raises
        ------
        ValueError
            For a metric field (not constant) or a dimension other than the representation's.
        """
        if not self.is_constant():
            raise ValueError("only a constant metric has an operator form on a matrix algebra")
        if self.dim != int(representation.dim):
            raise ValueError(f"metric of dimension {self.dim} on a representation of dimension "
                             f"{representation.dim}")
        return CoordinateMetric(representation, np.array(self.matrix().evalf(), dtype=float))

    def __call__(self, alpha: Any, beta: Any) -> sympy.Expr:
        """:math:`g(\\alpha, \\beta) = g^{ij}\\alpha_i\\beta_j` for component lists."""
        g = self.matrix()
        n = self.dim
        return sympy.expand(sum((alpha[i] * g[i, j] * beta[j] for i in range(n) for j in range(n)),
                                sympy.Integer(0)))


def _validated(m: sympy.Matrix, what: str) -> sympy.Matrix:
    if m.shape[0] != m.shape[1] or m.shape[0] == 0:
        raise ValueError(f"{what} must be a non-empty square matrix, got shape {m.shape}")
    n = m.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            if not is_zero(m[i, j] - m[j, i]):
                raise ValueError(f"{what} is not symmetric: g[{i},{j}] = {m[i, j]} but "
                                 f"g[{j},{i}] = {m[j, i]}")
    det = rational_determinant(m) if is_rational_matrix(m) else m.det(method="berkowitz")
    if is_zero(det):
        raise ValueError(f"{what} is singular (determinant 0): a metric must be nondegenerate")
    return m


@final
@dataclass(frozen=True, eq=False)
class EuclideanMetric(Metric):
    """:math:`g^{ij} = \\delta^{ij}` on :math:`n` coordinates."""

    n: int

    def __post_init__(self) -> None:
        if not isinstance(self.n, int) or self.n < 1:
            raise ValueError(f"EuclideanMetric needs a positive integer dimension, got {self.n!r}")

    @property
    def dim(self) -> int:
        return self.n

    def free_symbols(self) -> set[sympy.Symbol]:
        return set()

    def nonzero_entries(self) -> dict[tuple[int, int], sympy.Expr]:
        return {(i, i): sympy.Integer(1) for i in range(self.n)}

    def inverse_nonzero_entries(self) -> dict[tuple[int, int], sympy.Expr]:
        return self.nonzero_entries()

    def inverse(self) -> sympy.Matrix:
        return sympy.eye(self.n)

    def matrix(self) -> sympy.Matrix:
        return sympy.eye(self.n)


@final
@dataclass(frozen=True, eq=False, init=False)
class ConstantMetric(Metric):
    """A constant symmetric nondegenerate :math:`g^{ij}` (exact entries; indefinite allowed).

    Parameters
    ----------
    entries : (n, n) array_like
        Exact entries (ints, Fractions, sympy Rationals or symbols; floats are refused);
        stored as a validated sympy Matrix.
    """

    entries: sympy.Matrix

    def __init__(self, entries: Any) -> None:
        raw = entries if isinstance(entries, sympy.MatrixBase) else sympy.Matrix(entries)
        m = sympy.Matrix(raw).applyfunc(lambda v: to_exact(v, "metric entry"))
        object.__setattr__(self, "entries", _validated(m, "metric"))

    def matrix(self) -> sympy.Matrix:
        return self.entries


@final
@dataclass(frozen=True, eq=False)
class KillingMetric(Metric):
    r"""The Killing metric (semisimple algebras only).

    :math:`g^{ij} = K_{ij} = \mathrm{tr}(\mathrm{ad}_{e_i}\mathrm{ad}_{e_j})`.

    1-forms on :math:`\mathfrak g^*` are elements of :math:`\mathfrak g`, so the Killing form is
    directly a metric on 1-forms. For compact algebras it is negative definite
    (so3: :math:`K = -2\delta`); the connection is that of :math:`\delta` (scale invariant) and
    the 4-bracket is :math:`-2` times the Euclidean one.
    """

    algebra: LieAlgebra

    def __post_init__(self) -> None:
        if not self.algebra.is_semisimple():
            raise ValueError(f"algebra {self.algebra.name or self.algebra.basis} is not "
                             "semisimple: its Killing form is degenerate and is not a metric")

    def matrix(self) -> sympy.Matrix:
        return self.algebra.killing_form()


@final
@dataclass(frozen=True, eq=False, init=False)
class MetricField(Metric):
    """A metric :math:`g^{ij}(z)` whose entries are expressions in the coordinates.

    Parameters
    ----------
    entries : (n, n) array_like of sympy expressions
    coords : sequence of sympy.Symbol, optional
        The coordinates the entries are written in (checked against the Poisson structure's).
    """

    entries: sympy.Matrix
    coords: tuple[sympy.Symbol, ...]

    def __init__(self, entries: Any, coords: Any = ()) -> None:
        object.__setattr__(self, "entries", _validated(sympy.Matrix(entries), "metric field"))
        object.__setattr__(self, "coords", tuple(coords))

    def matrix(self) -> sympy.Matrix:
        return self.entries
