r"""Sparse Frobenius-orthogonal bases of the classical matrix Lie algebras.

Each builder returns a :class:`SparseBasis`: the nonzero entries of every basis matrix
:math:`E_k` in coordinate (COO) form, with Gaussian-integer values stored as two int64
arrays (real and imaginary parts), plus the names and the Gram diagonal
:math:`\langle E_k, E_k\rangle_F`, where :math:`\langle X, Y\rangle_F = \mathrm{Re}\,
\mathrm{tr}(X^\dagger Y)`. Indices are zero-based in storage and one-based in names
(``X12`` is built from the matrix units :math:`E_{12}, E_{21}`); for matrices of size
10 or more the two indices in a name are separated by ``_`` (``X3_12``).

Bases (:math:`e_{jk}` the matrix unit, :math:`1 \le j < k \le N` lexicographic):

* ``so``: :math:`M_{jk} = e_{jk} - e_{kj}` (Gram 2).
* ``su``: first the block :math:`X_{jk} = e_{jk} - e_{kj}` (the ``so`` basis, same order,
  so :math:`\mathfrak{so}(N) \subset \mathfrak{su}(N)` is the first coordinate block), then
  :math:`Y_{jk} = i(e_{jk} + e_{kj})` (Gram 2), then the Cartan elements
  :math:`H_l = i(\sum_{m \le l} e_{mm} - l\, e_{l+1,l+1})`, :math:`l = 1..N-1`
  (unnormalised generalised Gell-Mann matrices, Gram :math:`l(l+1)`).
* ``u``: the ``su`` basis followed by :math:`T = iI` (Gram :math:`N`).
* ``sl``: :math:`E_{jk} = e_{jk}` for :math:`j \ne k` in row-major order (Gram 1), then the
  real :math:`H_l = \sum_{m \le l} e_{mm} - l\, e_{l+1,l+1}`.
* ``sp`` (:math:`\mathfrak{sp}(2m, \mathbb{R})`, :math:`X^T J + J X = 0`,
  :math:`J = \begin{psmallmatrix} 0 & I \\ -I & 0\end{psmallmatrix}`):
  :math:`A_{jk} = \mathrm{diag}(e_{jk}, -e_{kj})` for all :math:`j, k` row-major (Gram 2);
  :math:`B_{jk} = \begin{psmallmatrix} 0 & S_{jk} \\ 0 & 0\end{psmallmatrix}` and
  :math:`C_{jk} = \begin{psmallmatrix} 0 & 0 \\ S_{jk} & 0\end{psmallmatrix}` for
  :math:`j \le k` row-major, with :math:`S_{jk} = e_{jk} + e_{kj}` (Gram 2) and
  :math:`S_{jj} = e_{jj}` (Gram 1).

Every entry is a Gaussian integer, so products and commutators of basis matrices are
exact in int64 arithmetic.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import final

import numpy as np

__all__ = ["SparseBasis", "build_basis", "FAMILY_MINIMUM"]

#: Smallest registry parameter ``n`` of each family (for ``sp``, ``n`` means sp(2n)).
FAMILY_MINIMUM = {"so": 2, "su": 2, "sl": 2, "sp": 1, "u": 1}


@final
@dataclass(frozen=True, eq=False)
class SparseBasis:
    """COO entries of the basis matrices, sorted by basis element.

    Entry ``t`` says :math:`(E_{elem[t]})_{row[t], col[t]} = re[t] + i\\, im[t]`.
    """

    size: int
    names: tuple[str, ...]
    gram: np.ndarray
    elem: np.ndarray
    row: np.ndarray
    col: np.ndarray
    re: np.ndarray
    im: np.ndarray


def _pair_names(prefix: str, a: np.ndarray, b: np.ndarray, size: int) -> list[str]:
    sep = "" if size < 10 else "_"
    return [f"{prefix}{x + 1}{sep}{y + 1}" for x, y in zip(a.tolist(), b.tolist(), strict=True)]


class _Builder:
    """Accumulates blocks of basis elements; element numbers follow the order of ``add``."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.names: list[str] = []
        self.gram: list[np.ndarray] = []
        self.parts: list[tuple[np.ndarray, ...]] = []

    def add(self, names: list[str], gram: np.ndarray, elem: np.ndarray, row: np.ndarray,
            col: np.ndarray, re: np.ndarray, im: np.ndarray) -> None:
        """Append a block; ``elem`` counts from 0 within the block."""
        off = len(self.names)
        self.names.extend(names)
        self.gram.append(np.asarray(gram, dtype=np.int64))
        arrays = (elem + off, row, col, re, im)
        self.parts.append(tuple(np.asarray(x, dtype=np.int64) for x in arrays))

    def build(self) -> SparseBasis:
        cols = [np.concatenate([p[c] for p in self.parts]) for c in range(5)]
        order = np.argsort(cols[0], kind="stable")
        elem, row, col, re, im = (c[order] for c in cols)
        return SparseBasis(self.size, tuple(self.names), np.concatenate(self.gram),
                           elem, row, col, re, im)


