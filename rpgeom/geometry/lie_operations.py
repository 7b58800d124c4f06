r"""The algebra primitives the operator curvature is written over, with two backends.

A constant covector on :math:`\mathfrak g^*` is an element :math:`a \in \mathfrak g`; a point
of :math:`\mathfrak g^*` (and the value of :math:`g^\sharp`) is a dual element
:math:`\mu \in \mathfrak g^*`. The primitives are

========================  =====================================================================
``bracket(a, b)``         the Lie bracket :math:`[a, b] \in \mathfrak g`,
                          :math:`[e_i, e_j] = C^{ij}_k e_k`
``coad(b, mu)``           :math:`\mathrm{coad}(b, \mu)_m = \mu([b, e_m]) = C^{jm}_p b_j\mu_p`
                          (:math:`\mathrm{ad}_b^T\mu \in \mathfrak g^*`)
``sharp(a)``              :math:`(g^\sharp a)^i = g^{ij}a_j`, :math:`\mathfrak g \to \mathfrak g^*`
``flat(mu)``              its inverse, :math:`\mathfrak g^* \to \mathfrak g`
``pair(mu, a)``           :math:`\mu(a)`
========================  =====================================================================

plus the conversions to and from coordinates (``element``, ``coordinates``, ``dual``,
``dual_coordinates``). :class:`StructureConstantOperations` evaluates them by gathers and
bincounts over the nonzero structure constants, :math:`O(\mathrm{nnz}(C))` each (plus
:math:`O(n^2)` for a non-Euclidean metric); :class:`MatrixOperations` by matrix products,
:math:`O(N^3)` each, for an algebra with a matrix representation: :math:`\mathfrak g^*` is
identified with :math:`\mathfrak g` by the Frobenius pairing
:math:`\langle X, Y\rangle_F = \mathrm{Re\,tr}(X^\dagger Y)`, and since
:math:`\langle M, [B, X]\rangle_F = \langle [B^\dagger, M], X\rangle_F`,
:math:`\mathrm{coad}(B, M) = [B^\dagger, M]` (every family here is closed under :math:`\dagger`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, final

import numpy as np
import scipy.sparse as sparse

from rpgeom.algebras.lie_algebra import LieAlgebra
from rpgeom.geometry.metric_operator import MetricOperator, as_float_matrix

__all__ = ["LieOperations", "StructureConstantOperations", "MatrixOperations"]

_PROBE_SEED = 20260  # fixed: the probes of bi-invariance are reproducible


@final
@dataclass(frozen=True, eq=False)
class _Conversion:
    r"""Coordinates to a single matrix and back as one sparse product each.

    ``to`` maps coordinates to the (float view of the) flattened matrix, ``back`` the float
    view to :math:`\langle E_k, A\rangle_F` (integer entries: the dual coordinates).
    """

    to: Any
    back: Any
    n: int
    complex_: bool

    @classmethod
    def of(cls, rep: Any) -> _Conversion | None:
        b = getattr(rep, "_basis", None)
        if b is None or b.size != rep.n:
            return None
        complex_ = rep.dtype is np.complex128
        if not complex_ and np.any(b.im):
            return None
        pos = b.row * rep.n + b.col
        if complex_:
            rows, vals = np.concatenate([2 * pos, 2 * pos + 1]), np.concatenate([b.re, b.im])
            elems, size = np.concatenate([b.elem, b.elem]), 2 * rep.n * rep.n
        else:
            rows, vals, elems, size = pos, b.re, b.elem, rep.n * rep.n
        to = sparse.csr_matrix((vals.astype(float), (rows, elems)), shape=(size, rep.dim))
        return cls(to, to.T.tocsr(), rep.n, complex_)

    def element(self, a: np.ndarray) -> np.ndarray:
        out = self.to @ a
        return (out.view(np.complex128) if self.complex_ else out).reshape(self.n, self.n)

    def dual_coordinates(self, m: np.ndarray) -> np.ndarray | None:
        """``None`` when ``m`` is not one matrix of the family's kind (the caller falls back)."""
        if m.shape != (self.n, self.n) or (m.dtype.kind == "c") != self.complex_:
            return None
        flat = np.ascontiguousarray(m, dtype=np.complex128 if self.complex_ else np.float64)
        return np.asarray(self.back @ flat.reshape(-1).view(np.float64))


