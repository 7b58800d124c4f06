r"""Initial vorticities: a seeded random smooth field, or a matrix loaded from ``.npy``.

A *smooth* vorticity has only low spherical-harmonic content. On the fuzzy sphere the modes
are the eigenspaces of the Hoppe–Yau Laplacian (:mod:`rpgeom.euler2d.hoppe_yau`): on each
diagonal :math:`d` the tridiagonal :math:`T_d` has the eigenvalues :math:`-l(l+1)`,
:math:`l = |d|, \dots, N-1`, once each, so the projection onto :math:`l = 1, \dots, L` is an
eigen-decomposition per diagonal (:math:`O(N^3)` once). The random field is a seeded
standard complex Gaussian matrix made skew-Hermitian, projected onto those modes (which keeps
it skew-Hermitian: the projector commutes with :math:`\dagger`, as :math:`\Delta_N` does) and
scaled to the stated enstrophy :math:`\langle W, W\rangle = \|W\|_F^2`.

The default enstrophy is :math:`(N^2-1)/4`, i.e. :math:`\|W\|_F = 1/\hbar_N` with
:math:`\hbar_N = 2/\sqrt{N^2-1}`: quflow writes Euler as :math:`\dot W_q = \hbar^{-1}[P_q, W_q]`,
and :math:`W = W_q/\hbar` turns that into rpgeom's :math:`\dot W = [P, W]` with the same
time, so this default is quflow's unit-Frobenius-norm vorticity, and the Euler turnover time
is of order 10 for every :math:`N`.
"""

from __future__ import annotations

import os

import numpy as np

from rpgeom.euler2d.hoppe_yau import MAX_N, HoppeYauLaplacian

__all__ = ["random_vorticity", "project_modes", "load_vorticity", "check_vorticity",
           "SKEW_TOL", "MAX_ENTRY", "default_enstrophy"]

#: Tolerance of the skew-Hermitian and traceless checks of a loaded matrix, relative to
#: its Frobenius norm.
SKEW_TOL = 1e-10
#: Largest entry of a loaded vorticity matrix: ``|W|_F^2`` and the N^3 matrix products then stay
#: far from double precision's overflow (1.8e308) for every N up to the truncation limit.
MAX_ENTRY = 1e150

def default_enstrophy(n: int) -> float:
    r"""The default enstrophy :math:`\|W\|_F^2 = 1/\hbar_N^2 = (N^2-1)/4` (module docstring)."""
    return (n * n - 1) / 4


def project_modes(w: np.ndarray, modes: int, laplacian: HoppeYauLaplacian | None = None
                  ) -> np.ndarray:
    r"""The part of ``w`` in the Laplacian modes :math:`l = 1, \dots, L` (``L = modes``).

    Parameters
    ----------
    w : ndarray, shape (N, N)
    modes : int
        The highest mode :math:`L`, ``1 <= L <= N - 1``.
    laplacian : HoppeYauLaplacian, optional
        Reused if given (its ``n`` must be ``N``).
    """
    n = w.shape[0]
    if not 1 <= modes <= n - 1:
        raise ValueError(f"modes L must be between 1 and N - 1 = {n - 1}, got {modes}")
    lap = laplacian or HoppeYauLaplacian(n)
    out = np.zeros_like(w, dtype=complex)
    cut = modes * (modes + 1) + 0.5  # eigenvalues are -l(l+1): integers, gaps >= 2
    for d in range(-modes, modes + 1):  # diagonal d holds only l >= |d|
        lam, vec = np.linalg.eigh(lap.diagonal_block(d))
        keep = (-lam < cut) & (-lam > 0.5)  # l <= L, and not l = 0
        i = np.arange(max(0, -d), min(n, n - d))
        v = vec[:, keep]
        out[i, i + d] = v @ (v.T @ w[i, i + d])
    return out


def random_vorticity(n: int, seed: int, modes: int = 4,
                     enstrophy: float | None = None) -> np.ndarray:
    r"""A seeded random smooth vorticity in :math:`\mathfrak{su}(N)` (module docstring).

    Parameters
    ----------
    n : int
        The truncation :math:`N`.
    seed : int
        Seed of :func:`numpy.random.default_rng`; equal seeds give equal fields.
    modes : int
        The highest Laplacian mode :math:`L` present (``1 <= L <= N - 1``).
    enstrophy : float, optional
        :math:`\|W\|_F^2 = -\mathrm{tr}(W^2)` of the result, > 0; default
        :func:`default_enstrophy` ``(N² - 1)/4``.

    Returns
    -------
    ndarray, shape (N, N), complex
        Skew-Hermitian, traceless, modes :math:`1..L` only, Frobenius norm
        :math:`\sqrt{\text{enstrophy}}`.
    """
    if enstrophy is None:
        enstrophy = default_enstrophy(n)
    if not (np.isfinite(enstrophy) and enstrophy > 0):
        raise ValueError(f"enstrophy must be a finite number > 0, got {enstrophy}")
    lap = HoppeYauLaplacian(n)
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    w = project_modes((z - z.conj().T) / 2, modes, lap)
    w = (w - w.conj().T) / 2  # exact skew-Hermitian symmetry after the rounding of eigh
    w -= np.trace(w) / n * np.eye(n)
    return w * np.sqrt(enstrophy) / np.linalg.norm(w)


