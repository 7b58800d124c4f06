r"""The exact tensor backends: where the connection's formulas are evaluated.

Every exact tensor formula of rpgeom (Γ by the Koszul formula, the curvature endomorphism,
its lowering, :math:`DR`, the torsion, metric-compatibility and Bianchi residuals) is written
once, in :mod:`rpgeom.geometry.tensor_formulas`, against the small interface of
:class:`TensorBackend`: index contraction written as an ``einsum`` specification, the
anchor derivative :math:`t \mapsto J^{ib}\partial_b t`, the derivative of the Poisson tensor,
the metric and its inverse, scaling by a rational, and conversion of results to sympy.

Two backends implement it, and :func:`select_backend` chooses between them by one predicate
(:func:`sparse_applies`):

* :class:`SparseBackend`: a Lie–Poisson structure with rational structure constants and a
  constant rational metric. Every tensor of the connection is then constant, so the anchor
  derivative vanishes, :math:`\partial_a J^{ij} = c^{ij}_a`, and tensors are exact sparse
  integer arrays (:class:`~rpgeom.core.sparse_rational.SparseRational`).
* :class:`SymbolicBackend`: anything else. Dense object arrays whose entries live in the
  rational function field :math:`\mathbb{Q}(z, \text{parameters})` when every input is a
  rational function, or are sympy expressions brought to a canonical form otherwise.

Sparse tensors are integer numerators over one common denominator: int64 arrays and int64
:mod:`scipy.sparse` products while a bound of the result fits, arbitrary-precision Python
ints and the multi-modular product (:mod:`rpgeom.core.multimodular`) beyond, so rational
data stays on this backend whatever the size of its entries (:mod:`rpgeom.core.integer_coo`);
sympy objects are made only by :meth:`TensorBackend.components` and
:meth:`TensorBackend.view`, never in the arithmetic (:meth:`TensorBackend.arrays` gives the
exact integers). Only flat index ranges that int64 cannot hold raise :class:`OverflowError`
(the connection then redoes the work in the symbolic backend, in one place:
:meth:`rpgeom.geometry.connection.ContravariantConnection.exact`); the cost of the work is
bounded first by ``max_exact_work`` (:mod:`rpgeom.geometry.exact_cost`).
"""

from __future__ import annotations

import weakref
from abc import ABC, abstractmethod
from collections.abc import Mapping
from fractions import Fraction
from typing import Any, final

import numpy as np
import sympy

from rpgeom.core.exact import is_rational
from rpgeom.core.sparse_rational import ExactArrays, RationalView, SparseRational
from rpgeom.core.tensor_ops import einsum, nonzero_dict, scalars_for
from rpgeom.geometry.metric import Metric
from rpgeom.geometry.poisson import LiePoisson, PoissonStructure

__all__ = ["TensorBackend", "SparseBackend", "SymbolicBackend", "sparse_applies",
           "select_backend"]


def _parse(spec: str) -> tuple[list[str], str]:
    inputs, _, out = spec.replace(" ", "").partition("->")
    return inputs.split(","), out


def _permutation(src: str, out: str) -> tuple[int, ...]:
    """Axes of ``src`` in the order of ``out`` (``numpy.transpose`` convention)."""
    if sorted(src) != sorted(out) or len(set(src)) != len(src):
        raise ValueError(f"{src}->{out} is not a permutation of distinct indices")
    return tuple(src.index(c) for c in out)