class LieOperations(ABC):
    """The primitives of a Lie algebra with a constant metric (see the module docstring).

    ``sign`` is the Lie–Poisson sign: :math:`J^{ij} = \\mathrm{sign}\\,C^{ij}_k z^k`.
    Elements are arrays (vectors of shape ``(n,)`` or ``(N, N)`` matrices); linear
    combinations of them are numpy arithmetic.
    """

    sign: int

    @property
    @abstractmethod
    def dim(self) -> int:
        """The dimension n of the algebra."""

    @abstractmethod
    def bracket(self, a: Any, b: Any) -> np.ndarray:
        """:math:`[a, b] \\in \\mathfrak g`."""

    @abstractmethod
    def coad(self, b: Any, mu: Any) -> np.ndarray:
        """:math:`\\mathrm{ad}_b^T\\mu`: :math:`m \\mapsto \\mu([b, e_m])`, in
        :math:`\\mathfrak g^*`."""

    @abstractmethod
    def sharp(self, a: Any) -> np.ndarray:
        """:math:`g^\\sharp a \\in \\mathfrak g^*`."""

    @abstractmethod
    def flat(self, mu: Any) -> np.ndarray:
        """:math:`(g^\\sharp)^{-1}\\mu \\in \\mathfrak g`."""

    @abstractmethod
    def pair(self, mu: Any, a: Any) -> float:
        """:math:`\\mu(a)` for :math:`\\mu \\in \\mathfrak g^*`, :math:`a \\in \\mathfrak g`."""

    @abstractmethod
    def element(self, coords: Any) -> np.ndarray:
        """:math:`a = a_i e_i` from its coordinates (a covector's components)."""

    @abstractmethod
    def coordinates(self, a: Any) -> np.ndarray:
        """The coordinates :math:`a_i` of an element, shape ``(n,)``."""

    @abstractmethod
    def dual(self, z: Any) -> np.ndarray:
        """The dual element with coordinates :math:`z^k = \\mu(e_k)`."""

    @abstractmethod
    def dual_coordinates(self, mu: Any) -> np.ndarray:
        """The coordinates :math:`\\mu(e_k)` of a dual element, shape ``(n,)``."""

    @abstractmethod
    def cometric(self) -> np.ndarray:
        """The coordinate matrix :math:`g^{ij}`, ``(n, n)`` (small dimensions only)."""

    @abstractmethod
    def metric_is_positive(self) -> bool | None:
        """Whether the metric is positive-definite (``None``: not known)."""

    def metric_is_bi_invariant(self) -> bool:
        r"""Whether :math:`g([x, a], b) + g(a, [x, b]) = 0` for all x, a, b.

        Default: probed on seeded random elements, to a relative tolerance of 1e-10
        (a linear identity: a generic probe detects a violation with probability one).
        """
        rng = np.random.default_rng(_PROBE_SEED)
        for _ in range(2):
            x, a, b = (self.element(rng.normal(size=self.dim)) for _ in range(3))
            lhs = self.pair(self.sharp(self.bracket(x, a)), b)
            rhs = self.pair(self.sharp(a), self.bracket(x, b))
            scale = abs(lhs) + abs(rhs) + abs(self.pair(self.sharp(a), b))
            if abs(lhs + rhs) > 1e-10 * max(scale, 1e-300):
                return False
        return True

    def bi_invariance_reason(self) -> str:
        """How :meth:`metric_is_bi_invariant` was decided (for reports)."""
        return "probed on seeded random elements (relative tolerance 1e-10)"


