r"""Matrix Lie algebras su(N), so(N), sp(2m, R), sl(N, R), u(N) with a sparse exact basis.

A :class:`MatrixRepresentation` knows a basis :math:`E_1, \dots, E_d` of a Lie algebra
:math:`\mathfrak{g}` of :math:`N \times N` matrices (the bases are listed in
:mod:`rpgeom.algebras.matrix_bases`). The bracket is the commutator, so the Jacobi identity
and antisymmetry hold by construction, and the structure constants

.. math:: [E_i, E_j] = E_i E_j - E_j E_i = C^{ij}_k E_k

are computed exactly and vectorised from the sparse basis (:meth:`structure_constants`).

Coordinates
-----------
The basis is orthogonal for the Frobenius pairing
:math:`\langle X, Y\rangle_F = \mathrm{Re}\,\mathrm{tr}(X^\dagger Y)`, with Gram diagonal
``gram[k]`` :math:`= \langle E_k, E_k\rangle_F` (positive integers), and its entries are
Gaussian integers. Two kinds of coordinates are used:

* an element :math:`A = \sum_k a_k E_k \in \mathfrak{g}` has coordinates :math:`a_k`
  (:meth:`to_matrix`, :meth:`from_matrix`, :math:`a_k = \langle E_k, A\rangle_F / g_k`);
  these are the covector (gradient) coordinates of linear functions on
  :math:`\mathfrak{g}^*`;
* a point :math:`z \in \mathfrak{g}^*` has dual coordinates :math:`z_k = z(E_k)`, the
  Lie–Poisson coordinates. Identifying :math:`\mathfrak{g}^* \cong \mathfrak{g}` by the
  Frobenius pairing, :math:`z` is the matrix :math:`M \in \mathfrak{g}` with
  :math:`\langle M, E_k\rangle_F = z_k`, i.e. :math:`M = \sum_k (z_k / g_k) E_k`
  (:meth:`dual_to_matrix`, :meth:`dual_from_matrix`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple, final

import numpy as np

from rpgeom.algebras.matrix_bases import FAMILY_MINIMUM, SparseBasis, build_basis
from rpgeom.core.limits import limits

__all__ = ["MatrixRepresentation", "StructureConstants", "representation", "FAMILIES"]

#: The known families and the smallest registry parameter ``n`` of each.
FAMILIES = dict(FAMILY_MINIMUM)
#: Target number of entry pairs formed at once by :meth:`structure_constants` (bounds memory).
_PAIR_BUDGET = 1_000_000


class StructureConstants(NamedTuple):
    r"""Exact nonzero structure constants :math:`C^{ij}_k = \text{numerator}/\text{denominator}`.

    Five int64 arrays of one length, sorted by ``(i, j, k)``; both orders ``(i, j)`` and
    ``(j, i)`` present; fractions in lowest terms with positive denominators.
    """

    i: np.ndarray
    j: np.ndarray
    k: np.ndarray
    numerator: np.ndarray
    denominator: np.ndarray


def _expand_join(left: np.ndarray, right: np.ndarray,
                 size: int) -> tuple[np.ndarray, np.ndarray]:
    """All index pairs ``(l, r)`` with ``left[l] == right[r]``, keys in ``0..size-1``.

    A vectorised equi-join; the right side is bucketed by counting (keys are small
    matrix indices or positions), so each left key costs a gather, not a search.
    """
    count_r = np.bincount(right, minlength=size)
    start_r = np.cumsum(count_r) - count_r
    order = np.argsort(right, kind="stable")
    start, count = start_r[left], count_r[left]
    li = np.repeat(np.arange(left.size), count)
    first = np.repeat(start - (np.cumsum(count) - count), count)
    return li, order[first + np.arange(li.size)]


def _group_sum(keys: np.ndarray, *values: np.ndarray) -> tuple[np.ndarray, ...]:
    """Distinct sorted keys and the integer sums of ``values`` over each key."""
    order = np.argsort(keys, kind="stable")
    k = keys[order]
    if k.size == 0:
        return (k, *(v[:0] for v in values))
    starts = np.flatnonzero(np.concatenate([[True], k[1:] != k[:-1]]))
    return (k[starts], *(np.add.reduceat(v[order], starts) for v in values))


def _with_mirror(i: np.ndarray, j: np.ndarray, k: np.ndarray, num: np.ndarray, den: np.ndarray,
                 d: int) -> tuple[np.ndarray, ...]:
    """The table for ``i < j`` (sorted by ``(i, j, k)``) plus ``(j, i, k, -num)``, sorted.

    For a first index ``q`` the sorted rows are the mirrored ones (second index ``< q``)
    and then the given ones (``> q``), so a stable bucket sort of the mirrored rows by
    ``q`` (a radix sort on small integers) and two scatters replace a global sort.
    """
    narrow = j.astype(np.uint16) if d < 2**16 else j
    mirror = np.argsort(narrow, kind="stable")  # keeps the (i, k) order inside a bucket
    count_f, count_b = np.bincount(i, minlength=d), np.bincount(j, minlength=d)
    start = np.cumsum(count_f + count_b) - (count_f + count_b)
    pos_f = np.arange(i.size)
    pos_f += (start + count_b - (np.cumsum(count_f) - count_f))[i]
    q = j[mirror]
    pos_b = np.arange(i.size)
    pos_b += (start - (np.cumsum(count_b) - count_b))[q]
    out_i = np.repeat(np.arange(d, dtype=np.int64), count_f + count_b)
    outs = []
    for fwd, bwd in ((j, i[mirror]), (k, k[mirror]), (num, -num[mirror]), (den, den[mirror])):
        o = np.empty(2 * i.size, dtype=np.int64)
        o[pos_f], o[pos_b] = fwd, bwd
        outs.append(o)
    return (out_i, *outs)


@final
@dataclass(frozen=True, eq=False)
class MatrixRepresentation:
    r"""A matrix Lie algebra with a Frobenius-orthogonal Gaussian-integer basis.

    Build one with :func:`representation`. Attributes: ``family`` (``"su"``, ``"so"``,
    ``"sp"``, ``"sl"``, ``"u"``), ``n`` (the matrix size :math:`N`; :math:`2m` for
    :math:`\mathfrak{sp}(2m,\mathbb{R})`), ``dim``, ``dtype`` (``np.float64`` for the real
    families so, sp, sl; ``np.complex128`` for su, u), ``basis_names`` and ``gram``
    (shape ``(dim,)``, int64, :math:`\langle E_k, E_k\rangle_F`). Coordinate conventions are
    in the module docstring.
    """

    family: str
    n: int
    dim: int
    dtype: Any
    basis_names: tuple[str, ...] = field(repr=False)
    gram: np.ndarray = field(repr=False)
    _basis: SparseBasis = field(repr=False)
    _cache: dict[str, Any] = field(default_factory=dict, init=False, repr=False)

    # -- coordinates ------------------------------------------------------------------
    def _scatter(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Entries sorted by flat position, the distinct positions and their run starts."""
        if "scatter" not in self._cache:
            b = self._basis
            pos = b.row * self.n + b.col
            order = np.argsort(pos, kind="stable")
            ps = pos[order]
            starts = np.flatnonzero(np.concatenate([[True], ps[1:] != ps[:-1]]))
            self._cache["scatter"] = (order, ps[starts], starts, pos)
        return self._cache["scatter"]  # type: ignore[no-any-return]

    def _values(self) -> np.ndarray:
        b = self._basis
        if self.dtype is np.complex128:
            return b.re + 1j * b.im
        return b.re.astype(np.float64)

    def to_matrix(self, a: Any) -> np.ndarray:
        r"""Matrices :math:`A = \sum_k a_k E_k` from coordinates ``a`` of shape ``(..., dim)``.

        Returns shape ``(..., N, N)`` of :attr:`dtype`. Exact for integer ``a`` of moderate
        size (float arithmetic on small integers).
        """
        a = np.asarray(a, dtype=np.float64)
        if a.shape[-1:] != (self.dim,):
            raise ValueError(f"{self.family}({self.n}) coordinates need last axis {self.dim}, "
                             f"got shape {a.shape}")
        order, upos, starts, _ = self._scatter()
        contrib = a[..., self._basis.elem[order]] * self._values()[order]
        out = np.zeros(a.shape[:-1] + (self.n * self.n,), dtype=self.dtype)
        out[..., upos] = np.add.reduceat(contrib, starts, axis=-1)
        return out.reshape(a.shape[:-1] + (self.n, self.n))

    def from_matrix(self, m: Any) -> np.ndarray:
        r"""Coordinates :math:`a_k = \langle E_k, A\rangle_F / g_k` of matrices ``(..., N, N)``.

        The inverse of :meth:`to_matrix` on :math:`\mathfrak{g}`; for a matrix outside
        :math:`\mathfrak{g}` it gives the orthogonal projection (check with
        :meth:`membership_residual`).
        """
        flat = self._flat(m)
        b = self._basis
        _, _, _, pos = self._scatter()
        g = flat[..., pos]
        prod = b.re * g.real + b.im * g.imag if np.iscomplexobj(g) else b.re * g
        starts = np.flatnonzero(np.concatenate([[True], b.elem[1:] != b.elem[:-1]]))
        return np.add.reduceat(prod, starts, axis=-1) / self.gram

    def dual_to_matrix(self, z: Any) -> np.ndarray:
        r"""The :math:`M \in \mathfrak{g}` with :math:`\langle M, E_k\rangle_F = z_k`."""
        return self.to_matrix(np.asarray(z, dtype=np.float64) / self.gram)

    def dual_from_matrix(self, m: Any) -> np.ndarray:
        r"""Dual coordinates :math:`z_k = \langle E_k, M\rangle_F` of matrices ``(..., N, N)``."""
        return self.gram * self.from_matrix(m)

    def _flat(self, m: Any) -> np.ndarray:
        m = np.asarray(m)
        if m.shape[-2:] != (self.n, self.n):
            raise ValueError(f"{self.family} matrices must be {self.n}x{self.n}, "
                             f"got shape {m.shape}")
        return m.reshape(m.shape[:-2] + (self.n * self.n,))

    def basis_matrix(self, k: int) -> np.ndarray:
        """The dense basis matrix :math:`E_k` (zero-based ``k``)."""
        if not 0 <= k < self.dim:
            raise IndexError(f"basis index {k} out of range 0..{self.dim - 1}")
        e = np.zeros(self.dim)
        e[k] = 1.0
        return self.to_matrix(e)

    # -- matrix operations --------------------------------------------------------------
    @staticmethod
    def dagger(a: Any) -> np.ndarray:
        """Conjugate transpose over the last two axes."""
        return np.conj(np.swapaxes(np.asarray(a), -1, -2))

    @staticmethod
    def bracket(a: Any, b: Any) -> np.ndarray:
        """The commutator :math:`[A, B] = AB - BA` (batched over leading axes)."""
        a, b = np.asarray(a), np.asarray(b)
        return a @ b - b @ a

    @staticmethod
    def inner(a: Any, b: Any) -> np.ndarray:
        r""":math:`\langle A, B\rangle_F = \mathrm{Re}\,\mathrm{tr}(A^\dagger B)` (batched)."""
        return np.real(np.sum(np.conj(np.asarray(a)) * np.asarray(b), axis=(-2, -1)))

    def membership_residual(self, a: Any) -> float:
        r"""Max-abs distance of the defining equations of :math:`\mathfrak{g}` at ``a``.

        so: :math:`A + A^T`, real; su: :math:`A + A^\dagger`, :math:`\mathrm{tr} A`;
        u: :math:`A + A^\dagger`; sl: :math:`\mathrm{tr} A`, real;
        sp: :math:`A^T J + J A`, real. Zero exactly when ``a`` (any leading axes) is in
        :math:`\mathfrak{g}`.
        """
        a = np.asarray(a)
        self._flat(a)
        res = [np.abs(a.imag)] if self.family in ("so", "sl", "sp") else []
        if self.family in ("so", "su", "u"):
            res.append(np.abs(a + self.dagger(a)))
        if self.family in ("su", "sl"):
            res.append(np.abs(np.trace(a, axis1=-2, axis2=-1)))
        if self.family == "sp":
            m = self.n // 2
            j = np.block([[np.zeros((m, m)), np.eye(m)], [-np.eye(m), np.zeros((m, m))]])
            res.append(np.abs(np.swapaxes(a, -1, -2) @ j + j @ a))
        return max((float(np.max(r)) for r in res if r.size), default=0.0)

    # -- structure constants ------------------------------------------------------------
    def structure_constants(self) -> StructureConstants:
        r"""The exact table :math:`[E_i, E_j] = C^{ij}_k E_k` (nonzeros, both orders).

        Computed without dense tensors: the products :math:`E_i E_j` and :math:`E_j E_i`
        (:math:`i < j`) are equi-joins of the COO entries on the shared index, summed per
        position into the commutator (exact Gaussian integers); the projection
        :math:`C^{ij}_k = \langle E_k, [E_i, E_j]\rangle_F / g_k` is a join on the position,
        exact because the basis is orthogonal and the commutator lies in :math:`\mathfrak{g}`.
        Work is :math:`O(N^3)` for these bases, in chunks of :math:`i` so memory stays
        bounded. Cached; the arrays are read-only.
        """
        if "constants" not in self._cache:
            parts = [self._constants_chunk(i0, i1) for i0, i1 in self._chunks()]
            i, j, k, num = (np.concatenate([p[c] for p in parts]) if parts
                            else np.zeros(0, dtype=np.int64) for c in range(4))
            del parts
            den = self.gram[k]
            g = np.gcd(num, den)
            np.floor_divide(num, g, out=num)  # in place: the table is the memory peak
            np.floor_divide(den, g, out=den)
            del g
            out = StructureConstants(*_with_mirror(i, j, k, num, den, self.dim))
            for x in out:
                x.setflags(write=False)
            self._cache["constants"] = out
        return self._cache["constants"]  # type: ignore[no-any-return]

    def _chunks(self) -> list[tuple[int, int]]:
        """Ranges of ``i`` whose entry-pair count is about :data:`_PAIR_BUDGET` each."""
        b, n = self._basis, self.n
        per_row = np.bincount(b.row, minlength=n)
        per_col = np.bincount(b.col, minlength=n)
        fan = np.bincount(b.elem, weights=per_row[b.col] + per_col[b.row], minlength=self.dim)
        cum = np.cumsum(fan)
        cuts = np.searchsorted(cum, np.arange(_PAIR_BUDGET, cum[-1] if cum.size else 0,
                                              _PAIR_BUDGET))
        edges = np.unique(np.concatenate([[0], cuts + 1, [self.dim]]).clip(0, self.dim))
        return [(int(a), int(c)) for a, c in zip(edges[:-1], edges[1:], strict=True) if c > a]

    def _constants_chunk(self, i0: int, i1: int) -> tuple[np.ndarray, ...]:
        """``(i, j, k, numerator over gram_k)`` for ``i0 <= i < i1``, ``j > i``."""
        b, n, d = self._basis, self.n, self.dim
        nn = n * n
        mine = (b.elem >= i0) & (b.elem < i1)
        later = b.elem > i0
        keys, res, ims = [], [], []
        # E_i E_j: an entry (r, c) of E_i meets an entry (c, s) of E_j; then -E_j E_i.
        for first, second, sign in ((mine, later, 1), (later, mine, -1)):
            f, s = np.flatnonzero(first), np.flatnonzero(second)
            lf, rs = _expand_join(b.col[f], b.row[s], n)
            lf, rs = f[lf], s[rs]
            i, j = (b.elem[lf], b.elem[rs]) if sign > 0 else (b.elem[rs], b.elem[lf])
            keep = j > i
            lf, rs, i, j = lf[keep], rs[keep], i[keep], j[keep]
            keys.append(((i - i0) * d + j) * nn + b.row[lf] * n + b.col[rs])
            res.append(sign * (b.re[lf] * b.re[rs] - b.im[lf] * b.im[rs]))
            ims.append(sign * (b.re[lf] * b.im[rs] + b.im[lf] * b.re[rs]))
        key, re, im = _group_sum(np.concatenate(keys), np.concatenate(res), np.concatenate(ims))
        nz = (re != 0) | (im != 0)
        key, re, im = key[nz], re[nz], im[nz]
        # Project: <E_k, X>_F = sum over shared positions of Re(conj(E_k) X).
        lx, rb = _expand_join(key % nn, b.row * n + b.col, nn)
        val = b.re[rb] * re[lx] + b.im[rb] * im[lx]
        key2, num = _group_sum((key[lx] // nn) * d + b.elem[rb], val)
        nz = num != 0
        key2, num = key2[nz], num[nz]
        pair, k = np.divmod(key2, d)
        i, j = np.divmod(pair, d)
        small = np.int32 if d < 2**31 else np.int64  # indices are the bulk of the peak
        return (i + i0).astype(small), j.astype(small), k.astype(small), num


def _check_n(family: str, n: Any) -> int:
    if family not in FAMILIES:
        raise ValueError(f"unknown matrix family {family!r}; known: {', '.join(FAMILIES)}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise ValueError(f"{family}(n) needs an integer n, got {n!r} ({type(n).__name__})")
    n = int(n)
    low = FAMILIES[family]
    if n < low:
        raise ValueError(f"{family}(n) needs n >= {low}, got {n}")
    size = 2 * n if family == "sp" else n
    most = limits().max_matrix_size  # checked before any basis is built
    if size > most:
        raise ValueError(f"{family}(n={n}) needs {size}x{size} matrices, above the limit "
                         f"max_matrix_size = {most} (env RPGEOM_MAX_MATRIX_SIZE)")
    return n


def representation(family: str, n: int) -> MatrixRepresentation:
    r"""The matrix representation of ``family`` with parameter ``n``.

    ``"so"``: :math:`\mathfrak{so}(n)`, ``n >= 2``, dimension :math:`n(n-1)/2`;
    ``"su"``: :math:`\mathfrak{su}(n)`, ``n >= 2``, :math:`n^2 - 1`;
    ``"sl"``: :math:`\mathfrak{sl}(n, \mathbb{R})`, ``n >= 2``, :math:`n^2 - 1`;
    ``"sp"``: :math:`\mathfrak{sp}(2n, \mathbb{R})` (matrices of size :math:`2n`), ``n >= 1``,
    :math:`n(2n+1)`; ``"u"``: :math:`\mathfrak{u}(n)`, ``n >= 1``, :math:`n^2`.

    Raises
    ------
    ValueError
        For an unknown family (the message lists the known ones), an ``n`` that is not an
        integer (bools and floats included), below the family minimum, or whose matrix size
        exceeds ``limits().max_matrix_size`` (``RPGEOM_MAX_MATRIX_SIZE``).
    """
    n = _check_n(family, n)
    basis = build_basis(family, n)
    dtype = np.complex128 if family in ("su", "u") else np.float64
    basis.gram.setflags(write=False)
    return MatrixRepresentation(family=family, n=basis.size, dim=len(basis.names), dtype=dtype,
                                basis_names=basis.names, gram=basis.gram, _basis=basis)
