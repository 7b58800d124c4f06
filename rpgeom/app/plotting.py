"""Figures: state panels and invariant histories of trajectories, stability maps (matplotlib)."""

from __future__ import annotations

import re
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from rpgeom.core.files import atomic_write
from rpgeom.dynamics.trajectory import Trajectory

if TYPE_CHECKING:
    from rpgeom.app.stability_map import StabilityMap

__all__ = ["plot_states", "plot_invariants", "stability_map_figure", "greek", "map_title",
           "OKABE_ITO"]

_LABELS = {"Gamma1": r"$\Gamma^1$", "Gamma2": r"$\Gamma^2$", "Gamma3": r"$\Gamma^3$",
           "L1": r"$L^1$", "L2": r"$L^2$", "L3": r"$L^3$"}
_GREEK = ((r"\bGamma", "Γ"), (r"\blam\b", "λ"), (r"\bxi\b", "ξ"), (r"\btheta\b", "θ"),
          (r"\bG(?=\d)", "Γ"), (r"(?<=Γ)\.(?=L)", "·"),
          (r"\*\*2\b", "²"), (r"\^2\b", "²"), (r"(?<=\w)\*(?=[\w(])", "·"))
#: The Okabe–Ito colour-blind-safe palette (Okabe & Ito 2008).
OKABE_ITO = {"orange": "#E69F00", "sky": "#56B4E9", "green": "#009E73", "yellow": "#F0E442",
             "blue": "#0072B2", "vermillion": "#D55E00", "purple": "#CC79A7", "grey": "#999999"}


def greek(text: str) -> str:
    """ASCII names to Greek letters in labels: Gamma -> Γ, lam -> λ, xi -> ξ, theta -> θ."""
    for a, b in _GREEK:
        text = re.sub(a, b, text)
    return text


def _time_axis(ax: Any, t: np.ndarray, log_time: bool) -> np.ndarray:
    """A log time axis (the first sample, t = 0, dropped) so transients are visible."""
    if not log_time or t.size < 3 or t[1] <= 0:
        return np.ones(t.size, dtype=bool)
    ax.set_xscale("log")
    return t > 0


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Any) -> None:
    # deterministic PNGs (no software/date metadata)
    def png(handle: IO[bytes]) -> None:
        fig.savefig(handle, format="png", metadata={"Software": None}, dpi=100)

    atomic_write(path, png)


def plot_states(traj: Trajectory, path: Any, title: str = "", log_time: bool = False) -> None:
    """One panel per state component against t (a 3x2 grid for six states).

    ``log_time``: a logarithmic t axis (from the first positive sample), so an early
    transient is not squeezed into the first tenth of the axis.
    """
    plt = _pyplot()
    n = traj.z.shape[1]
    cols = 2
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(9, 2.4 * rows), sharex=True, squeeze=False)
    for k in range(rows * cols):
        ax = axes[k // cols][k % cols]
        if k >= n:
            ax.axis("off")
            continue
        name = traj.state_names[k]
        keep = _time_axis(ax, traj.t, log_time)
        ax.plot(traj.t[keep], traj.z[keep, k], lw=1, color=OKABE_ITO["blue"])
        ax.set_ylabel(_LABELS.get(name, greek(name)))
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (log scale)" if log_time else "t")
    if title:
        fig.suptitle(greek(title))
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_invariants(traj: Trajectory, path: Any, title: str = "", log_time: bool = False
                    ) -> None:
    """H, the Casimirs and S along the trajectory (deviation from the initial value)."""
    plt = _pyplot()
    names = list(traj.invariants)
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 1.8 * len(names)), sharex=True,
                             squeeze=False)
    for ax, name in zip(axes[:, 0], names, strict=True):
        v = traj.invariants[name]
        kept = name in traj.conserved
        keep = _time_axis(ax, traj.t, log_time)
        ax.plot(traj.t[keep], (v - v[0] if kept else v)[keep], lw=1, color=OKABE_ITO["blue"])
        label = greek(name)
        ax.set_ylabel(f"{label} − {label}(0)" if kept else label)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t (log scale)" if log_time else "t")
    if title:
        fig.suptitle(greek(title))
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def map_title(smap: StabilityMap) -> str:
    """System, entropy and parameters of a map, e.g. ``heavy_top: S = λ·log(Γ1·L1 + ...)``."""
    params = ", ".join(f"{greek(k)} = {v:g}" for k, v in smap.parameters.items())
    entropy = f": S = {greek(smap.entropy)}" if smap.entropy else ""
    return f"{smap.system_name}{entropy} ({params})"