@final
@dataclass(frozen=True, eq=False)
class StructureConstantOperations(LieOperations):
    """The primitives by gathers and bincounts over the nonzero structure constants.

    Parameters
    ----------
    algebra : LieAlgebra
        An algebra with rational structure constants.
    sign : int
        The Lie–Poisson sign (+1 or -1).
    cometric : array_like, optional
        A constant symmetric invertible :math:`g^{ij}`, ``(n, n)``; ``None`` is the
        Euclidean metric (the n x n products are skipped).
    """

    algebra: LieAlgebra
    sign: int = -1
    cometric_matrix: np.ndarray | None = None
    _idx: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] = field(init=False, repr=False)
    _inverse: np.ndarray | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.sign not in (1, -1):
            raise ValueError(f"the Lie–Poisson sign must be +1 or -1, got {self.sign!r}")
        if not self.algebra.exact_rational():
            raise ValueError("the operator curvature needs a Lie–Poisson structure with "
                             "numeric (rational) structure constants")
        items = list(self.algebra.constants.items())
        idx = np.array([k for k, _ in items], dtype=np.int64).reshape(-1, 3)
        values = np.array([float(v) for _, v in items], dtype=float)
        object.__setattr__(self, "_idx", (idx[:, 0], idx[:, 1], idx[:, 2], values))
        g = None
        if self.cometric_matrix is not None:
            g = as_float_matrix(self.cometric_matrix, self.algebra.dim, "cometric")
        object.__setattr__(self, "cometric_matrix", g)
        object.__setattr__(self, "_inverse", None if g is None else np.linalg.inv(g))

    @property
    def dim(self) -> int:
        return self.algebra.dim

    def _sum(self, index: np.ndarray, weights: np.ndarray) -> np.ndarray:
        return np.bincount(index, weights=weights, minlength=self.dim)

    def bracket(self, a: Any, b: Any) -> np.ndarray:
        i, j, k, v = self._idx
        return self._sum(k, v * np.asarray(a, dtype=float)[i] * np.asarray(b, dtype=float)[j])

    def coad(self, b: Any, mu: Any) -> np.ndarray:
        i, j, k, v = self._idx  # C^{ij}_k b_i mu_k, indexed by j
        return self._sum(j, v * np.asarray(b, dtype=float)[i] * np.asarray(mu, dtype=float)[k])

    def sharp(self, a: Any) -> np.ndarray:
        a = np.asarray(a, dtype=float)
        return a if self.cometric_matrix is None else self.cometric_matrix @ a

    def flat(self, mu: Any) -> np.ndarray:
        mu = np.asarray(mu, dtype=float)
        return mu if self._inverse is None else self._inverse @ mu

    def pair(self, mu: Any, a: Any) -> float:
        return float(np.asarray(mu, dtype=float) @ np.asarray(a, dtype=float))

    def element(self, coords: Any) -> np.ndarray:
        return np.asarray(coords, dtype=float).reshape(self.dim)

    def coordinates(self, a: Any) -> np.ndarray:
        return np.asarray(a, dtype=float)

    def dual(self, z: Any) -> np.ndarray:
        return np.asarray(z, dtype=float).reshape(self.dim)

    def dual_coordinates(self, mu: Any) -> np.ndarray:
        return np.asarray(mu, dtype=float)

    def cometric(self) -> np.ndarray:
        g = self.cometric_matrix
        return np.eye(self.dim) if g is None else g.copy()

    def metric_is_positive(self) -> bool | None:
        g = self.cometric_matrix
        return True if g is None else bool(np.linalg.eigvalsh(g).min() > 0)