class TensorBackend(ABC):
    """Exact tensor arithmetic for the formulas of one connection.

    Tensors are opaque to the formulas; they combine with ``+``, ``-`` and the methods
    below. Index convention of every derivative: the derivative index comes first.
    """

    #: Whether tensors are exact sparse integer arrays (constant tensors only).
    sparse: bool
    dim: int

    @abstractmethod
    def einsum(self, spec: str, *ops: Any) -> Any:
        """Contraction of one or two tensors, e.g. ``"ia,ajm->ijm"`` or ``"mij->ijm"``."""

    @abstractmethod
    def anchor_derivative(self, t: Any) -> Any:
        r"""``A[i, ...] = J^{ib} \partial_b t[...]`` (zero for constant tensors)."""

    @abstractmethod
    def poisson_derivative(self) -> Any:
        r"""``dJ[a, i, j]`` :math:`= \partial_a J^{ij}`."""

    @abstractmethod
    def metric(self) -> Any:
        """:math:`g^{ij}`."""

    @abstractmethod
    def inverse_metric(self) -> Any:
        """:math:`g_{ij}`."""

    @abstractmethod
    def scale(self, t: Any, factor: Fraction) -> Any:
        """``factor * t`` (exact)."""

    @abstractmethod
    def from_array(self, a: np.ndarray) -> Any:
        """A tensor from a dense object array of sympy expressions."""

    @abstractmethod
    def components(self, t: Any) -> dict[tuple[int, ...], Any]:
        """``{index: sympy expression}`` of the nonzero entries."""

    def arrays(self, t: Any) -> ExactArrays:
        """The nonzero entries as exact integer arrays (no sympy objects on the sparse backend).

        Raises
        ------
        ValueError
            If an entry is not a rational number (a symbolic backend's field entries).
        OverflowError
            If the flat index range of the tensor does not fit int64 (never for the values:
            numerators beyond int64 are Python ints).
        """
        comps = self.components(t)
        rank = np.ndim(t)
        if not all(is_rational(v) for v in comps.values()):
            raise ValueError("the entries are not rational numbers")
        s = SparseRational.from_dict(comps, (self.dim,) * rank)
        return s.coo()

    def view(self, t: Any) -> Mapping[tuple[int, ...], Any]:
        """``{index: sympy expression}`` of the nonzero entries, built lazily where it can be."""
        return self.components(t)

    def to_array(self, t: Any, shape: tuple[int, ...]) -> np.ndarray:
        """Dense object array of sympy expressions (zeros as ``Integer(0)``)."""
        out = np.full(shape, sympy.Integer(0), dtype=object)
        for idx, v in self.components(t).items():
            out[idx] = v
        return out


@final
class SparseBackend(TensorBackend):
    """Constant exact tensors (Lie–Poisson, constant rational metric) as sparse integer arrays.

    Parameters
    ----------
    poisson : LiePoisson
        With rational structure constants; :math:`J^{ij} = c^{ij}_k z^k`.
    metric : Metric
        Constant with rational entries.
    """

    sparse = True

    def __init__(self, poisson: LiePoisson, metric: Metric | None) -> None:
        n = self.dim = poisson.dim
        self._recent: list[tuple[Any, SparseRational]] = []
        self._operands: list[SparseRational] = []
        self._dj = _poisson_derivative(poisson)
        self._metric = self._inverse = None
        if metric is not None:
            self._metric = SparseRational.from_dict(metric.nonzero_entries(), (n, n))
            self._inverse = SparseRational.from_dict(metric.inverse_nonzero_entries(), (n, n))

    def einsum(self, spec: str, *ops: SparseRational) -> SparseRational:
        inputs, out = _parse(spec)
        if len(ops) == 1:
            _permutation(inputs[0], out)  # validates the specification
            # reindex sends axis m of the operand to axis order[m] of the result
            return ops[0].reindex(tuple(out.index(c) for c in inputs[0]))
        (sa, sb), (a, b) = inputs, ops
        summed = [c for c in sa if c in sb and c not in out]
        t = self._tensordot(a, b, tuple(sa.index(c) for c in summed),
                            tuple(sb.index(c) for c in summed))
        free = [c for c in sa if c not in summed] + [c for c in sb if c not in summed]
        return t.reindex(tuple(out.index(c) for c in free))

    def _tensordot(self, a: SparseRational, b: SparseRational, ax_a: tuple[int, ...],
                   ax_b: tuple[int, ...]) -> SparseRational:
        r"""``a.tensordot(b, ...)``, reused when a formula contracts the same pair twice.

        :math:`\Gamma^{jk}_a\Gamma^{ia}_l` and :math:`\Gamma^{ik}_a\Gamma^{ja}_l` in the
        curvature are one product with relabelled free indices; the product is kept
        (with its operands, so that their ids stay valid) for the next few contractions.
        """
        key = (id(a), id(b), ax_a, ax_b)
        for k, t in self._recent:
            if k == key:
                return t
        t = a.tensordot(b, ax_a, ax_b)
        self._recent = [(key, t), *self._recent[:1]]
        self._operands = [a, b, *self._operands[:2]]
        return t

    def anchor_derivative(self, t: SparseRational) -> SparseRational:
        return SparseRational.empty((self.dim,) + t.shape)

    def poisson_derivative(self) -> SparseRational:
        return self._dj

    def metric(self) -> SparseRational:
        return _require(self._metric)

    def inverse_metric(self) -> SparseRational:
        return _require(self._inverse)

    def scale(self, t: SparseRational, factor: Fraction) -> SparseRational:
        return t.scaled(factor)

    def from_array(self, a: np.ndarray) -> SparseRational:
        return SparseRational.from_dict(nonzero_dict(a), a.shape)

    def components(self, t: SparseRational) -> dict[tuple[int, ...], Any]:
        return t.to_dict()

    def arrays(self, t: SparseRational) -> ExactArrays:
        return t.coo()

    def view(self, t: SparseRational) -> RationalView:
        return t.view()