def stability_map_figure(smap: StabilityMap) -> Any:
    """Outcome classes (left) and computed linear stability (right) of a stability map.

    Okabe–Ito colours (colour-blind safe). Both panels carry the linear-stability boundary
    (a wide translucent black line) and the printed criteria's boundaries (vermillion
    dashes, yellow dots, drawn on top), so a criterion that coincides with the boundary is
    still seen; the legend gives each criterion's count of disagreeing cells.
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    c = OKABE_ITO
    fig = Figure(figsize=(12, 5.4), layout="constrained")
    fig.suptitle(map_title(smap))
    ax1, ax2 = fig.subplots(1, 2, sharey=True)
    extent = [smap.grid_a[0], smap.grid_a[-1], smap.grid_b[0], smap.grid_b[-1]]
    colors = [c["sky"], c["orange"], c["purple"], c["green"]]
    codes = np.zeros(smap.shape)
    for k, o in enumerate(smap.outcomes):
        codes[smap.outcome == o] = k
    ax1.imshow(codes.T, origin="lower", extent=extent, aspect="auto",
               cmap=ListedColormap(colors), vmin=-0.5, vmax=3.5, interpolation="nearest")
    handles: list[Any] = [Patch(color=col, label=o)
                          for col, o in zip(colors, smap.outcomes, strict=True)]
    ax1.set_title(f"outcome at t = {smap.t_final:g}")
    lin = smap.linear_stable().astype(float)
    lin[~smap.linear_available()] = np.nan
    ax2.imshow(np.where(np.isnan(lin), 0.5, lin).T, origin="lower", extent=extent,
               aspect="auto", cmap=ListedColormap([c["orange"], "#DDDDDD", c["sky"]]),
               vmin=0, vmax=1, interpolation="nearest")
    ax2.set_title("computed linear stability (blue: stable, orange: unstable)")
    styles = [(c["vermillion"], (0, (6, 3)), 1.8), (c["yellow"], (0, (1, 2)), 2.4)]
    A, B = np.meshgrid(smap.grid_a, smap.grid_b, indexing="ij")
    for ax in (ax1, ax2):
        if smap.shape[0] > 1 and smap.shape[1] > 1 and np.nanmin(lin) != np.nanmax(lin):
            ax.contour(A, B, np.nan_to_num(lin, nan=0.0), levels=[0.5], colors="k",
                       linewidths=5, alpha=0.35)
        for k, v in enumerate(smap.criteria.values()):
            if v.any() and not v.all():
                col, ls, lw = styles[k % 2]
                ax.contour(A, B, v.astype(float), levels=[0.5], colors=[col],
                           linestyles=[ls], linewidths=lw)
        ax.set_xlabel(greek(smap.a_label))
    ax1.set_ylabel(greek(smap.b_label))
    handles.append(Line2D([], [], color="k", lw=5, alpha=0.35, label="linear stability boundary"))
    disagree = smap.criterion_disagreements()
    for k, name in enumerate(smap.criteria):
        col, ls, lw = styles[k % 2]
        n = int(disagree[name].sum()) if name in disagree else 0
        handles.append(Line2D([], [], color=col, ls=ls, lw=lw,
                              label=f"printed: {greek(name)} (disagrees in {n} cells)"))
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize="small")
    return fig
