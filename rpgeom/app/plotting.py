"""Figures: state panels and invariant histories of trajectories (matplotlib, Agg backend)."""

from __future__ import annotations

import os
import tempfile
from typing import Any

import numpy as np

from rpgeom.dynamics.integrate import Trajectory

__all__ = ["plot_states", "plot_invariants"]

_LABELS = {"Gamma1": r"$\Gamma^1$", "Gamma2": r"$\Gamma^2$", "Gamma3": r"$\Gamma^3$",
           "L1": r"$L^1$", "L2": r"$L^2$", "L3": r"$L^3$"}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Any) -> None:
    # deterministic PNGs (no software/date metadata), written atomically
    path = os.fspath(path)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=100, metadata={"Software": None}, format="png")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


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
