r"""Sparse exact rational tensors on integer arrays: the engine of the fast paths.

A tensor :math:`T` of shape :math:`(n_0, \dots, n_{r-1})` is stored as integer numerators
:math:`N_p` at flat (row-major) keys :math:`p = \sum_m x_m s_m` over one common positive
denominator :math:`D`: :math:`T[x] = N_{p(x)} / D`. The rational scale factor
:math:`1/D` is pulled out of every operation, so

* a sum is a concatenation of keys and numerators over :math:`\operatorname{lcm}` of the
  denominators (duplicates are summed lazily, once, when a result is needed),
* a contraction is an integer sparse matrix product (:mod:`scipy.sparse` on int64) whose
  denominator is the product of the two,
* a permutation of axes is integer arithmetic on the keys (no sort).

Every product and sum is bounded *before* it is formed: while the bound of the result's
magnitude is below :math:`2^{62}` the numerators are int64 arrays; above it they are
arbitrary-precision Python ints (``object`` arrays, contractions by the multi-modular
product of :mod:`rpgeom.core.multimodular`) — never a silently wrapped value, and never a
detour through sympy arithmetic, whatever the size of the entries. A reduced result whose
numerators fit int64 again is narrowed back to int64. sympy objects are built only by
:meth:`SparseRational.to_dict` and, lazily, by :class:`RationalView`;
:meth:`SparseRational.coo` gives the exact integers.
"""

from __future__ import annotations

import gc
import math
from collections.abc import ItemsView, Mapping, Sequence, ValuesView
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property
from typing import Any, NamedTuple, TypeVar, final

import numpy as np
import sympy

from rpgeom.core.integer_coo import (
    coalesce,
    combine,
    contract,
    digits,
    fits,
    flat_size,
    narrowed,
    rationals,
    strides,
    widened,
)

__all__ = ["SparseRational", "ExactArrays", "RationalView"]

#: Any tuple-of-int index type (``Mapping`` is invariant in its key type).
_Index = TypeVar("_Index", bound=tuple[int, ...])


def _ratio(v: Any) -> tuple[int, int]:
    """``(numerator, denominator)`` of an int, Fraction or sympy Rational (raises otherwise)."""
    if isinstance(v, int):
        return v, 1
    if isinstance(v, Fraction):
        return v.numerator, v.denominator
    if not isinstance(v, sympy.Rational):
        v = sympy.Rational(v)  # raises for non-rational entries
    return int(v.p), int(v.q)


class ExactArrays(NamedTuple):
    """The nonzero entries of an exact tensor as arrays: ``indices[p]`` holds
    ``numerators[p] / denominator`` (the common denominator is positive)."""

    indices: np.ndarray  # (nnz, rank) int64
    numerators: np.ndarray  # (nnz,) int64, or Python ints (object) beyond int64
    denominator: int

    def floats(self) -> np.ndarray:
        """The values as float64 (``numerators / denominator``, correctly rounded)."""
        if self.numerators.dtype != object and self.denominator < 2**53:
            return self.numerators / self.denominator
        # Python's int / int rounds correctly at any size (float(n) could overflow)
        return np.array([n / self.denominator for n in self.numerators.tolist()], dtype=float)