def check_vorticity(w: np.ndarray, what: str = "vorticity", tol: float = SKEW_TOL
                    ) -> np.ndarray:
    r"""``w`` as a complex ``(N, N)`` element of :math:`\mathfrak{su}(N)`, or ``ValueError``.

    Refused, each with a message naming ``what`` and the problem: not 2-D square, smaller
    than 2 x 2, non-finite entries, zero, :math:`\|W + W^\dagger\|_F > 2\,\mathrm{tol}\,
    \|W\|_F` (not skew-Hermitian), :math:`|\mathrm{tr}W| > \mathrm{tol}\,\sqrt N\|W\|_F`
    (not traceless). The returned matrix is the exact skew-Hermitian traceless part.
    """
    a = np.asarray(w)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"{what}: expected a square N x N matrix, got shape {a.shape}")
    if a.shape[0] < 2:
        raise ValueError(f"{what}: N must be at least 2, got {a.shape[0]}")
    if not (np.issubdtype(a.dtype, np.number) and not np.issubdtype(a.dtype, np.timedelta64)):
        raise ValueError(f"{what}: expected a numeric matrix, got dtype {a.dtype}")
    a = a.astype(complex)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: has non-finite (NaN or infinite) entries")
    biggest = float(np.max(np.abs(a)))
    if biggest > MAX_ENTRY:  # |W|_F^2, the energy and the N^3 products must stay finite
        raise ValueError(f"{what}: has entries up to {biggest:.3g}, above {MAX_ENTRY:g} (its "
                         "energy and enstrophy would overflow double precision)")
    norm = float(np.linalg.norm(a))
    if norm == 0:
        raise ValueError(f"{what}: is the zero matrix (no flow)")
    skew = float(np.linalg.norm(a + a.conj().T))
    if skew > 2 * tol * norm:
        raise ValueError(f"{what}: is not skew-Hermitian (|W + W^H| / |W| = "
                         f"{skew / norm:.3g} > {2 * tol:g})")
    n = a.shape[0]
    trace = abs(complex(np.trace(a)))
    if trace > tol * np.sqrt(n) * norm:
        raise ValueError(f"{what}: is not traceless (|tr W| / (sqrt(N) |W|) = "
                         f"{trace / (np.sqrt(n) * norm):.3g} > {tol:g})")
    a = (a - a.conj().T) / 2
    return a - np.trace(a) / n * np.eye(n)


def _npy_shape(name: str) -> tuple[int, ...]:
    """The shape a ``.npy`` header claims, read without numpy's size arithmetic (a header may
    claim dimensions too large for a C long, or whose product overflows)."""
    from numpy.lib import format as npy

    try:
        with open(name, "rb") as fh:
            version = npy.read_magic(fh)
            header = (npy.read_array_header_1_0 if version == (1, 0)
                      else npy.read_array_header_2_0)(fh)
    except (OSError, ValueError, EOFError, SyntaxError) as err:
        raise ValueError(f"{name}: cannot be read as a .npy array ({err})") from None
    return tuple(int(d) for d in header[0])


def load_vorticity(path: str | os.PathLike[str], tol: float = SKEW_TOL,
                   max_n: int = MAX_N) -> np.ndarray:
    """A vorticity matrix from a ``.npy`` file (no pickles), checked by
    :func:`check_vorticity`; errors name the file.

    The header is read first (memory-mapped), so a file whose matrix is larger than
    ``max_n x max_n`` is refused before its data is read.
    """
    name = os.fspath(path)
    shape = _npy_shape(name)
    if len(shape) == 2 and max(shape) > max_n:
        raise ValueError(f"{name}: a {shape[0]} x {shape[1]} matrix exceeds the limit "
                         f"N <= {max_n}")
    try:
        data = np.load(name, allow_pickle=False, mmap_mode="r")
    except (OSError, ValueError, EOFError) as err:
        raise ValueError(f"{name}: cannot be read as a .npy array ({err})") from None
    if not isinstance(data, np.ndarray):
        raise ValueError(f"{name}: holds an archive, not one array")
    if data.ndim == 2 and max(data.shape) > max_n:
        raise ValueError(f"{name}: a {data.shape[0]} x {data.shape[1]} matrix exceeds the "
                         f"limit N <= {max_n}")
    return check_vorticity(np.array(data), what=name, tol=tol)