@final
class SymbolicBackend(TensorBackend):
    """Dense exact tensors over rational functions (or canonical sympy expressions).

    Parameters
    ----------
    poisson : PoissonStructure
    metric : Metric or None
    """

    sparse = False

    def __init__(self, poisson: PoissonStructure, metric: Metric | None) -> None:
        self.dim = poisson.dim
        mats = [poisson.matrix()] + ([metric.matrix()] if metric is not None else [])
        self.scalars = sc = scalars_for(poisson.coords, *mats)
        self._j = sc.array(poisson.matrix())
        self._dj = sc.derivative(self._j)
        self._metric = self._inverse = None
        if metric is not None:
            self._metric = sc.array(metric.matrix())
            self._inverse = sc.array(metric.inverse())

    def einsum(self, spec: str, *ops: np.ndarray) -> np.ndarray:
        if len(ops) == 1:
            inputs, out = _parse(spec)
            return ops[0].transpose(_permutation(inputs[0], out))
        return self.scalars.canonical(einsum(spec, *ops))

    def anchor_derivative(self, t: np.ndarray) -> np.ndarray:
        letters = "cdefghklmnopqrstuvwxyz"[:t.ndim]
        d = self.scalars.derivative(t)
        return self.scalars.canonical(einsum(f"ib,b{letters}->i{letters}", self._j, d))

    def poisson_derivative(self) -> np.ndarray:
        return self._dj

    def metric(self) -> np.ndarray:
        return _require(self._metric)

    def inverse_metric(self) -> np.ndarray:
        return _require(self._inverse)

    def scale(self, t: np.ndarray, factor: Fraction) -> np.ndarray:
        f = self.scalars.array([sympy.Rational(factor.numerator, factor.denominator)])[0]
        return self.scalars.canonical(t * f)

    def from_array(self, a: np.ndarray) -> np.ndarray:
        return self.scalars.array(a)

    def components(self, t: np.ndarray) -> dict[tuple[int, ...], Any]:
        return nonzero_dict(self.scalars.to_expr(self.scalars.canonical(t)))


#: dJ of each LiePoisson in use (immutable, identity-hashed): connections built again on
#: the same structure skip converting its sympy structure constants.
_DJ: weakref.WeakKeyDictionary[LiePoisson, SparseRational] = weakref.WeakKeyDictionary()


def _poisson_derivative(poisson: LiePoisson) -> SparseRational:
    """``dJ[a, i, j]`` :math:`= c^{ij}_a` as a sparse rational tensor (cached per structure)."""
    dj = _DJ.get(poisson)
    if dj is None:
        n = poisson.dim
        c = SparseRational.from_dict(poisson.coefficients(), (n, n, n))  # c[i, j, a]
        dj = _DJ[poisson] = c.reindex((1, 2, 0))
    return dj


def _require(m: Any) -> Any:
    if m is None:
        raise ValueError("this connection has no metric")
    return m


def sparse_applies(poisson: PoissonStructure, metric: Metric | None) -> bool:
    """The one predicate: Lie–Poisson with rational constants and a constant rational metric."""
    if not isinstance(poisson, LiePoisson):
        return False
    if poisson not in _DJ and not poisson.algebra.exact_rational():  # _DJ: known rational
        return False
    return metric is None or all(is_rational(v) for v in metric.nonzero_entries().values())


def select_backend(poisson: PoissonStructure, metric: Metric | None, *,
                   sparse: bool = True) -> TensorBackend:
    """The exact backend for ``poisson`` and ``metric``; ``sparse=False`` forces the symbolic one.

    Falls back to the symbolic backend only if the flat index range overflows int64 (the
    numbers themselves never do).
    """
    if sparse and sparse_applies(poisson, metric):
        try:
            return SparseBackend(poisson, metric)  # type: ignore[arg-type]
        except OverflowError:
            pass
    return SymbolicBackend(poisson, metric)