@final
@dataclass(frozen=True, eq=False)
class SparseRational:
    """Exact sparse tensor ``numerators / denominator`` at flat keys.

    Parameters
    ----------
    shape : tuple of int
    raw_keys : ndarray of int64, shape (m,)
        Flat row-major indices; may repeat (repeats are summed) unless ``unique``.
    raw_values : ndarray, shape (m,)
        Integer numerators: int64, or Python ints (``object``) when ``bound`` is not below
        :data:`~rpgeom.core.integer_coo.LIMIT`.
    denominator : int
        Common positive denominator :math:`D`.
    bound : int
        Upper bound of :math:`|N|` after repeats are summed (the overflow guard's input).
    unique : bool
        Whether the keys are distinct and the values nonzero.
    """

    shape: tuple[int, ...]
    raw_keys: np.ndarray
    raw_values: np.ndarray
    denominator: int = 1
    bound: int = 0
    unique: bool = False

    # -- construction ----------------------------------------------------------------
    @staticmethod
    def from_coords(shape: Sequence[int], coords: np.ndarray, values: np.ndarray,
                    denominator: int = 1) -> SparseRational:
        """From index rows ``coords`` (shape (m, rank)) and int64 numerators (repeats summed)."""
        shape = tuple(shape)
        flat_size(shape)
        coords = np.asarray(coords, dtype=np.int64).reshape(-1, len(shape))
        vals = np.asarray(values)
        vals = vals if vals.dtype == object else vals.astype(np.int64)
        keys = combine(list(coords.T), shape, coords.shape[0])
        bound = int(np.abs(vals).sum()) if vals.size else 0
        vals = widened(vals) if not fits(bound) else narrowed(vals, bound)
        return SparseRational(shape, keys, vals, int(denominator), bound)

    @staticmethod
    def empty(shape: Sequence[int]) -> SparseRational:
        """The zero tensor of ``shape``."""
        z = np.zeros(0, dtype=np.int64)
        return SparseRational(tuple(shape), z, z, 1, 0, True)

    @staticmethod
    def from_dict(data: Mapping[_Index, Any], shape: Sequence[int]) -> SparseRational:
        """From ``{index: rational}`` (ints, Fractions or sympy Rationals)."""
        pq = [(k, _ratio(v)) for k, v in data.items()]
        fr = [(k, p, q) for k, (p, q) in pq if p != 0]
        den = math.lcm(*[q for _, _, q in fr]) if fr else 1
        nums = [p * (den // q) for _, p, q in fr]
        big = not fits(max(map(abs, nums), default=0))
        coords = np.array([k for k, _, _ in fr], dtype=np.int64).reshape(len(fr), len(shape))
        values = np.array(nums, dtype=object if big else np.int64)
        return SparseRational.from_coords(shape, coords, values, den).reduced

    @cached_property
    def reduced(self) -> SparseRational:
        """Repeats summed, zeros dropped, keys sorted, the common gcd divided out."""
        if self.unique and self.sorted:
            keys, vals = self.raw_keys, self.raw_values
        else:
            keys, vals = coalesce(self.raw_keys, self.raw_values, self.unique)
        den = self.denominator
        if vals.size:
            g = math.gcd(int(np.gcd.reduce(vals)), den)
            if g > 1:
                vals, den = vals // g, den // g
        else:
            den = 1
        bound = int(np.abs(vals).max()) if vals.size else 0
        out = SparseRational(self.shape, keys, narrowed(vals, bound), den, bound, True)
        out.__dict__["sorted"] = True  # the cached property, known without a pass
        return out

    @cached_property
    def sorted(self) -> bool:
        k = self.raw_keys
        return bool(k.size < 2 or (k[1:] > k[:-1]).all())

    # -- views -----------------------------------------------------------------------
    @property
    def keys(self) -> np.ndarray:
        """Sorted flat row-major keys of the nonzero entries."""
        return self.reduced.raw_keys

    @property
    def values(self) -> np.ndarray:
        """Integer numerators of the nonzero entries (int64, or Python ints beyond it), in
        the order of :attr:`keys`."""
        return self.reduced.raw_values

    @property
    def coords(self) -> np.ndarray:
        """Index rows ``(nnz, rank)`` of the nonzero entries, in the order of :attr:`keys`."""
        r = self.reduced
        if not self.shape:
            return np.zeros((r.raw_keys.size, 0), dtype=np.int64)
        return np.stack(digits(r.raw_keys, self.shape), axis=1)

    @property
    def nnz(self) -> int:
        return int((self if self.unique else self.reduced).raw_values.size)

    def coo(self) -> ExactArrays:
        """``(indices, numerators, denominator)``: entry ``indices[p]`` is ``numerators[p] / den``.

        Exact and sympy-free; ``indices`` is ``(nnz, rank)`` int64 in sorted row-major order.
        """
        r = self.reduced
        return ExactArrays(self.coords, r.raw_values, r.denominator)

    def view(self) -> RationalView:
        """A read-only ``{index: sympy.Rational}`` mapping that builds nothing up front."""
        return RationalView(self.reduced)

    def to_dict(self) -> dict[tuple[int, ...], sympy.Rational]:
        """``{index: sympy.Rational}`` of the nonzero entries, in sorted index order.

        The only place sympy objects are built: one Rational per distinct value, the
        index tuples built column-wise. Creating the Python tuples and the dict, not the
        arithmetic, is the cost of a large tensor's components (use :meth:`coo` when
        sympy objects are not needed).
        """
        r = self.reduced
        columns = [c.tolist() for c in digits(r.raw_keys, self.shape)]  # no (nnz, rank) array
        keys: Any = zip(*columns, strict=True) if columns else [()] * r.nnz
        values = rationals(r.raw_values, r.denominator)
        # the collector would traverse the growing container many times over while the
        # tuples are made (none of them can be part of a cycle)
        enabled = gc.isenabled()
        gc.disable()
        try:
            return dict(zip(keys, values, strict=True))
        finally:
            if enabled:
                gc.enable()

    def max_abs(self) -> int:
        return self.reduced.bound

    # -- algebra ---------------------------------------------------------------------
    def reindex(self, order: Sequence[int]) -> SparseRational:
        """``result[x_0, x_1, ...] = self[x_{order[0]}, x_{order[1]}, ...]``.

        Axis ``m`` of ``self`` becomes axis ``order[m]`` of the result: key arithmetic only.
        """
        order = list(order)
        shape = [0] * len(self.shape)
        for m, o in enumerate(order):
            shape[o] = self.shape[m]
        if order == list(range(len(order))):
            return self
        st = strides(shape)
        keys = np.zeros(self.raw_keys.size, dtype=np.int64)
        for m, d in enumerate(digits(self.raw_keys, self.shape)):
            keys += d * st[order[m]]
        return SparseRational(tuple(shape), keys, self.raw_values, self.denominator,
                              self.bound, self.unique)

    def scaled(self, factor: Fraction | int) -> SparseRational:
        """``factor * self``: the numerators times ``factor``'s, the denominators multiplied."""
        f = Fraction(factor)
        if f == 0:
            return SparseRational.empty(self.shape)
        num = abs(f.numerator)
        vals = self.raw_values if fits(self.bound * num) else widened(self.raw_values)
        vals = vals * f.numerator if f.numerator != 1 else vals
        return SparseRational(self.shape, self.raw_keys, vals,
                              self.denominator * f.denominator, self.bound * num,
                              self.unique).reduced

    def _over(self, den: int) -> tuple[np.ndarray, int]:
        """Numerators and bound over the multiple ``den`` of the denominator."""
        mult = den // self.denominator
        if mult == 1:
            return self.raw_values, self.bound
        bound = self.bound * mult
        vals = self.raw_values if fits(bound) else widened(self.raw_values)
        return vals * mult, bound

    def __add__(self, other: SparseRational) -> SparseRational:
        """Lazy exact sum: keys and numerators concatenated over the lcm of the denominators."""
        if self.shape != other.shape:
            raise ValueError(f"shape mismatch {self.shape} vs {other.shape}")
        if other.raw_values.size == 0:
            return self
        if self.raw_values.size == 0:
            return other
        den = math.lcm(self.denominator, other.denominator)
        (a, ba), (b, bb) = self._over(den), other._over(den)
        if not fits(ba + bb):  # the repeats are summed later: in Python ints
            a, b = widened(a), widened(b)
        return SparseRational(self.shape, np.concatenate([self.raw_keys, other.raw_keys]),
                              np.concatenate([a, b]), den, ba + bb)

    def __neg__(self) -> SparseRational:
        return SparseRational(self.shape, self.raw_keys, -self.raw_values, self.denominator,
                              self.bound, self.unique)

    def __sub__(self, other: SparseRational) -> SparseRational:
        return self + (-other)

    def tensordot(self, other: SparseRational, axes_self: Sequence[int],
                  axes_other: Sequence[int]) -> SparseRational:
        """Contract ``axes_self`` of ``self`` with ``axes_other`` of ``other``.

        The result's axes are the free axes of ``self`` then those of ``other``
        (as :func:`numpy.tensordot`); its denominator is the product of the two.
        """
        a = self if self.unique else self.reduced
        b = other if other.unique else other.reduced
        shape, keys, vals, bound = contract((a.shape, a.raw_keys, a.raw_values, a.bound),
                                            (b.shape, b.raw_keys, b.raw_values, b.bound),
                                            list(axes_self), list(axes_other))
        return SparseRational(shape, keys, vals, a.denominator * b.denominator, bound, True)


@final
class RationalView(Mapping[tuple[int, ...], sympy.Rational]):
    """Read-only ``{index: sympy.Rational}`` over a reduced :class:`SparseRational`.

    Nothing is built when it is made; iteration (``items()``, ``values()``, ``iter``)
    creates the index tuples and the (one per distinct value) Rationals as it goes; the
    first lookup builds the dict of :meth:`SparseRational.to_dict` once and later lookups
    use it (``dict(view)`` looks every key up: a binary search per key would cost ten times
    the one conversion). Equal to that dict.
    """

    def __init__(self, t: SparseRational) -> None:
        self._t = t
        self._dict: dict[tuple[int, ...], sympy.Rational] | None = None

    def __len__(self) -> int:
        return self._t.nnz

    def __getitem__(self, index: tuple[int, ...]) -> sympy.Rational:
        if self._dict is None:
            self._dict = self._t.to_dict()
        if not (isinstance(index, tuple) and all(isinstance(x, (int, np.integer))
                                                 for x in index)):
            raise KeyError(index)  # (0.0, 1) would hash like (0, 1): indices are integers
        return self._dict[index]

    def __iter__(self) -> Any:
        coords = self._t.coords
        if coords.shape[1] == 0:
            return iter([()] * coords.shape[0])
        return zip(*(c.tolist() for c in coords.T), strict=True)

    def items(self) -> Any:
        return _Items(self)

    def values(self) -> Any:
        return _Values(self)

    def arrays(self) -> ExactArrays:
        """The entries as exact integer arrays (:meth:`SparseRational.coo`)."""
        return self._t.coo()

    def rationals(self) -> list[sympy.Rational]:
        """The values in iteration order."""
        return rationals(self._t.raw_values, self._t.denominator)

    def __repr__(self) -> str:
        return f"RationalView({self._t.nnz} nonzero entries of shape {self._t.shape})"


class _Items(ItemsView[tuple[int, ...], sympy.Rational]):
    def __init__(self, view: RationalView) -> None:
        super().__init__(view)
        self._view = view

    def __iter__(self) -> Any:
        return zip(iter(self._view), self._view.rationals(), strict=True)


class _Values(ValuesView[sympy.Rational]):
    def __init__(self, view: RationalView) -> None:
        super().__init__(view)
        self._view = view

    def __iter__(self) -> Any:
        return iter(self._view.rationals())
