r"""The Hoppe–Yau Laplacian on :math:`\mathfrak{su}(N)`: the fuzzy sphere's Laplace operator.

Spin :math:`s = (N-1)/2`. In the basis :math:`|m\rangle`, :math:`m = s, s-1, \dots, -s`
(matrix index :math:`i = s - m`, so index 0 is the north pole :math:`m = s`),

.. math::
   S_3 = \mathrm{diag}(m_i),\qquad (S_+)_{i,i+1} = b_i = \sqrt{(i+1)(N-1-i)},\qquad
   S_- = S_+^{T},\quad S_1 = \tfrac12(S_+ + S_-),\quad S_2 = \tfrac1{2i}(S_+ - S_-),

Hermitian with :math:`[S_1, S_2] = i S_3` (cyclically) and :math:`\sum_a S_a^2 = s(s+1) I`.
The Hoppe–Yau Laplacian is minus the adjoint Casimir,

.. math::
   \Delta_N W = -\sum_a [S_a, [S_a, W]] = -2s(s+1)W + 2 S_3 W S_3 + S_+ W S_- + S_- W S_+ ,

whose eigenvalues are :math:`-l(l+1)`, :math:`l = 0, \dots, N-1`, with multiplicity
:math:`2l+1` (the adjoint representation of spin :math:`s` is
:math:`\bigoplus_{l=0}^{2s} l`). Entrywise,

.. math::
   (\Delta_N W)_{ij} = \big(2m_im_j - 2s(s+1)\big)W_{ij} + b_ib_j W_{i+1,j+1}
   + b_{i-1}b_{j-1}W_{i-1,j-1},

so :math:`\Delta_N` maps each diagonal :math:`d = j - i` (the :math:`S_3`-weight
:math:`m = -d` of the adjoint action) to itself and is a symmetric tridiagonal matrix
:math:`T_d` there: one application costs :math:`O(N^2)`. The diagonal :math:`d` carries the
modes :math:`l \ge |d|`; the only kernel, :math:`l = 0`, is the identity, on the main
diagonal. The inverse on traceless matrices is :math:`2N-1` independent tridiagonal solves,
done here as *one* LAPACK positive-definite tridiagonal factorization (``pttrf``) of the
block-diagonal matrix :math:`-\bigoplus_d T_d` (the diagonals laid end to end, the couplings
across block boundaries zero): :math:`O(N^2)` memory and time.

:math:`\Delta_N` is self-adjoint for the Frobenius pairing and commutes with :math:`\dagger`
(it is real and symmetric in the index pair), so it maps :math:`\mathfrak{su}(N)` to itself.

References
----------
J. Hoppe and S.-T. Yau, "Some properties of matrix harmonics on S²", Commun. Math. Phys.
195 (1998). K. Modin and M. Viviani, J. Fluid Mech. 884 (2020), A22 (the tridiagonal
structure per diagonal).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import final

import numpy as np
from scipy.linalg import lapack

__all__ = ["spin_matrices", "HoppeYauLaplacian", "MAX_N"]

#: Largest truncation accepted (memory of the dense states and O(N^3) commutators).
MAX_N = 1024


def _check_n(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise TypeError(f"N must be an integer, got {type(n).__name__}")
    if not 2 <= int(n) <= MAX_N:
        raise ValueError(f"N must be between 2 and {MAX_N}, got {n}")
    return int(n)


def _weights(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``m_i = s - i`` and the ladder coefficients ``b_i = (S_+)_{i,i+1}``."""
    s = (n - 1) / 2
    i = np.arange(n, dtype=float)
    return s - i, np.sqrt((i[:-1] + 1) * (n - 1 - i[:-1]))


