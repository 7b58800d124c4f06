"""Figures: state panels and invariant histories of trajectories, stability maps (matplotlib)."""

from __future__ import annotations

from typing import IO, TYPE_CHECKING, Any

import numpy as np

from rpgeom.core.files import atomic_write
from rpgeom.dynamics.integrate import Trajectory

if TYPE_CHECKING:
    from rpgeom.app.stability_map import StabilityMap

__all__ = ["plot_states", "plot_invariants", "stability_map_figure"]

_LABELS = {"Gamma1": r"$\Gamma^1$", "Gamma2": r"$\Gamma^2$", "Gamma3": r"$\Gamma^3$",
           "L1": r"$L^1$", "L2": r"$L^2$", "L3": r"$L^3$"}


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


def plot_states(traj: Trajectory, path: Any, title: str = "") -> None:
    """One panel per state component against t (a 3x2 grid for six states)."""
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
        ax.plot(traj.t, traj.z[:, k], lw=1)
        ax.set_ylabel(_LABELS.get(name, name))
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_invariants(traj: Trajectory, path: Any, title: str = "") -> None:
    """H, the Casimirs and S along the trajectory (deviation from the initial value)."""
    plt = _pyplot()
    names = list(traj.invariants)
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 1.8 * len(names)), sharex=True,
                             squeeze=False)
    for ax, name in zip(axes[:, 0], names, strict=True):
        v = traj.invariants[name]
        kept = name in traj.conserved
        ax.plot(traj.t, v - v[0] if kept else v, lw=1)
        ax.set_ylabel(f"{name} - {name}(0)" if kept else name)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def stability_map_figure(smap: StabilityMap) -> Any:
    """Outcome classes (left) and computed linear stability (right) of a stability map.

    Both panels carry the linear-stability boundary (black) and the printed criteria's
    boundaries (dashed/dotted), so disagreements are visible at a glance.
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    fig = Figure(figsize=(12, 5), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2, sharey=True)
    extent = [smap.grid_a[0], smap.grid_a[-1], smap.grid_b[0], smap.grid_b[-1]]
    colors = ["#4c9f70", "#d1495b", "#edae49", "#8d8d8d"]
    codes = np.zeros(smap.shape)
    for k, c in enumerate(smap.outcomes):
        codes[smap.outcome == c] = k
    ax1.imshow(codes.T, origin="lower", extent=extent, aspect="auto",
               cmap=ListedColormap(colors), vmin=-0.5, vmax=3.5, interpolation="nearest")
    handles: list[Any] = [Patch(color=c, label=o)
                          for c, o in zip(colors, smap.outcomes, strict=True)]
    ax1.set_title(f"{smap.system_name}: outcome at t = {smap.t_final:g}")
    lin = smap.linear_stable().astype(float)
    lin[~smap.linear_available()] = np.nan
    ax2.imshow(np.where(np.isnan(lin), 0.5, lin).T, origin="lower", extent=extent,
               aspect="auto", cmap="RdYlGn", vmin=0, vmax=1, interpolation="nearest")
    ax2.set_title("computed linear stability (green: stable) and printed criteria")
    A, B = np.meshgrid(smap.grid_a, smap.grid_b, indexing="ij")
    for ax in (ax1, ax2):
        if smap.shape[0] > 1 and smap.shape[1] > 1 and np.nanmin(lin) != np.nanmax(lin):
            ax.contour(A, B, np.nan_to_num(lin, nan=0.0), levels=[0.5], colors="k",
                       linewidths=1.2)
        for k, v in enumerate(smap.criteria.values()):
            if v.any() and not v.all():
                ax.contour(A, B, v.astype(float), levels=[0.5], colors=["b", "m"][k % 2],
                           linestyles=["--", ":"][k % 2], linewidths=1.2)
        ax.set_xlabel(smap.a_label)
    ax1.set_ylabel(smap.b_label)
    from matplotlib.lines import Line2D

    handles.append(Line2D([], [], color="k", label="linear stability boundary"))
    for k, name in enumerate(smap.criteria):
        handles.append(Line2D([], [], color=["b", "m"][k % 2], ls=["--", ":"][k % 2],
                              label=f"printed: {name}"))
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize="small")
    return fig
