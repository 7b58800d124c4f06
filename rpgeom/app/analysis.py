r"""Stability maps: where trajectories of a two-parameter family of initial states end.

:func:`stability_map` integrates every cell of a grid ``grid_a x grid_b`` of initial
states with :func:`rpgeom.batch.run.simulate_batch`, classifies the end state, computes the
linear stability (same rule as :func:`rpgeom.dynamics.stability.linearize`, vectorised) and
evaluates the source paper's printed stability criteria beside it.

Families (heavy top; state :math:`(L_1, L_2, L_3, \Gamma_1, \Gamma_2, \Gamma_3)`)
-----------------------------------------------------------------------------------
``"tilt_spin"`` (a = :math:`\theta`, b = :math:`L_3`)
    :math:`\Gamma = g(\sin\theta, 0, \cos\theta)` (tilt :math:`\theta` of :math:`\Gamma`
    from the symmetry axis at fixed :math:`|\Gamma| = g`, default ``g = 3``), and
    :math:`L = (\ell_1, 0, L_3)` with the small perturbation ``l1`` (default 0.1; the
    paper's scenarios start with :math:`L_1 = 1` or :math:`0.5` and :math:`L_2 = 0`).
    The linear stability is evaluated at each relaxed (converged) end state, and the
    printed criteria at its :math:`(L_3^*, \Gamma_3^*)`.
``"equilibrium"`` (a = :math:`L_3^*`, b = :math:`\Gamma_3^*`)
    The equilibrium :math:`z^* = (0, 0, L_3^*, 0, 0, \Gamma_3^*)` perturbed at fixed
    :math:`|\Gamma| = |\Gamma_3^*|`: :math:`\Gamma = \Gamma_3^*(\sin\delta, 0, \cos\delta)`,
    :math:`L = (\delta_L, 0, L_3^*)` with ``delta = 0.05`` rad and ``delta_L = 0.05``.
    The linear stability and the printed criteria are evaluated at :math:`z^*` itself.

Outcome classes
---------------
``"upright"``: converged (:math:`|f| <` ``field_tol``) with :math:`\Gamma_3 > 0` and
:math:`\sqrt{\Gamma_1^2+\Gamma_2^2} <` ``align_tol`` :math:`|\Gamma|`;
``"inverted/other"``: converged elsewhere; ``"not_converged"``: still moving at
``t_final``; ``"invalid"``: left the domain, diverged, failed, or started outside the
domain (e.g. :math:`\Gamma\cdot L \le 0` for the logarithmic entropy).

Printed criteria (paper, :math:`I_3 = 2I_1`)
--------------------------------------------
``C = λx``: "stable iff :math:`(L_3^*)^2 \ge 4\Gamma_3^* I_1\xi`" (stated for a real
square root; for a complex root the paper says "always stable"), evaluated both as the
bare inequality and with the complex-root clause (discriminant
:math:`-4I_1^2L^2 + \Gamma^2L^2\lambda^2 + 16\Gamma I_1^3\xi < 0`). ``C = λ log x``:
":math:`\Gamma_3^*(L_3^*)^2 > 4I_1\xi`". They are reported only where they apply
(entropy kind and :math:`I_3 = 2I_1`); they are compared with, never used for, the
computed classification.
"""

from __future__ import annotations

import csv
import io
import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, final

import numpy as np

from rpgeom.batch.run import CONVERGED, NOT_CONVERGED, simulate_batch
from rpgeom.dynamics.stability import MARGINAL, STABLE, UNSTABLE

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["StabilityMap", "stability_map", "Family", "FAMILIES", "OUTCOMES",
           "linear_classification", "printed_criteria"]

UPRIGHT = "upright"
OTHER = "inverted/other"
NOT_CONV = "not_converged"
INVALID = "invalid"
OUTCOMES = (UPRIGHT, OTHER, NOT_CONV, INVALID)
NOT_AVAILABLE = "n/a"
_LINEAR_SHORT = {STABLE: "stable", UNSTABLE: "unstable", MARGINAL: "marginal",
                 NOT_AVAILABLE: NOT_AVAILABLE}


@final
@dataclass(frozen=True)
class Family:
    """A two-parameter family of initial states.

    ``states(a, b, **options) -> (z0, z_eq)``: arrays ``(N, n)`` for flat arrays ``a``,
    ``b``; ``z_eq`` is None when the linearization is taken at the relaxed states.
    """

    name: str
    a_label: str
    b_label: str
    states: Callable[..., tuple[np.ndarray, np.ndarray | None]]
    description: str
    defaults: Mapping[str, float] = field(default_factory=dict)


