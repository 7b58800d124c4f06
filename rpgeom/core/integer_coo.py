r"""Integer COO kernels: flat keys, sums of repeats and guarded int64 contractions.

A sparse tensor of shape :math:`(n_0, \dots, n_{r-1})` is a pair of int64 arrays: flat
row-major keys :math:`p = \sum_m x_m s_m` (strides :math:`s_m = \prod_{m' > m} n_{m'}`)
and integer values. These functions know nothing about denominators; exact rational
tensors (:class:`~rpgeom.core.sparse_rational.SparseRational`) are built on them.

Values never overflow: every integer an operation could form is bounded *before* it is
formed; below :data:`LIMIT` the values are int64 arrays, at or above it they are Python ints
in ``object`` arrays (:func:`widened`) and a contraction is the multi-modular product of
:mod:`rpgeom.core.multimodular`. Results whose values fit int64 again are narrowed back
(:func:`narrowed`), so large intermediate numbers cost only where they occur. Only the
flat *keys* (index ranges, not data) raise :class:`OverflowError` if they could reach
:data:`LIMIT`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp
import sympy

from rpgeom.core.multimodular import sparse_product

__all__ = ["LIMIT", "checked", "fits", "widened", "narrowed", "flat_size", "strides", "digits",
           "combine", "sort_order", "coalesce", "rationals", "contract"]

#: Bound on every integer the fast path forms (headroom below int64's 2**63).
LIMIT = 2**62


def checked(bound: int, what: str) -> int:
    """``bound`` if it is below :data:`LIMIT`; else :class:`OverflowError` naming ``what``."""
    if bound >= LIMIT:
        raise OverflowError(f"{what} overflows the integer fast path")
    return bound


def fits(bound: int) -> bool:
    """Whether integers bounded by ``bound`` fit the int64 arrays (below :data:`LIMIT`)."""
    return bound < LIMIT


def widened(values: np.ndarray) -> np.ndarray:
    """``values`` as Python ints in an ``object`` array (unchanged if they already are)."""
    return values if values.dtype == object else values.astype(object)


def narrowed(values: np.ndarray, bound: int | None = None) -> np.ndarray:
    """``values`` as int64 when they fit (``bound``: a known bound of their magnitude)."""
    if values.dtype != object:
        return values
    if bound is None:
        bound = int(np.abs(values).max()) if values.size else 0
    return values.astype(np.int64) if fits(bound) else values


def flat_size(shape: Sequence[int]) -> int:
    r""":math:`\prod_m n_m`, which the flat keys must not reach :data:`LIMIT`."""
    return checked(math.prod(shape), "the flat index range")


def strides(shape: Sequence[int]) -> list[int]:
    out, s = [], 1
    for n in reversed(shape):
        out.append(s)
        s *= int(n)
    return out[::-1]


def digits(keys: np.ndarray, shape: Sequence[int]) -> list[np.ndarray]:
    r"""The index arrays :math:`x_m = \lfloor p / s_m \rfloor \bmod n_m` of every axis.

    One :func:`numpy.divmod` per axis, from the last (integer division has no SIMD form,
    so the number of passes is what counts).
    """
    if not shape:
        return []
    out, rest = [], keys
    for n in reversed(shape[1:]):
        rest, d = np.divmod(rest, n)
        out.append(d)
    out.append(rest)
    return out[::-1]


def combine(index: Sequence[np.ndarray], shape: Sequence[int], n: int) -> np.ndarray:
    """Flat row-major keys of the index arrays ``index`` in a box ``shape`` (``n`` entries)."""
    out = np.zeros(n, dtype=np.int64)
    for d, s in zip(index, strides(shape), strict=True):
        out += d * s
    return out


def sort_order(keys: np.ndarray) -> np.ndarray:
    """A permutation sorting the non-negative ``keys``.

    Sorting the keys with their positions packed into the low bits is several times
    faster than :func:`numpy.argsort` (numpy's vectorised sort applies to values only).
    """
    n = keys.size
    bits = max(int(n).bit_length(), 1)
    if n and int(keys.max()) < (1 << (62 - bits)):
        packed = np.sort((keys << bits) | np.arange(n, dtype=np.int64))
        return packed & ((1 << bits) - 1)
    return np.argsort(keys, kind="stable")


def _sorted_pairs(keys: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``keys`` sorted, with ``values`` carried along.

    When key and (offset) value fit one int64 together they are sorted as one packed
    array: no random-access gather of a permutation (the cost of a large sort here).
    """
    vmax = max(int(values.max()), -int(values.min()))
    vbits = (2 * vmax).bit_length()
    if values.dtype != object and int(keys.max()).bit_length() + vbits <= 62:
        # in place where possible: at this size each fresh array costs its page faults
        packed = keys << vbits
        packed |= values + vmax
        packed.sort()
        ks = packed >> vbits
        packed &= (1 << vbits) - 1
        packed -= vmax
        return ks, packed
    o = sort_order(keys)
    return keys[o], values[o]


def coalesce(keys: np.ndarray, values: np.ndarray,
             distinct: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Sorted distinct keys with the sums of their values; zero sums dropped.

    ``distinct``: the keys are known distinct and the values nonzero (a sort only). The
    caller guarantees the sums fit (a bound on them is carried with the tensor).
    """
    if keys.size == 0:
        return keys, values
    ks, vs = _sorted_pairs(keys, values)
    if distinct:
        return ks, vs
    first = np.empty(ks.size, dtype=bool)
    first[0] = True
    np.not_equal(ks[1:], ks[:-1], out=first[1:])
    if first.all():
        keep = vs != 0
        return ks[keep], vs[keep]
    starts = np.flatnonzero(first)
    summed = np.add.reduceat(vs, starts)
    keep = summed != 0
    return ks[starts][keep], summed[keep]


def rationals(nums: np.ndarray, den: int) -> list[sympy.Rational]:
    """``[Rational(v, den) for v in nums]``, one sympy object per distinct value."""
    if nums.size == 0:
        return []
    lo, hi = int(nums.min()), int(nums.max())
    if hi - lo < 4 * nums.size + 64:  # a table over the value range: no sort
        present = np.zeros(hi - lo + 1, dtype=bool)
        offsets = (nums - lo).astype(np.int64)  # small even when the values are not
        present[offsets] = True
        table = [sympy.Rational(v + lo, den) if f else None
                 for v, f in enumerate(present.tolist())]
        return list(map(table.__getitem__, offsets.tolist()))
    distinct, which = np.unique(nums, return_inverse=True)
    values = [sympy.Rational(v, den) for v in distinct.tolist()]
    return list(map(values.__getitem__, which.reshape(-1).tolist()))


# -- contraction ---------------------------------------------------------------------
#: A tensor as the kernels see it: (shape, distinct keys, values, bound of |values|); the
#: values are int64, or Python ints (object) when the bound is not below LIMIT.
Coo = tuple[tuple[int, ...], np.ndarray, np.ndarray, int]


def _number(keys: np.ndarray, size: int) -> tuple[np.ndarray | None, np.ndarray, int]:
    """``(occurring keys or None, position of each key, range)``.

    A dense range of ``size`` is kept when it is small against the entries; otherwise the
    occurring keys are numbered (a dense range of prod(free dims) would cost O(dim^k)
    per product whatever the sparsity).
    """
    if size <= max(4 * keys.size, 1 << 16):
        return None, keys, size
    uniq, pos = np.unique(keys, return_inverse=True)
    return uniq, pos.reshape(-1), int(uniq.size)


def _diagonal(t: Coo) -> np.ndarray | None:
    """The diagonal values of a square rank-2 ``t`` if it is diagonal, else None."""
    shape, keys, vals, _ = t
    if len(shape) != 2 or shape[0] != shape[1] or (keys % (shape[0] + 1)).any():
        return None
    diag = np.zeros(shape[0], dtype=vals.dtype)
    diag[keys // (shape[0] + 1)] = vals
    return diag


def _by_diagonal(t: Coo, axis: int, diag: np.ndarray, first: bool) -> Coo:
    r""":math:`\sum_a t[\dots a \dots]\, d_a \delta_{ab} = t[\dots b \dots]\, d_b`.

    No product: the contracted index moves to the first (``first``) or last axis and the
    values are multiplied by :math:`d_b` (bounded first).
    """
    shape, keys, vals, bound = t
    bound *= int(np.abs(diag).max())
    if not fits(bound):
        vals, diag = widened(vals), widened(diag)
    free = [m for m in range(len(shape)) if m != axis]
    order = [axis, *free] if first else [*free, axis]
    out_shape = tuple(shape[m] for m in order)
    if order == list(range(len(shape))):  # the index stays where it is: keys unchanged
        out_keys = keys
    else:
        idx = digits(keys, shape)
        out_keys = combine([idx[m] for m in order], out_shape, keys.size)
    if not (diag == 1).all():
        vals = vals * diag[(keys // strides(shape)[axis]) % shape[axis]]
        keep = vals != 0
        out_keys, vals = out_keys[keep], vals[keep]
    return out_shape, out_keys, vals, bound


def contract(a: Coo, b: Coo, ax_a: Sequence[int], ax_b: Sequence[int]) -> Coo:
    r"""Exact integer contraction :math:`\sum_{x} a[\dots x \dots]\, b[\dots x \dots]`.

    The result's axes are the free axes of ``a`` then those of ``b`` (as
    :func:`numpy.tensordot`); both inputs have distinct keys and so has the result.
    A diagonal rank-2 operand is applied by scaling; otherwise the product is one int64
    :mod:`scipy.sparse` matrix product over the occurring (or a small dense range of)
    rows, inner indices and columns when the bound
    :math:`|(AB)_{rc}| \le \max_r \operatorname{nnz}(A_r)\,\max|A|\,\max|B|` fits int64, and
    the multi-modular product (:func:`~rpgeom.core.multimodular.sparse_product`) otherwise.
    """
    (sha, ka, va, bnd_a), (shb, kb, vb, bnd_b) = a, b
    fa = [m for m in range(len(sha)) if m not in ax_a]
    fb = [m for m in range(len(shb)) if m not in ax_b]
    inner = [sha[m] for m in ax_a]
    if inner != [shb[m] for m in ax_b]:
        raise ValueError("contracted dimensions differ")
    sa, sb = [sha[m] for m in fa], [shb[m] for m in fb]
    out_shape = tuple(sa + sb)
    flat_size(out_shape)
    if va.size == 0 or vb.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return out_shape, z, z, 0
    if len(ax_a) == 1 and (d := _diagonal(b)) is not None:
        return _by_diagonal(a, ax_a[0], d, first=False)
    if len(ax_b) == 1 and (d := _diagonal(a)) is not None:
        return _by_diagonal(b, ax_b[0], d, first=True)
    da, db = digits(ka, sha), digits(kb, shb)
    rows, row_of, nrows = _number(combine([da[m] for m in fa], sa, ka.size), math.prod(sa))
    cols, col_of, ncols = _number(combine([db[m] for m in fb], sb, kb.size), math.prod(sb))
    _, inner_of, ninner = _number(np.concatenate([
        combine([da[m] for m in ax_a], inner, ka.size),
        combine([db[m] for m in ax_b], inner, kb.size)]), math.prod(inner))
    r, q, v = _product((row_of, inner_of[:ka.size], va), (inner_of[ka.size:], col_of, vb),
                       (nrows, ninner, ncols), bnd_a * bnd_b)
    r = rows[r] if rows is not None else r
    q = cols[q] if cols is not None else q
    bound = int(np.abs(v).max()) if v.size else 0
    return out_shape, r * math.prod(sb) + q, narrowed(v, bound), bound


def _product(a: tuple[np.ndarray, np.ndarray, np.ndarray],
             b: tuple[np.ndarray, np.ndarray, np.ndarray], shape: tuple[int, int, int],
             entry_bound: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rows, cols, values)`` of the exact product of two COO integer matrices: int64
    :mod:`scipy.sparse` when ``width * entry_bound`` fits, multi-modular otherwise."""
    width = int(np.bincount(a[0], minlength=1).max())
    if a[2].dtype == object or b[2].dtype == object or not fits(width * entry_bound):
        return sparse_product(a, b, shape, width * entry_bound)
    ma = sp.csr_matrix((a[2], (a[0], a[1])), shape=shape[:2])
    mb = sp.csr_matrix((b[2], (b[0], b[1])), shape=shape[1:])
    c = (ma @ mb).tocoo()
    keep = c.data != 0  # cancellations leave explicit zeros
    return (c.row[keep].astype(np.int64), c.col[keep].astype(np.int64),
            c.data[keep].astype(np.int64))
