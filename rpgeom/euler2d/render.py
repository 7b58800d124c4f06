r"""Pictures of the Zeitlin model on the sphere (matplotlib object API, Agg, no pyplot).

A matrix :math:`W \in \mathfrak{su}(N)` is shown through its spin coherent-state
(Berezin/Husimi) symbol

.. math::
   \omega(x) = N\,\langle x | (-iW) | x\rangle ,\qquad
   \langle m | x\rangle = \sqrt{\tbinom{N-1}{s-m}}\;\cos^{s+m}\tfrac\theta2\,
   \sin^{s-m}\tfrac\theta2\; e^{-im\varphi},

the expectation in the coherent state :math:`|x\rangle = e^{-i\varphi S_3}e^{-i\theta S_2}
|s\rangle` pointing at :math:`x = (\theta, \varphi)`, so that the symbol of :math:`S_a` is
:math:`N s\,x_a` (:math:`x_3 = \cos\theta`). It is the *smoothed* symbol: the Husimi
transform is the true function convolved with a kernel of width about :math:`1/\sqrt N`
(it damps mode :math:`l` by :math:`\binom{N-1}{\cdot}`-type factors
:math:`\approx e^{-l^2/N}`), not the Weyl symbol; it is positive-preserving and cheap.
Evaluation on an equirectangular grid is :math:`O(\text{grid}\cdot N^2)`, one latitude row
at a time.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import IO, Any

import numpy as np
from matplotlib.figure import Figure
from scipy.special import gammaln

__all__ = ["coherent_states", "sphere_grid", "symbol", "vorticity_figure", "series_figure",
           "scatter_figure", "png_content"]


def sphere_grid(n_lat: int = 90) -> tuple[np.ndarray, np.ndarray]:
    """Colatitudes θ (``n_lat`` cell centres in (0, π)) and longitudes φ (``2 n_lat`` cell
    centres in (-π, π)) of an equirectangular grid."""
    if not 2 <= n_lat <= 2000:
        raise ValueError(f"n_lat must be between 2 and 2000, got {n_lat}")
    theta = (np.arange(n_lat) + 0.5) * np.pi / n_lat
    phi = -np.pi + (np.arange(2 * n_lat) + 0.5) * np.pi / n_lat
    return theta, phi


def coherent_states(n: int, theta: float, phi: np.ndarray) -> np.ndarray:
    r"""The coherent states :math:`\langle m_i | x\rangle` at colatitude ``theta`` and the
    longitudes ``phi``: shape ``(len(phi), N)``, index ``i = s - m`` (module docstring).

    Computed in logarithms, so large :math:`N` neither overflows nor underflows early;
    ``theta`` must be strictly inside (0, π).
    """
    if not 0 < theta < np.pi:
        raise ValueError(f"theta must be in (0, pi), got {theta}")
    i = np.arange(n)
    s = (n - 1) / 2
    log_binom = gammaln(n) - gammaln(i + 1) - gammaln(n - i)
    log_amp = 0.5 * log_binom + (n - 1 - i) * np.log(np.cos(theta / 2)) + i * np.log(
        np.sin(theta / 2))
    m = s - i
    return np.exp(log_amp)[None, :] * np.exp(-1j * np.outer(np.asarray(phi), m))


def symbol(w: np.ndarray, theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    r"""The Husimi symbol :math:`\omega = N\langle x|(-iW)|x\rangle` on the grid
    ``theta x phi``: real, shape ``(len(theta), len(phi))``."""
    w = np.asarray(w)
    n = w.shape[0]
    x = -1j * w
    out = np.empty((theta.size, phi.size))
    for row, th in enumerate(theta):
        c = coherent_states(n, float(th), phi)
        out[row] = n * np.einsum("gi,gi->g", c.conj() @ x, c).real
    return out


def vorticity_figure(field: np.ndarray, theta: np.ndarray, phi: np.ndarray,
                     title: str, limit: float | None = None) -> Figure:
    """An equirectangular map of a symbol (latitude up, longitude right), diverging
    colours symmetric about 0, on ``[-limit, limit]`` (default: the field's own largest
    modulus). Pictures meant to be compared share one ``limit``, and the colour bar's label
    says which scale it is."""
    fig = Figure(figsize=(8, 4.2))
    ax = fig.subplots()
    lim = float(limit if limit is not None else np.max(np.abs(field))) or 1.0
    extent = (float(np.degrees(phi[0])), float(np.degrees(phi[-1])),
              float(90 - np.degrees(theta[-1])), float(90 - np.degrees(theta[0])))
    im = ax.imshow(field, origin="upper", extent=extent, cmap="RdBu_r", vmin=-lim, vmax=lim,
                   aspect="auto", interpolation="nearest")
    ax.set_xlabel("longitude (degrees)")
    ax.set_ylabel("latitude (degrees)")
    ax.set_title(title)
    scale = "common scale" if limit is not None else "own scale"
    fig.colorbar(im, ax=ax, label=rf"vorticity symbol $\omega$ (Husimi), {scale} $\pm${lim:.3g}")
    fig.tight_layout()
    return fig


def _relative(x: np.ndarray) -> np.ndarray:
    return (x - x[0]) / abs(x[0]) if x[0] != 0 else x - x[0]


def series_figure(t: np.ndarray, energy: np.ndarray, entropy: np.ndarray,
                  casimirs: np.ndarray, title: str = "") -> Figure:
    """Three panels against t: relative change of H, of S, and of each Casimir c_k."""
    fig = Figure(figsize=(8, 7.5))
    axes = fig.subplots(3, 1, sharex=True)
    axes[0].plot(t, _relative(energy), lw=1, color="#0072B2")
    axes[0].set_ylabel(r"$(H - H_0)/|H_0|$")
    axes[1].plot(t, entropy, lw=1, color="#D55E00")
    axes[1].set_ylabel(r"$S = -\frac{1}{2}\langle W, W\rangle$")
    for j in range(casimirs.shape[1]):
        axes[2].plot(t, _relative(casimirs[:, j]), lw=1, label=f"$c_{j + 2}$")
    axes[2].set_ylabel(r"$(c_k - c_k(0))/|c_k(0)|$")
    axes[2].legend(loc="best", fontsize="small", ncol=2)
    axes[2].set_xlabel("t")
    for ax in axes:
        ax.grid(alpha=0.3)
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    return fig


def scatter_figure(omega: np.ndarray, psi: np.ndarray, title: str = "") -> Figure:
    """Vorticity symbol against stream-function symbol, one point per grid cell: a steady
    flow (:math:`[P, W] = 0`) shows a functional relation :math:`\\omega = F(\\psi)`."""
    fig = Figure(figsize=(5.5, 5))
    ax = fig.subplots()
    ax.scatter(psi.ravel(), omega.ravel(), s=2, alpha=0.4, color="#0072B2", linewidths=0)
    ax.set_xlabel(r"stream-function symbol $\psi = N\langle x|(-iP)|x\rangle$")
    ax.set_ylabel(r"vorticity symbol $\omega$")
    ax.set_title(title or "relaxed state: vorticity against stream function")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def png_content(fig: Figure) -> Callable[[IO[bytes]], None]:
    """A writer of ``fig`` as a deterministic PNG (no metadata) for
    :func:`rpgeom.core.files.atomic_write_all`."""

    def write(handle: IO[bytes]) -> None:
        meta: dict[str, Any] = {"Software": None}
        fig.savefig(handle, format="png", metadata=meta, dpi=100)

    return write