def _tilt_spin(a: np.ndarray, b: np.ndarray, *, gamma: float = 3.0, l1: float = 0.1
               ) -> tuple[np.ndarray, None]:
    z = np.zeros((a.size, 6))
    z[:, 0], z[:, 2] = l1, b
    z[:, 3], z[:, 5] = gamma * np.sin(a), gamma * np.cos(a)
    return z, None


def _equilibrium(a: np.ndarray, b: np.ndarray, *, delta: float = 0.05, delta_L: float = 0.05
                 ) -> tuple[np.ndarray, np.ndarray]:
    eq = np.zeros((a.size, 6))
    eq[:, 2], eq[:, 5] = a, b
    z = eq.copy()
    z[:, 0] = delta_L
    z[:, 3], z[:, 5] = b * np.sin(delta), b * np.cos(delta)
    return z, eq


FAMILIES: dict[str, Family] = {
    "tilt_spin": Family("tilt_spin", "tilt angle theta of Gamma [rad]", "initial spin L3",
                        _tilt_spin, "Gamma = g(sin th, 0, cos th), L = (l1, 0, L3)",
                        {"gamma": 3.0, "l1": 0.1}),
    "equilibrium": Family("equilibrium", "L3*", "Gamma3*", _equilibrium,
                          "z* = (0,0,L3*,0,0,G3*); start Gamma = G3*(sin d, 0, cos d), "
                          "L = (dL, 0, L3*)", {"delta": 0.05, "delta_L": 0.05}),
}


# -- linear stability, vectorised ---------------------------------------------------------------
def linear_classification(system: MetriplecticSystem, z: np.ndarray, p: np.ndarray | None = None,
                          *, tol: float = 1e-8) -> tuple[np.ndarray, np.ndarray]:
    """Classify many points like :func:`rpgeom.dynamics.stability.linearize` does one.

    Parameters
    ----------
    z : (N, n) array of equilibria; p : (N, n_p) or None (the system's parameters).

    Returns
    -------
    classes : (N,) array of str (``STABLE``, ``UNSTABLE``, ``MARGINAL``)
    max_real : (N,) array, the largest real part among the eigenvalues that are not
        expected zeros (the spectral abscissa after removing the invariants' zeros).
    """
    z = np.atleast_2d(np.asarray(z, dtype=float))
    N, n = z.shape
    if p is None:
        p = np.tile(system.parameter_vector, (N, 1))
    jac = np.asarray(system.jac.map(N)(z.T, p.T)).reshape(n, N, n).transpose(1, 0, 2)
    ev = np.linalg.eigvals(jac)
    grad_f = system.conserved_jacobian
    k = len(system.conserved)
    grads = np.asarray(grad_f.map(N)(z.T, p.T)).reshape(k, N, n).transpose(1, 0, 2)
    gtol = 1e-9 * np.maximum(1.0, np.abs(grads).max(axis=(1, 2)))
    expected = np.linalg.matrix_rank(grads, tol=gtol)
    thr = tol * np.maximum(1.0, np.abs(ev).max(axis=1))
    unstable = np.any(ev.real > thr[:, None], axis=1)
    zero_re = np.sum(np.abs(ev.real) <= thr[:, None], axis=1)
    zero_abs = np.sum(np.abs(ev) <= thr[:, None], axis=1)
    stable = ~unstable & (zero_re == expected) & (zero_abs == expected)
    classes = np.where(unstable, UNSTABLE, np.where(stable, STABLE, MARGINAL)).astype("<U60")
    # the expected zeros are the eigenvalues of smallest modulus; drop them
    order = np.argsort(np.abs(ev), axis=1)
    re_sorted = np.take_along_axis(ev.real, order, axis=1)
    mask = np.arange(n)[None, :] >= expected[:, None]
    max_real = np.where(mask, re_sorted, -np.inf).max(axis=1)
    return classes, max_real


# -- the paper's criteria --------------------------------------------------------------------
def _entropy_kind(system: MetriplecticSystem) -> str | None:
    """"linear" for S = λ Γ·L, "log" for S = λ log(Γ·L) (heavy top only), else None."""
    import sympy

    if system.entropy is None or system.dim != 6 or "lam" not in system.parameters:
        return None
    lam = dict(zip(system.parameter_names, system.parameter_symbols, strict=True))["lam"]
    c = system.coords
    x = c[0] * c[3] + c[1] * c[4] + c[2] * c[5]
    if sympy.simplify(system.entropy - lam * x) == 0:
        return "linear"
    if sympy.simplify(system.entropy - lam * sympy.log(x)) == 0:
        return "log"
    return None