@final
@dataclass(frozen=True, eq=False)
class MatrixOperations(LieOperations):
    r"""The primitives by matrix products, for an algebra with a matrix representation.

    Elements are ``(N, N)`` matrices :math:`A = a_i E_i`; dual elements are the matrices
    :math:`M \in \mathfrak g` with :math:`\mu(e_k) = \langle M, E_k\rangle_F`. Then
    ``bracket`` is :math:`AB - BA`, ``coad(B, M)`` is :math:`[B^\dagger, M]`, ``sharp`` is
    the metric operator :math:`\mathcal G` and ``flat`` is :math:`\mathcal G^{-1}`: each is
    :math:`O(N^3)` and nothing of size :math:`\dim^2` is formed.

    Parameters
    ----------
    representation : MatrixRepresentation
        ``to_matrix``, ``from_matrix``, ``dual_to_matrix``, ``dual_from_matrix``,
        ``dagger``, ``bracket``, ``inner``, ``dim``, ``n``
        (:mod:`rpgeom.algebras.matrix_family`).
    metric : MetricOperator
    sign : int
        The Lie–Poisson sign (+1 or -1).
    """

    representation: Any
    metric: MetricOperator
    sign: int = -1
    _conversion: _Conversion | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.sign not in (1, -1):
            raise ValueError(f"the Lie–Poisson sign must be +1 or -1, got {self.sign!r}")
        if not isinstance(self.metric, MetricOperator):
            raise TypeError(f"metric must be a MetricOperator, got {type(self.metric).__name__}")
        self.metric.check(self.representation)
        object.__setattr__(self, "_conversion", _Conversion.of(self.representation))

    @property
    def dim(self) -> int:
        return int(self.representation.dim)

    def bracket(self, a: Any, b: Any) -> np.ndarray:
        return self.representation.bracket(a, b)

    def coad(self, b: Any, mu: Any) -> np.ndarray:
        b, mu = np.asarray(b), np.asarray(mu)
        # a real family's dagger is the transpose: a view, no conjugated copy
        bd = np.swapaxes(b, -1, -2) if b.dtype.kind == "f" else self.representation.dagger(b)
        return bd @ mu - mu @ bd

    def sharp(self, a: Any) -> np.ndarray:
        return np.asarray(self.metric.apply(a))

    def flat(self, mu: Any) -> np.ndarray:
        return np.asarray(self.metric.solve(mu))

    def pair(self, mu: Any, a: Any) -> float:
        return float(np.real(np.vdot(np.asarray(mu), np.asarray(a))))

    def element(self, coords: Any) -> np.ndarray:
        a = np.asarray(coords, dtype=float)
        if self._conversion is not None and a.shape == (self.dim,):
            return self._conversion.element(a)
        return np.asarray(self.representation.to_matrix(a))

    def _pairings(self, m: Any) -> np.ndarray | None:
        r""":math:`\langle E_k, M\rangle_F` of one matrix by the sparse product, if it applies."""
        return None if self._conversion is None else self._conversion.dual_coordinates(
            np.asarray(m))

    def coordinates(self, a: Any) -> np.ndarray:
        z = self._pairings(a)
        if z is not None:
            return z / self.representation.gram
        return np.asarray(self.representation.from_matrix(a), dtype=float)

    def dual(self, z: Any) -> np.ndarray:
        return np.asarray(self.representation.dual_to_matrix(np.asarray(z, dtype=float)))

    def dual_coordinates(self, mu: Any) -> np.ndarray:
        z = self._pairings(mu)
        if z is not None:
            return z
        return np.asarray(self.representation.dual_from_matrix(mu), dtype=float)

    def cometric(self) -> np.ndarray:
        return as_float_matrix(self.metric.cometric(self.representation), self.dim, "cometric")

    def metric_is_positive(self) -> bool | None:
        return self.metric.is_positive(self.representation)

    def metric_is_bi_invariant(self) -> bool:
        known = self.metric.is_bi_invariant(self.representation)
        return super().metric_is_bi_invariant() if known is None else known

    def bi_invariance_reason(self) -> str:
        known = self.metric.is_bi_invariant(self.representation)
        return super().bi_invariance_reason() if known is None else self.metric.describe()