def _offdiagonal_pairs(b: _Builder, prefix: str, imaginary_symmetric: bool) -> None:
    """``e_jk - e_kj`` (real) or ``i(e_jk + e_kj)`` for j < k, lexicographic."""
    n = b.size
    a, c = np.triu_indices(n, 1)
    p = np.arange(a.size)
    one, zero = np.ones_like(p), np.zeros_like(p)
    elem = np.concatenate([p, p])
    row, col = np.concatenate([a, c]), np.concatenate([c, a])
    if imaginary_symmetric:
        re, im = np.concatenate([zero, zero]), np.concatenate([one, one])
    else:
        re, im = np.concatenate([one, -one]), np.concatenate([zero, zero])
    b.add(_pair_names(prefix, a, c, n), np.full(p.size, 2), elem, row, col, re, im)


def _cartan(b: _Builder, imaginary: bool) -> None:
    r""":math:`H_l = (i)(\sum_{m<l} e_{mm} - l e_{ll})` (zero-based m, l = 1..N-1)."""
    n = b.size
    ls = np.arange(1, n)
    head_l = np.repeat(ls, ls)                       # H_l has l leading entries +1 ...
    head_m = np.concatenate([np.arange(l) for l in ls.tolist()]) if n > 1 else ls
    elem = np.concatenate([head_l - 1, ls - 1])
    diag = np.concatenate([head_m, ls])              # ... and -l at position l
    val = np.concatenate([np.ones_like(head_l), -ls])
    zero = np.zeros_like(val)
    re, im = (zero, val) if imaginary else (val, zero)
    b.add([f"H{l}" for l in ls.tolist()], ls * (ls + 1), elem, diag, diag, re, im)


def _so(n: int) -> SparseBasis:
    b = _Builder(n)
    _offdiagonal_pairs(b, "M", imaginary_symmetric=False)
    return b.build()


def _su(n: int, with_trace: bool = False) -> SparseBasis:
    b = _Builder(n)
    _offdiagonal_pairs(b, "X", imaginary_symmetric=False)
    _offdiagonal_pairs(b, "Y", imaginary_symmetric=True)
    _cartan(b, imaginary=True)
    if with_trace:
        m = np.arange(n)
        b.add(["T"], np.array([n]), np.zeros_like(m), m, m, np.zeros_like(m), np.ones_like(m))
    return b.build()


def _sl(n: int) -> SparseBasis:
    b = _Builder(n)
    j, k = np.nonzero(~np.eye(n, dtype=bool))       # row-major order, j != k
    p = np.arange(j.size)
    one, zero = np.ones_like(p), np.zeros_like(p)
    b.add(_pair_names("E", j, k, n), one, p, j, k, one, zero)
    _cartan(b, imaginary=False)
    return b.build()


def _sp(m: int) -> SparseBasis:
    b = _Builder(2 * m)
    named = 2 * m if m >= 10 else 1                  # separator only when indices reach 10
    j, k = np.divmod(np.arange(m * m), m)
    p = np.arange(j.size)
    one = np.ones_like(p)
    b.add(_pair_names("A", j, k, named), np.full(p.size, 2), np.concatenate([p, p]),
          np.concatenate([j, m + k]), np.concatenate([k, m + j]),
          np.concatenate([one, -one]), np.zeros(2 * p.size, dtype=np.int64))
    j, k = np.triu_indices(m, 0)
    p = np.arange(j.size)
    off = j < k
    gram = np.where(off, 2, 1)
    elem = np.concatenate([p, p[off]])
    first, second = np.concatenate([j, k[off]]), np.concatenate([k, j[off]])
    one = np.ones_like(elem)
    zero = np.zeros_like(elem)
    b.add(_pair_names("B", j, k, named), gram, elem, first, m + second, one, zero)
    b.add(_pair_names("C", j, k, named), gram, elem, m + first, second, one, zero)
    return b.build()


def build_basis(family: str, n: int) -> SparseBasis:
    """The sparse basis of ``family`` with registry parameter ``n`` (validated by the caller)."""
    if family == "so":
        return _so(n)
    if family == "su":
        return _su(n)
    if family == "u":
        return _su(n, with_trace=True)
    if family == "sl":
        return _sl(n)
    if family == "sp":
        return _sp(n)
    raise ValueError(f"unknown matrix family {family!r}; known: {', '.join(FAMILY_MINIMUM)}")
