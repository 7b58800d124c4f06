r"""The Poisson solve :math:`P = \Delta_N^{-1}W` of the Zeitlin model, compiled.

The same solve as :meth:`rpgeom.euler2d.hoppe_yau.HoppeYauLaplacian.solve` (the
:math:`2N - 1` symmetric tridiagonal systems :math:`-T_d`, one per diagonal
:math:`d = j - i` of :math:`W`, laid end to end and factored once as :math:`LDL^T` by
LAPACK's ``dpttrf``; the :math:`l = 0` kernel pinned on the main diagonal and the trace
removed), with the gather, the two triangular sweeps and the scatter in one C loop: no
index arrays built per call, real and imaginary parts swept together, and only the
diagonals :math:`d \ge 0` solved: for skew-Hermitian :math:`W` (a Zeitlin state) :math:`P`
is skew-Hermitian (:math:`\Delta_N` commutes with :math:`\dagger`), so
:math:`P_{ji} = -\overline{P_{ij}}` gives the others. Measured on one core (load 8): the numpy
solve costs 5 complex :math:`N \times N` products at N = 64 and 1 at N = 128, the loop
0.9 and 0.3. The C is compiled once into the compile cache
(:func:`rpgeom.compile.c_library.c_library`); without a compiler :func:`poisson_solver`
returns the numpy solve.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.linalg import lapack

from rpgeom.compile.c_library import c_library
from rpgeom.euler2d.hoppe_yau import HoppeYauLaplacian

__all__ = ["POISSON_C", "poisson_solver"]

POISSON_C = r"""
/* P = -(LDL^T)^{-1} gather(W) on the diagonals d >= 0 (entries main .. nn-1 of the diagonal
   order, entry k at flat[k] of the matrix); the diagonals d < 0 by P_ji = -conj(P_ij) */
void rpgeom_hy_solve(long nn, long main, long n, const long* flat, const double* dinv,
                     const double* e, const double* w, double* out, double* work) {
  double *xr = work, *xi = work + nn, mr = 0, mi = 0;
  long k;
  for (k = main; k < nn; ++k) { xr[k] = w[2 * flat[k]]; xi[k] = w[2 * flat[k] + 1]; }
  for (k = main; k < main + n; ++k) { mr += xr[k]; mi += xi[k]; }
  mr /= n; mi /= n;
  for (k = main; k < main + n; ++k) { xr[k] -= mr; xi[k] -= mi; }  /* traceless */
  xr[main + n - 1] = 0; xi[main + n - 1] = 0;                       /* the pinned entry */
  for (k = main + 1; k < nn; ++k) {
    xr[k] -= e[k - 1] * xr[k - 1]; xi[k] -= e[k - 1] * xi[k - 1];
  }
  /* dinv = 1/d: a multiply, not a division, on the chain of the backward sweep */
  xr[nn - 1] *= dinv[nn - 1]; xi[nn - 1] *= dinv[nn - 1];
  for (k = nn - 2; k >= main; --k) {
    xr[k] = xr[k] * dinv[k] - e[k] * xr[k + 1]; xi[k] = xi[k] * dinv[k] - e[k] * xi[k + 1];
  }
  mr = 0; mi = 0;
  for (k = main; k < main + n; ++k) { mr += xr[k]; mi += xi[k]; }
  mr /= n; mi /= n;
  for (k = main; k < main + n; ++k) { xr[k] -= mr; xi[k] -= mi; }
  for (k = main; k < nn; ++k) {
    long f = flat[k], i = f / n, j = f - i * n, g = j * n + i;
    out[2 * f] = -xr[k]; out[2 * f + 1] = -xi[k];
    if (g != f) { out[2 * g] = xr[k]; out[2 * g + 1] = -xi[k]; }
  }
}
"""


def _factor(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """``(flat, 1/d, e, main)``: entry indices in the diagonal order, the ``dpttrf`` factor of
    the block-diagonal :math:`-\\bigoplus_d T_d` (module docstring of
    :mod:`rpgeom.euler2d.hoppe_yau`; ``1/d``: the loop multiplies), the start of the main
    diagonal."""
    s = (n - 1) / 2
    i = np.arange(n, dtype=float)
    m, b = s - i, np.sqrt((i[:-1] + 1) * (n - 1 - i[:-1]))
    rows, cols = HoppeYauLaplacian.diagonal_order(n)
    diag = 2 * (n * n - 1) / 4 - 2 * m[rows] * m[cols]
    nxt = np.zeros(rows.size - 1)
    inner = np.flatnonzero(cols[1:] - rows[1:] == cols[:-1] - rows[:-1])
    nxt[inner] = -b[rows[inner]] * b[cols[inner]]
    main = int(np.flatnonzero(rows == cols)[0])
    diag[main + n - 1] = 1.0  # the l = 0 kernel: pin the last entry of the main diagonal
    nxt[main + n - 2] = 0.0
    d, e, info = lapack.dpttrf(diag, nxt)
    if info != 0:
        raise ArithmeticError(f"tridiagonal factorization failed (info {info}) for N = {n}")
    return (np.ascontiguousarray(rows * n + cols, dtype=np.int64), 1.0 / d,
            np.ascontiguousarray(e), main)


class _CompiledSolve:
    """The compiled solve of one N (keeps the factor whose addresses the loop reads)."""

    def __init__(self, entry: Any, n: int) -> None:
        self.entry, self.n = entry, n
        self.flat, self.d, self.e, self.main = _factor(n)
        self.addresses = (self.flat.ctypes.data, self.d.ctypes.data, self.e.ctypes.data)

    def __call__(self, w: np.ndarray) -> np.ndarray:
        n = self.n
        if w.shape != (n, n):
            raise ValueError(f"expected an ({n}, {n}) matrix, got shape {w.shape}")
        if w.dtype != np.complex128 or not w.flags.c_contiguous:
            w = np.ascontiguousarray(w, dtype=complex)
        out = np.empty((n, n), dtype=complex)
        work = np.empty(2 * n * n)
        self.entry(n * n, self.main, n, *self.addresses, w.ctypes.data, out.ctypes.data,
                   work.ctypes.data)
        return out


def poisson_solver(laplacian: HoppeYauLaplacian) -> Callable[[np.ndarray], np.ndarray]:
    """``solve(w) -> P``, the traceless :math:`P` with :math:`\\Delta_N P = W - \\tfrac{\\mathrm{tr}
    W}{N}I` (as ``laplacian.solve``), by the compiled loop; ``laplacian.solve`` itself when
    there is no compiler. ``w`` must be ``(N, N)``."""
    built = c_library("rpgeom_hy_solve", POISSON_C)
    if built is None:
        return laplacian.solve
    entry = built[0].rpgeom_hy_solve
    entry.restype = None
    vp = ctypes.c_void_p
    entry.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_long, vp, vp, vp, vp, vp, vp]
    return _CompiledSolve(entry, laplacian.n)