def printed_criteria(system: MetriplecticSystem, L3: np.ndarray, G3: np.ndarray,
                     p: np.ndarray | None = None
                     ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The paper's printed linear-stability criteria at :math:`(L_3^*, \\Gamma_3^*)`.

    Returns name -> (predicted_stable, applies): boolean arrays, ``applies`` marking where
    the paper states the criterion (the log criterion: :math:`L_3^*, \\Gamma_3^* > 0`);
    empty when no printed criterion applies (other entropy, :math:`I_3 \\ne 2I_1`).
    """
    kind = _entropy_kind(system)
    L3, G3 = np.asarray(L3, dtype=float), np.asarray(G3, dtype=float)
    if p is None:
        p = np.tile(system.parameter_vector, (L3.size, 1))
    names = system.parameter_names
    col = {k: p[:, names.index(k)].reshape(L3.shape) for k in ("I1", "I3", "xi", "lam")
           if k in names}
    if kind is None or "I2" in names or len(col) < 4 or not np.allclose(col["I3"],
                                                                        2 * col["I1"]):
        return {}
    I1, xi, lam = col["I1"], col["xi"], col["lam"]
    if kind == "linear":
        ineq = L3 ** 2 >= 4 * G3 * I1 * xi
        disc = -4 * I1 ** 2 * L3 ** 2 + G3 ** 2 * L3 ** 2 * lam ** 2 + 16 * G3 * I1 ** 3 * xi
        every = np.ones(L3.shape, dtype=bool)
        return {"(L3*)^2 >= 4 G3* I1 xi": (ineq, every),
                "(L3*)^2 >= 4 G3* I1 xi or complex root": (ineq | (disc < 0), every)}
    # stated for "L3* > 0 and G3* > 0, the realizable equilibrium conditions"
    return {"G3* (L3*)^2 > 4 I1 xi": (G3 * L3 ** 2 > 4 * I1 * xi, (L3 > 0) & (G3 > 0))}


# -- the map ----------------------------------------------------------------------------------
@final
@dataclass(frozen=True, eq=False)
class StabilityMap:
    """Result of :func:`stability_map`; every array has shape ``(len(grid_a), len(grid_b))``
    (``[..., n]`` for states), cell ``[i, j]`` being ``(grid_a[i], grid_b[j])``."""

    system_name: str
    family: str
    a_label: str
    b_label: str
    grid_a: np.ndarray
    grid_b: np.ndarray
    t_final: float
    z0: np.ndarray
    z_final: np.ndarray
    status: np.ndarray
    outcome: np.ndarray
    linear: np.ndarray
    max_real: np.ndarray
    criteria: dict[str, np.ndarray]
    criteria_applies: dict[str, np.ndarray]
    parameters: dict[str, float]
    options: dict[str, Any]
    timing: dict[str, Any]

    @property
    def shape(self) -> tuple[int, int]:
        return (self.grid_a.size, self.grid_b.size)

    def fractions(self) -> dict[str, float]:
        """Fraction of cells per outcome class (sums to 1)."""
        total = self.outcome.size
        return {c: float(np.sum(self.outcome == c)) / total for c in OUTCOMES}

    def linear_stable(self) -> np.ndarray:
        return self.linear == STABLE

    def nonlinear_vs_linear(self) -> np.ndarray:
        """Cells where the outcome and the linear stability disagree.

        For ``"equilibrium"``: linearly stable at z* but the perturbed start did not
        relax back to an aligned equilibrium on the same side (sign of Γ3), or not
        stable but it did. For ``"tilt_spin"`` (linearized at the relaxed state): relaxed
        but the relaxed state is not linearly stable. Cells still moving at ``t_final``
        are undecided and never counted.
        """
        stable = self.linear_stable()
        relaxed = np.isin(self.outcome, (UPRIGHT, OTHER))
        decided = self.outcome != NOT_CONV
        if self.family == "equilibrium":
            zf, z0 = self.z_final, self.z0
            perp = np.hypot(zf[..., 3], zf[..., 4])
            aligned = perp < self.options["align_tol"] * np.linalg.norm(zf[..., 3:], axis=-1)
            returned = relaxed & aligned & (np.sign(zf[..., 5]) == np.sign(z0[..., 5]))
            return decided & (self.linear != NOT_AVAILABLE) & (stable != returned)
        return relaxed & (self.linear != STABLE)

    def criterion_disagreements(self) -> dict[str, np.ndarray]:
        """Per printed criterion: cells where it differs from the computed stability."""
        have = self.linear != NOT_AVAILABLE
        return {k: have & self.criteria_applies[k] & (v != self.linear_stable())
                for k, v in self.criteria.items()}

    def summary(self) -> str:
        lines = [f"stability map of {self.system_name}, family {self.family!r}",
                 f"  a = {self.a_label}: {self.grid_a.size} values in "
                 f"[{self.grid_a.min():g}, {self.grid_a.max():g}]",
                 f"  b = {self.b_label}: {self.grid_b.size} values in "
                 f"[{self.grid_b.min():g}, {self.grid_b.max():g}]",
                 f"  t_final = {self.t_final:g}, parameters "
                 + ", ".join(f"{k} = {v:g}" for k, v in self.parameters.items()),
                 "  options " + ", ".join(f"{k} = {v}" for k, v in self.options.items()),
                 "outcome fractions:"]
        for k, v in self.fractions().items():
            lines.append(f"  {k:16s} {v:.6f}  ({int(round(v * self.outcome.size))} cells)")
        lines.append("linear stability (cells):")
        for k in (STABLE, UNSTABLE, MARGINAL, NOT_AVAILABLE):
            lines.append(f"  {_LINEAR_SHORT[k]:16s} {int(np.sum(self.linear == k))}")
        dis = self.nonlinear_vs_linear()
        lines.append(f"nonlinear outcome vs linear stability disagree in {int(dis.sum())} "
                     f"cells ({int(np.sum(self.outcome == NOT_CONV))} not-converged cells "
                     f"are undecided and not compared)")
        lines.extend(self._cell_list(dis))
        if not self.criteria:
            lines.append("printed criteria: none applies to this system/parameters")
        for name, d in self.criterion_disagreements().items():
            n_app = int(np.sum(self.criteria_applies[name] & (self.linear != NOT_AVAILABLE)))
            lines.append(f"printed criterion {name!r} disagrees with the computed linear "
                         f"stability in {int(d.sum())} of the {n_app} cells where it is "
                         f"stated")
            lines.extend(self._cell_list(d))
        # no timing here: the summary is part of deterministic outputs (timing stays on .timing)
        return "\n".join(lines) + "\n"

    def _cell_list(self, mask: np.ndarray, limit: int = 20) -> list[str]:
        idx = np.argwhere(mask)
        out = [f"    ({self.grid_a[i]:.6g}, {self.grid_b[j]:.6g}): outcome {self.outcome[i, j]}, "
               f"linear {_LINEAR_SHORT.get(self.linear[i, j], self.linear[i, j])}"
               for i, j in idx[:limit]]
        if len(idx) > limit:
            out.append(f"    ... and {len(idx) - limit} more (see the CSV)")
        return out

    def arrays(self) -> dict[str, np.ndarray]:
        out = {"grid_a": self.grid_a, "grid_b": self.grid_b, "z0": self.z0,
               "z_final": self.z_final, "status": self.status, "outcome": self.outcome,
               "linear": self.linear, "max_real": self.max_real,
               "nonlinear_vs_linear": self.nonlinear_vs_linear()}
        for k, (name, v) in enumerate(self.criteria.items()):
            out[f"criterion_{k}"] = v
            out[f"criterion_{k}_applies"] = self.criteria_applies[name]
            out[f"criterion_{k}_name"] = np.array(name)
        return out

    def figure(self):
        """A matplotlib figure: outcome classes with the linear boundary and criteria."""
        from matplotlib.colors import ListedColormap
        from matplotlib.figure import Figure
        from matplotlib.patches import Patch

        fig = Figure(figsize=(12, 5), layout="constrained")
        ax1, ax2 = fig.subplots(1, 2, sharey=True)
        extent = [self.grid_a[0], self.grid_a[-1], self.grid_b[0], self.grid_b[-1]]
        colors = ["#4c9f70", "#d1495b", "#edae49", "#8d8d8d"]
        codes = np.zeros(self.shape)
        for k, c in enumerate(OUTCOMES):
            codes[self.outcome == c] = k
        ax1.imshow(codes.T, origin="lower", extent=extent, aspect="auto",
                   cmap=ListedColormap(colors), vmin=-0.5, vmax=3.5, interpolation="nearest")
        handles = [Patch(color=c, label=o) for c, o in zip(colors, OUTCOMES, strict=True)]
        ax1.set_title(f"{self.system_name}: outcome at t = {self.t_final:g}")
        lin = self.linear_stable().astype(float)
        lin[self.linear == NOT_AVAILABLE] = np.nan
        ax2.imshow(np.where(np.isnan(lin), 0.5, lin).T, origin="lower", extent=extent,
                   aspect="auto", cmap="RdYlGn", vmin=0, vmax=1, interpolation="nearest")
        ax2.set_title("computed linear stability (green: stable) and printed criteria")
        A, B = np.meshgrid(self.grid_a, self.grid_b, indexing="ij")
        for ax in (ax1, ax2):
            if self.shape[0] > 1 and self.shape[1] > 1 and np.nanmin(lin) != np.nanmax(lin):
                ax.contour(A, B, np.nan_to_num(lin, nan=0.0), levels=[0.5], colors="k",
                           linewidths=1.2)
            for k, v in enumerate(self.criteria.values()):
                if v.any() and not v.all():
                    ax.contour(A, B, v.astype(float), levels=[0.5], colors=["b", "m"][k % 2],
                               linestyles=["--", ":"][k % 2], linewidths=1.2)
            ax.set_xlabel(self.a_label)
        ax1.set_ylabel(self.b_label)
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="k", label="linear stability boundary"))
        for k, name in enumerate(self.criteria):
            handles.append(Line2D([], [], color=["b", "m"][k % 2], ls=["--", ":"][k % 2],
                                  label=f"printed: {name}"))
        fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize="small")
        return fig

    def save(self, out_dir: str | os.PathLike, stem: str = "stability_map") -> list[Path]:
        """Write ``<stem>.png``, ``.npz``, ``.csv`` and ``_summary.txt`` atomically."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        buf = io.BytesIO()
        self.figure().savefig(buf, format="png", dpi=110, metadata={"Software": None})
        paths.append(_write_atomic(out / f"{stem}.png", buf.getvalue()))
        buf = io.BytesIO()
        # allow_pickle is numpy's default; naming it keeps **arrays off that keyword (mypy)
        np.savez_compressed(buf, allow_pickle=True, **self.arrays())
        paths.append(_write_atomic(out / f"{stem}.npz", buf.getvalue()))
        paths.append(_write_atomic(out / f"{stem}.csv", self._csv().encode()))
        paths.append(_write_atomic(out / f"{stem}_summary.txt", self.summary().encode()))
        return paths

    def _csv(self) -> str:
        s = io.StringIO()
        w = csv.writer(s, lineterminator="\n")
        names = [f"{x}_final" for x in ("L1", "L2", "L3", "Gamma1", "Gamma2", "Gamma3")]
        w.writerow(["i", "j", "a", "b", "outcome", "status", "linear", "max_real",
                    *[f"criterion: {k}" for k in self.criteria], *names])
        for i in range(self.shape[0]):
            for j in range(self.shape[1]):
                w.writerow([i, j, repr(float(self.grid_a[i])), repr(float(self.grid_b[j])),
                            self.outcome[i, j], self.status[i, j],
                            _LINEAR_SHORT.get(self.linear[i, j], self.linear[i, j]),
                            repr(float(self.max_real[i, j])),
                            *[int(v[i, j]) for v in self.criteria.values()],
                            *[repr(float(x)) for x in self.z_final[i, j]]])
        return s.getvalue()


def _write_atomic(path: Path, data: bytes) -> Path:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def stability_map(system: MetriplecticSystem, family: str, grid_a: Sequence[float] | np.ndarray,
                  grid_b: Sequence[float] | np.ndarray, t_final: float, *, method: str = "rk4",
                  dt: float = 0.02, field_tol: float = 1e-6, align_tol: float = 1e-3,
                  linear_tol: float = 1e-8, threads: int = 2, chunk_size: int | None = None,
                  progress: Any = None, family_options: Mapping[str, float] | None = None,
                  **batch_options: Any) -> StabilityMap:
    """Integrate every cell of ``grid_a x grid_b`` of ``family`` and classify it.

    Parameters
    ----------
    system : MetriplecticSystem (the families are defined for the heavy top's state)
    family : ``"tilt_spin"`` or ``"equilibrium"`` (see the module docstring)
    grid_a, grid_b : 1-D increasing sequences
    t_final : integration time
    method, dt, threads, chunk_size, progress, batch_options : passed to
        :func:`rpgeom.batch.run.simulate_batch` (default RK4 with ``dt = 0.02``: the outcome
        class, not 1e-10 accuracy, is what a map needs; see benchmarks/bench_batch.py)
    field_tol : "converged" threshold on :math:`|f|` at ``t_final``
    align_tol : "upright" needs
        :math:`\\sqrt{\\Gamma_1^2+\\Gamma_2^2} <` align_tol :math:`|\\Gamma|`
    linear_tol : ``tol`` of the linear classification (as in ``linearize``)
    family_options : overrides of the family's defaults (e.g. ``{"gamma": 2.0}``)

    The result is deterministic: same inputs, same arrays (the batch is independent
    of threads and chunking).
    """
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r} (families: {', '.join(FAMILIES)})")
    if system.dim != 6:
        raise ValueError(f"the families are defined for 6-dimensional heavy-top states; "
                         f"{system.name} has dimension {system.dim}")
    fam = FAMILIES[family]
    opts = {**fam.defaults, **dict(family_options or {})}
    unknown = [k for k in opts if k not in fam.defaults]
    if unknown:
        raise ValueError(f"family {family!r} has no option {unknown[0]!r} "
                         f"(options: {', '.join(fam.defaults)})")
    ga = np.asarray(grid_a, dtype=float).ravel()
    gb = np.asarray(grid_b, dtype=float).ravel()
    if ga.size == 0 or gb.size == 0:
        raise ValueError("grids must not be empty")
    A, B = np.meshgrid(ga, gb, indexing="ij")
    z0, z_eq = fam.states(A.ravel(), B.ravel(), **opts)
    res = simulate_batch(system, z0, t_final, method=method, dt=dt, field_tol=field_tol,
                         threads=threads, chunk_size=chunk_size, progress=progress,
                         on_invalid="mark", **batch_options)
    zf = res.z_final
    g_perp = np.hypot(zf[:, 3], zf[:, 4])
    g_norm = np.linalg.norm(zf[:, 3:], axis=1)
    converged = res.status == CONVERGED
    upright = converged & (zf[:, 5] > 0) & (g_perp < align_tol * np.maximum(g_norm, 1e-300))
    outcome = np.full(zf.shape[0], INVALID, dtype="<U16")
    outcome[converged] = OTHER
    outcome[upright] = UPRIGHT
    outcome[res.status == NOT_CONVERGED] = NOT_CONV

    # linear stability: at z* (equilibrium family) or at the relaxed state (tilt_spin)
    at = z_eq if z_eq is not None else zf
    use = np.ones(zf.shape[0], dtype=bool) if z_eq is not None else converged.copy()
    if system.state_constraints:
        for f in system.constraint_functions:
            use &= np.asarray(f.map(at.shape[0])(at.T, res.params.T)).reshape(-1) > 0
    linear = np.full(zf.shape[0], NOT_AVAILABLE, dtype="<U60")
    max_real = np.full(zf.shape[0], np.nan)
    if use.any():
        cls, mr = linear_classification(system, at[use], res.params[use], tol=linear_tol)
        linear[use], max_real[use] = cls, mr
    printed = printed_criteria(system, at[:, 2], at[:, 5], res.params)
    crit = {k: np.where(use, v, False) for k, (v, _) in printed.items()}
    applies = {k: use & a for k, (_, a) in printed.items()}
    shape = (ga.size, gb.size)
    return StabilityMap(
        system_name=system.name, family=family, a_label=fam.a_label, b_label=fam.b_label,
        grid_a=ga, grid_b=gb, t_final=float(t_final), z0=z0.reshape(*shape, -1),
        z_final=zf.reshape(*shape, -1), status=res.status.reshape(shape),
        outcome=outcome.reshape(shape), linear=linear.reshape(shape),
        max_real=max_real.reshape(shape),
        criteria={k: v.reshape(shape) for k, v in crit.items()},
        criteria_applies={k: v.reshape(shape) for k, v in applies.items()},
        parameters=dict(system.parameters),
        options={"method": method, "dt": res.dt, "field_tol": field_tol,
                 "align_tol": align_tol, "linear_tol": linear_tol, **opts},
        timing={k: res.timing[k] for k in ("build_s", "compile_s", "run_s",
                                           "trajectories_per_s", "threads")})
