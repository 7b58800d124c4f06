r"""The primitives of the operator curvature over CasADi MX: the metriplectic field as a graph.

:class:`GraphOperations` is a :class:`~rpgeom.geometry.lie_operations.LieOperations` whose
elements are :class:`SymbolicMatrix` values, an :math:`N\times N` matrix of a skew-Hermitian
family (so, su, u) held as CasADi MX (its real part and, for su and u, its imaginary part).
:meth:`OperatorCurvature.field_elements
<rpgeom.geometry.operator_curvature.OperatorCurvature.field_elements>` evaluated over it is
the formula of :mod:`rpgeom.geometry.operator_curvature` (written once, there) as an MX graph
of dense matrix products (``mtimes``) and sparse constant maps: :math:`O(N^3)` per evaluation
and no array of size :math:`\dim^2` (unless the metric is a dense coordinate metric).

Skew-Hermitian elements make two primitives one product each: for :math:`A, B` in the algebra,
:math:`(AB)^\dagger = B^\dagger A^\dagger = BA`, so

.. math:: [A, B] = AB - (AB)^\dagger, \qquad
   \mathrm{coad}(B, M) = [B^\dagger, M] = -[B, M] = (BM)^\dagger - BM

(a dual element :math:`M` is a matrix of the algebra too, by the Frobenius identification).

Vectorisation
-------------
A matrix is the column :math:`x = [\mathrm{vec\,Re}\,X;\ \mathrm{vec\,Im}\,X]` (CasADi's
column-major ``vec``; the imaginary half only for su and u). With :math:`T` the sparse
constant whose column :math:`k` is :math:`x(E_k)`: ``element(a)`` is :math:`Ta`,
:math:`\langle E_k, X\rangle_F = (T^Tx)_k`, so ``dual_coordinates`` is :math:`T^Tx` and
``coordinates`` is :math:`T^Tx/g_k` (:math:`g_k = \langle E_k, E_k\rangle_F`). The metric,
with cometric :math:`g^{ij}`: ``sharp`` is :math:`T\,\mathrm{diag}(1/g)\,g^{ij}\,
\mathrm{diag}(1/g)\,T^T` and ``flat`` is :math:`T\,(g^{ij})^{-1}\,T^T`, one sparse
:math:`2N^2\times 2N^2` constant each when the cometric is diagonal (the trace form,
:class:`~rpgeom.geometry.metric_operator.BasisWeight`); the trace form's are the identity on
the algebra and are skipped.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, final

import casadi as ca
import numpy as np
import scipy.sparse as sparse
import sympy

from rpgeom.geometry.lie_operations import LieOperations, MatrixOperations
from rpgeom.geometry.metric_operator import BasisWeight, MetricOperator, TraceForm

__all__ = ["SymbolicMatrix", "GraphOperations", "basis_columns", "SKEW_HERMITIAN_FAMILIES",
           "CASIMIR"]

#: The matrix families whose elements are skew-Hermitian (the products above need it).
SKEW_HERMITIAN_FAMILIES = ("so", "su", "u")
#: The symbol of the trace-form Casimir :math:`C = \tfrac12\langle M, M\rangle_F` in entropies.
CASIMIR = sympy.Symbol("C", real=True)
_CHUNK = 256  # basis elements converted to matrices at once (bounds the memory of T's build)


@final
@dataclass(frozen=True, eq=False)
class SymbolicMatrix:
    """An :math:`N\\times N` matrix as CasADi MX: ``re`` and ``im`` (``None``: a real matrix).

    Supports ``+``, ``-``, negation, multiplication by a scalar (a number or a 1 x 1 MX) and
    ``@`` (the matrix product, four real products for complex matrices).
    """

    re: Any
    im: Any = None

    def _zip(self, other: SymbolicMatrix, op: Any) -> SymbolicMatrix:
        im = None if self.im is None else op(self.im, other.im)
        return SymbolicMatrix(op(self.re, other.re), im)

    def __add__(self, other: SymbolicMatrix) -> SymbolicMatrix:
        return self._zip(other, lambda a, b: a + b)

    def __sub__(self, other: SymbolicMatrix) -> SymbolicMatrix:
        return self._zip(other, lambda a, b: a - b)

    def __neg__(self) -> SymbolicMatrix:
        return SymbolicMatrix(-self.re, None if self.im is None else -self.im)

    def __mul__(self, c: Any) -> SymbolicMatrix:
        return SymbolicMatrix(c * self.re, None if self.im is None else c * self.im)

    __rmul__ = __mul__

    def __matmul__(self, other: SymbolicMatrix) -> SymbolicMatrix:
        a, b, c, d = self.re, self.im, other.re, other.im
        if b is None:
            return SymbolicMatrix(ca.mtimes(a, c))
        # (a + ib)(c + id) = (ac - bd) + i(ad + bc): four products, no cancellation trick
        return SymbolicMatrix(ca.mtimes(a, c) - ca.mtimes(b, d), ca.mtimes(a, d) + ca.mtimes(b, c))

    def dagger(self) -> SymbolicMatrix:
        return SymbolicMatrix(self.re.T, None if self.im is None else -self.im.T)

    def stacked(self) -> Any:
        """The column :math:`[\\mathrm{vec\\,Re};\\ \\mathrm{vec\\,Im}]` (column-major)."""
        return ca.vec(self.re) if self.im is None else ca.vertcat(ca.vec(self.re),
                                                                  ca.vec(self.im))


def basis_columns(rep: Any) -> sparse.csc_matrix:
    r"""The sparse :math:`T` of the module docstring: column :math:`k` is :math:`x(E_k)`.

    Shape ``(N^2, dim)`` for a real family, ``(2 N^2, dim)`` for a complex one; built from
    ``rep.to_matrix`` a chunk of basis elements at a time.
    """
    n, dim = int(rep.n), int(rep.dim)
    complex_ = rep.dtype is np.complex128
    rows, cols, vals = [], [], []
    for start in range(0, dim, _CHUNK):
        stop = min(start + _CHUNK, dim)
        unit = np.zeros((stop - start, dim))
        unit[np.arange(stop - start), np.arange(start, stop)] = 1.0
        mats = np.asarray(rep.to_matrix(unit))
        flat = np.swapaxes(mats, -1, -2).reshape(stop - start, n * n)  # column-major
        parts = np.concatenate([flat.real, flat.imag], axis=1) if complex_ else flat.real
        k, r = np.nonzero(parts)
        rows.append(r)
        cols.append(k + start)
        vals.append(parts[k, r])
    size = (2 if complex_ else 1) * n * n
    return sparse.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(size, dim))


def _dm(m: Any) -> ca.DM:
    """A scipy sparse matrix as a sparse CasADi DM (structural nonzeros only)."""
    m = sparse.csc_matrix(m)
    m.eliminate_zeros()
    m.sort_indices()
    sp = ca.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist())
    return ca.DM(sp, m.data.tolist())


def _cometric_diagonal(metric: MetricOperator, rep: Any) -> tuple[np.ndarray | None, np.ndarray]:
    """``(d, g)``: the cometric's diagonal ``d`` if it is diagonal (else None) and ``g`` itself
    (empty for a basis weight: its diagonal :math:`w_k g_k` is known without forming the
    ``dim^2`` matrix, so su(N) beyond ``COMETRIC_BUDGET`` keeps it)."""
    gram = np.asarray(rep.gram, dtype=float)
    if isinstance(metric, BasisWeight):
        return metric.weights * gram, np.zeros((0, 0))
    g = np.asarray(metric.cometric(rep), dtype=float)
    off = g - np.diag(np.diag(g))
    return (np.diag(g).copy() if not np.any(off) else None), g


@final
@dataclass(frozen=True, eq=False)
class GraphOperations(LieOperations):
    r"""The matrix primitives over :class:`SymbolicMatrix` (see the module docstring).

    Parameters
    ----------
    representation : MatrixRepresentation
        Of a skew-Hermitian family (:data:`SKEW_HERMITIAN_FAMILIES`).
    metric : MetricOperator
        Constant; its cometric :math:`g^{ij}` is formed (``dim`` applications) unless it is
        the trace form or a basis weight.
    sign : int
        The Lie–Poisson sign.
    """

    representation: Any
    metric: MetricOperator
    sign: int = -1
    _basis: ca.DM = field(init=False, repr=False)
    _gram: np.ndarray = field(init=False, repr=False)
    _maps: tuple[Any, Any] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        rep = self.representation
        if getattr(rep, "family", None) not in SKEW_HERMITIAN_FAMILIES:
            raise ValueError(f"the operator graph needs a skew-Hermitian matrix family "
                             f"({', '.join(SKEW_HERMITIAN_FAMILIES)}), got "
                             f"{getattr(rep, 'family', type(rep).__name__)!r}")
        if self.sign not in (1, -1):
            raise ValueError(f"the Lie–Poisson sign must be +1 or -1, got {self.sign!r}")
        if not isinstance(self.metric, MetricOperator):
            raise TypeError(f"metric must be a MetricOperator, got {type(self.metric).__name__}")
        self.metric.check(rep)
        t = basis_columns(rep)
        gram = np.asarray(rep.gram, dtype=float)
        object.__setattr__(self, "_basis", _dm(t))
        object.__setattr__(self, "_gram", gram)
        object.__setattr__(self, "_maps", self._metric_maps(t, gram))

    def _metric_maps(self, t: sparse.csc_matrix, gram: np.ndarray) -> tuple[Any, Any]:
        """``(sharp, flat)``: each None (the identity), a sparse DM, or ``(T, G, T^T)``."""
        if isinstance(self.metric, TraceForm):
            return None, None
        d, g = _cometric_diagonal(self.metric, self.representation)
        if d is not None:
            sharp = t @ sparse.diags(d / gram**2) @ t.T
            flat = t @ sparse.diags(1.0 / d) @ t.T
            return _dm(sharp), _dm(flat)
        tt, tdm = _dm(t.T), _dm(t)
        scaled = g / np.outer(gram, gram)
        return (tdm, ca.DM(scaled), tt), (tdm, ca.DM(np.linalg.inv(g)), tt)

    # -- conversions ---------------------------------------------------------------------
    @property
    def dim(self) -> int:
        return int(self.representation.dim)

    @property
    def complex(self) -> bool:
        """Whether matrices carry an imaginary part (su, u)."""
        return bool(self.representation.dtype is np.complex128)

    def matrix(self, x: Any) -> SymbolicMatrix:
        """The matrix of a stacked column ``x`` (inverse of :meth:`SymbolicMatrix.stacked`)."""
        n = int(self.representation.n)
        if not self.complex:
            return SymbolicMatrix(ca.reshape(x, n, n))
        return SymbolicMatrix(ca.reshape(x[:n * n], n, n), ca.reshape(x[n * n:], n, n))

    def _apply(self, linear: Any, a: SymbolicMatrix) -> SymbolicMatrix:
        if linear is None:
            return a
        x = a.stacked()
        if isinstance(linear, tuple):
            t, g, tt = linear
            return self.matrix(ca.mtimes(t, ca.mtimes(g, ca.mtimes(tt, x))))
        return self.matrix(ca.mtimes(linear, x))

    def element(self, coords: Any) -> Any:
        return self.matrix(ca.mtimes(self._basis, coords))

    def dual(self, z: Any) -> Any:
        return self.element(z / ca.DM(self._gram))

    def dual_coordinates(self, mu: Any) -> Any:
        return ca.mtimes(self._basis.T, mu.stacked())

    def coordinates(self, a: Any) -> Any:
        return self.dual_coordinates(a) / ca.DM(self._gram)

    # -- the primitives --------------------------------------------------------------------
    def bracket(self, a: Any, b: Any) -> Any:
        p = a @ b
        return p - p.dagger()

    def coad(self, b: Any, mu: Any) -> Any:
        p = b @ mu
        return p.dagger() - p

    def sharp(self, a: Any) -> Any:
        return self._apply(self._maps[0], a)

    def flat(self, mu: Any) -> Any:
        return self._apply(self._maps[1], mu)

    def pair(self, mu: Any, a: Any) -> Any:
        return ca.dot(mu.stacked(), a.stacked())

    # -- numeric facts (delegated to the numeric matrix backend) ---------------------------
    def _numeric(self) -> MatrixOperations:
        return MatrixOperations(self.representation, self.metric, self.sign)

    def cometric(self) -> np.ndarray:
        return self._numeric().cometric()

    def metric_is_positive(self) -> bool | None:
        return self.metric.is_positive(self.representation)

    def metric_is_bi_invariant(self) -> bool:
        return self._numeric().metric_is_bi_invariant()

    def bi_invariance_reason(self) -> str:
        return self._numeric().bi_invariance_reason()

    # -- derived matrices -------------------------------------------------------------------
    def power_traces(self, m: SymbolicMatrix, orders: tuple[int, ...]) -> list[Any]:
        r""":math:`c_k = \mathrm{tr}\,W^k`, :math:`W = -iM` (Hermitian, so :math:`c_k` is real),
        for each ``k`` of ``orders`` (integers >= 1, even for a real family), as MX scalars.

        :math:`W = \mathrm{Im}\,M - i\,\mathrm{Re}\,M`; for a real family
        :math:`W^k = (-i)^kM^k`, so :math:`c_k = (-1)^{k/2}\,\mathrm{tr}\,M^k` (k even).
        """
        w = m if m.im is None else SymbolicMatrix(m.im, -m.re)
        by_order, power, done = {}, w, 1
        for k in sorted(set(orders)):
            while done < k:
                power, done = power @ w, done + 1
            sign = (-1) ** (k // 2) if m.im is None else 1
            by_order[k] = sign * ca.trace(power.re)
        return [by_order[k] for k in orders]
