r"""Sparse exact rational tensors on integer arrays: the engine of the fast paths.

A tensor is stored as integer numerators on COO coordinates over one common
positive denominator, so contractions are sparse integer matrix products
(:mod:`scipy.sparse`) and stay exact. Every product is guarded: if an integer
result could exceed :math:`2^{62}` an :class:`OverflowError` is raised (callers fall
back to the symbolic path) — never a silently wrapped value.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, TypeVar, final

import numpy as np
import scipy.sparse as sp
import sympy

__all__ = ["SparseRational"]

_LIMIT = 2**62

#: Any tuple-of-int index type (``Mapping`` is invariant in its key type).
_Index = TypeVar("_Index", bound=tuple[int, ...])


def _encode(coords: np.ndarray, shape: Sequence[int]) -> np.ndarray:
    if coords.shape[1] == 0:
        return np.zeros(coords.shape[0], dtype=np.int64)
    return np.ravel_multi_index(tuple(coords.T), tuple(shape)).astype(np.int64)


def _decode(flat: np.ndarray, shape: Sequence[int]) -> np.ndarray:
    if len(shape) == 0:
        return np.zeros((flat.shape[0], 0), dtype=np.int64)
    return np.stack(np.unravel_index(flat, tuple(shape)), axis=1).astype(np.int64)


@final
@dataclass(frozen=True, eq=False)
class SparseRational:
    """Exact sparse tensor ``values / denominator`` at ``coords`` (rows of indices)."""

    shape: tuple[int, ...]
    coords: np.ndarray
    values: np.ndarray
    denominator: int = 1

    # -- construction ----------------------------------------------------------------
    @staticmethod
    def from_dict(data: Mapping[_Index, Any], shape: Sequence[int]) -> SparseRational:
        """From ``{index: rational}`` (ints, Fractions or sympy Rationals)."""
        fr = {k: Fraction(int(sympy.Rational(v).p), int(sympy.Rational(v).q))
              if not isinstance(v, (int, Fraction)) else Fraction(v) for k, v in data.items()}
        fr = {k: v for k, v in fr.items() if v != 0}
        den = math.lcm(*[v.denominator for v in fr.values()]) if fr else 1
        nums = [v.numerator * (den // v.denominator) for v in fr.values()]
        if any(abs(x) >= _LIMIT for x in nums):
            raise OverflowError("rational entries too large for the integer fast path")
        coords = np.array(list(fr.keys()), dtype=np.int64).reshape(len(fr), len(shape))
        return SparseRational(tuple(shape), coords, np.array(nums, dtype=np.int64), den)._reduced()

    def _reduced(self) -> SparseRational:
        """Sum duplicates, drop zeros, divide out the common gcd."""
        if self.values.size == 0:
            return SparseRational(self.shape, self.coords.reshape(0, len(self.shape)),
                                  self.values, 1)
        flat = _encode(self.coords, self.shape)
        uniq, inv = np.unique(flat, return_inverse=True)
        summed = np.zeros(uniq.shape[0], dtype=np.int64)
        np.add.at(summed, inv, self.values)
        keep = summed != 0
        uniq, summed = uniq[keep], summed[keep]
        den = self.denominator
        if summed.size:
            g = math.gcd(int(np.gcd.reduce(np.abs(summed))), den)
            if g > 1:
                summed //= g
                den //= g
        else:
            den = 1
        return SparseRational(self.shape, _decode(uniq, self.shape), summed, den)

    # -- views -----------------------------------------------------------------------
    @property
    def nnz(self) -> int:
        return int(self.values.size)

    def to_dict(self) -> dict[tuple[int, ...], sympy.Rational]:
        """``{index: sympy.Rational}`` of the nonzero entries.

        One Rational per distinct value, the index tuples built column-wise (building the
        dict, not the arithmetic, is the cost of a large tensor's components).
        """
        n, rank = self.coords.shape
        keys: Any = zip(*(c.tolist() for c in self.coords.T), strict=True) if rank else [()] * n
        distinct, which = np.unique(self.values, return_inverse=True)
        rationals = [sympy.Rational(v, self.denominator) for v in distinct.tolist()]
        return dict(zip(keys, map(rationals.__getitem__, which.reshape(-1).tolist()),
                        strict=True))

    def max_abs(self) -> int:
        return int(np.abs(self.values).max()) if self.values.size else 0

    # -- algebra ---------------------------------------------------------------------
    def reindex(self, order: Sequence[int]) -> SparseRational:
        """``result[x_0, x_1, ...] = self[x_{order[0]}, x_{order[1]}, ...]``."""
        coords = np.empty_like(self.coords)
        coords[:, list(order)] = self.coords
        shape = [0] * len(self.shape)
        for m, o in enumerate(order):
            shape[o] = self.shape[m]
        return SparseRational(tuple(shape), coords, self.values, self.denominator)

    def scaled(self, factor: Fraction | int) -> SparseRational:
        f = Fraction(factor)
        vals = self.values.astype(object) * f.numerator
        if vals.size and max(abs(int(x)) for x in vals) >= _LIMIT:
            raise OverflowError("scaling overflows the integer fast path")
        return SparseRational(self.shape, self.coords, vals.astype(np.int64),
                              self.denominator * f.denominator)._reduced()

    def _with_denominator(self, den: int) -> np.ndarray:
        mult = den // self.denominator
        if self.values.size and self.max_abs() * mult >= _LIMIT:
            raise OverflowError("common denominator overflows the integer fast path")
        return self.values * mult

    def __add__(self, other: SparseRational) -> SparseRational:
        if self.shape != other.shape:
            raise ValueError(f"shape mismatch {self.shape} vs {other.shape}")
        den = math.lcm(self.denominator, other.denominator)
        a, b = self._with_denominator(den), other._with_denominator(den)
        if a.size and b.size and max(self.max_abs(), other.max_abs()) * (den // min(
                self.denominator, other.denominator)) * 2 >= _LIMIT:
            raise OverflowError("sum overflows the integer fast path")
        return SparseRational(self.shape, np.concatenate([self.coords, other.coords]),
                              np.concatenate([a, b]), den)._reduced()

    def __neg__(self) -> SparseRational:
        return SparseRational(self.shape, self.coords, -self.values, self.denominator)

    def __sub__(self, other: SparseRational) -> SparseRational:
        return self + (-other)

    def tensordot(self, other: SparseRational, axes_self: Sequence[int],
                  axes_other: Sequence[int]) -> SparseRational:
        """Contract ``axes_self`` of ``self`` with ``axes_other`` of ``other``.

        The result's axes are the free axes of ``self`` then those of ``other``
        (as :func:`numpy.tensordot`).
        """
        fa = [m for m in range(len(self.shape)) if m not in axes_self]
        fb = [m for m in range(len(other.shape)) if m not in axes_other]
        ca = [self.shape[m] for m in axes_self]
        if ca != [other.shape[m] for m in axes_other]:
            raise ValueError("contracted dimensions differ")
        sa = [self.shape[m] for m in fa]
        sb = [other.shape[m] for m in fb]
        if self.nnz == 0 or other.nnz == 0:
            return SparseRational(tuple(sa + sb), np.zeros((0, len(sa) + len(sb)), np.int64),
                                  np.zeros(0, np.int64), 1)
        # only the rows, inner indices and columns that occur (a dense index range of
        # prod(free dims) would cost O(dim^k) per product, whatever the sparsity)
        rows, row_of = np.unique(_encode(self.coords[:, fa], sa), return_inverse=True)
        cols, col_of = np.unique(_encode(other.coords[:, fb], sb), return_inverse=True)
        inner, inner_of = np.unique(np.concatenate([
            _encode(self.coords[:, list(axes_self)], ca),
            _encode(other.coords[:, list(axes_other)], ca)]), return_inverse=True)
        inner_of = inner_of.reshape(-1)
        a = sp.csr_matrix((self.values, (row_of.reshape(-1), inner_of[:self.nnz])),
                          shape=(rows.size, inner.size))
        b = sp.csr_matrix((other.values, (inner_of[self.nnz:], col_of.reshape(-1))),
                          shape=(inner.size, cols.size))
        # bound on any entry of a @ b: (max terms in a row of a) * max|a| * max|b|
        row_nnz = int(np.diff(a.indptr).max())
        if row_nnz * self.max_abs() * other.max_abs() >= _LIMIT:
            raise OverflowError("contraction overflows the integer fast path")
        c = (a @ b).tocoo()
        coords = np.concatenate([_decode(rows[c.row], sa), _decode(cols[c.col], sb)], axis=1)
        return SparseRational(tuple(sa + sb), coords, c.data.astype(np.int64),
                              self.denominator * other.denominator)._reduced()