def spin_matrices(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""The spin-:math:`s` matrices :math:`S_1, S_2, S_3` (Hermitian, ``(N, N)`` complex).

    :math:`[S_1, S_2] = iS_3` cyclically, :math:`S_3 = \mathrm{diag}(s, s-1, \dots, -s)`,
    :math:`S_+ = S_1 + iS_2` real with positive entries above the diagonal
    (Condon–Shortley phases).
    """
    n = _check_n(n)
    m, b = _weights(n)
    sp = np.diag(b, 1).astype(complex)
    sm = sp.T.copy()
    return (sp + sm) / 2, (sp - sm) / 2j, np.diag(m).astype(complex)


@final
@dataclass(frozen=True, eq=False)
class HoppeYauLaplacian:
    r"""The Laplacian :math:`\Delta_N` and its inverse on :math:`\mathfrak{su}(N)` (module doc).

    Parameters
    ----------
    n : int
        The truncation :math:`N \ge 2` (matrices ``(N, N)``).
    """

    n: int
    _m: np.ndarray = field(init=False, repr=False)
    _b: np.ndarray = field(init=False, repr=False)
    _rows: np.ndarray = field(init=False, repr=False)
    _cols: np.ndarray = field(init=False, repr=False)
    _factor: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)
    _main: slice = field(init=False, repr=False)
    _flat: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = _check_n(self.n)
        m, b = _weights(n)
        rows, cols = self.diagonal_order(n)
        # diagonal and coupling of -T_d, laid end to end in the order (rows, cols)
        diag = 2 * (n * n - 1) / 4 - 2 * m[rows] * m[cols]
        nxt = np.zeros(rows.size - 1)
        same = cols[1:] - rows[1:] == cols[:-1] - rows[:-1]  # neighbours on one diagonal
        inner = np.flatnonzero(same)
        nxt[inner] = -b[rows[inner]] * b[cols[inner]]
        start = int(np.flatnonzero(rows == cols)[0])
        main = slice(start, start + n)
        # the l = 0 kernel (the identity) lives on the main diagonal: pin its last entry
        # to 0 there (a regular pivot), solve, then remove the trace (see solve)
        diag[main.stop - 1] = 1.0
        nxt[main.stop - 2] = 0.0
        d, e, info = lapack.dpttrf(diag, nxt)
        if info != 0:
            raise ArithmeticError(f"tridiagonal factorization failed (info {info}) for N = {n}")
        for name, value in (("_m", m), ("_b", b), ("_rows", rows), ("_cols", cols),
                            ("_factor", (d, e)), ("_main", main),
                            ("_flat", 2 * (rows * n + cols))):
            object.__setattr__(self, name, value)

    @staticmethod
    def diagonal_order(n: int) -> tuple[np.ndarray, np.ndarray]:
        """Row and column indices of all ``N²`` entries, diagonal ``d = j - i`` by diagonal
        (``d = -(N-1), ..., N-1``), each diagonal from its top-left end."""
        rows, cols = [], []
        for d in range(-(n - 1), n):
            i = np.arange(max(0, -d), min(n, n - d))
            rows.append(i)
            cols.append(i + d)
        return np.concatenate(rows), np.concatenate(cols)

    def _check(self, w: np.ndarray) -> np.ndarray:
        w = np.asarray(w)
        if w.shape != (self.n, self.n):
            raise ValueError(f"expected an ({self.n}, {self.n}) matrix, got shape {w.shape}")
        return w

    def apply(self, w: np.ndarray) -> np.ndarray:
        r""":math:`\Delta_N W` in :math:`O(N^2)` (entrywise formula of the module docstring)."""
        w = self._check(w)
        m, b = self._m, self._b
        n = self.n
        out = (2 * np.outer(m, m) - (n * n - 1) / 2) * w
        bb = np.outer(b, b)
        out[:-1, :-1] += bb * w[1:, 1:]
        out[1:, 1:] += bb * w[:-1, :-1]
        return out

    def solve(self, w: np.ndarray) -> np.ndarray:
        r"""The traceless :math:`P` with :math:`\Delta_N P = W - \tfrac{\mathrm{tr}W}{N} I`.

        The pseudo-inverse :math:`\Delta_N^{+}`: the trace (the :math:`l = 0` mode, the
        kernel) of ``w`` is dropped and :math:`P` is traceless. :math:`O(N^2)`.
        """
        w = np.ascontiguousarray(self._check(w), dtype=complex)
        # gather / scatter through the float view (re, im interleaved) with flat indices:
        # faster than 2-D fancy indexing, and the right-hand sides land in the Fortran
        # (N^2, 2) layout dpttrs wants without a copy
        re, im = self._flat, self._flat + 1
        wv = w.reshape(-1).view(float)
        rhs = np.empty((2, re.size))
        np.take(wv, re, out=rhs[0])
        np.take(wv, im, out=rhs[1])
        main = self._main
        rhs[:, main] -= rhs[:, main].mean(axis=1, keepdims=True)  # range of T_0: traceless
        rhs[:, main.stop - 1] = 0.0
        d, e = self._factor
        x, info = lapack.dpttrs(d, e, rhs.T, overwrite_b=1)
        if info != 0:
            raise ArithmeticError(f"tridiagonal solve failed (info {info})")
        z = x.T
        z[:, main] -= z[:, main].mean(axis=1, keepdims=True)
        np.negative(z, out=z)  # the factor is of -T
        out = np.empty((self.n, self.n), dtype=complex)
        ov = out.reshape(-1).view(float)
        ov[re] = z[0]
        ov[im] = z[1]
        return out

    def diagonal_block(self, d: int) -> np.ndarray:
        r"""The symmetric tridiagonal :math:`T_d` (dense, ``(N-|d|, N-|d|)``) on diagonal ``d``.

        Its eigenvalues are :math:`-l(l+1)`, :math:`l = |d|, \dots, N-1`, once each.
        """
        n = self.n
        if not -n < d < n:
            raise ValueError(f"diagonal offset {d} out of range for N = {n}")
        i = np.arange(max(0, -d), min(n, n - d))
        j = i + d
        m, b = self._m, self._b
        t = np.diag(2 * m[i] * m[j] - (n * n - 1) / 2)
        off = b[i[:-1]] * b[j[:-1]]
        return t + np.diag(off, 1) + np.diag(off, -1)
