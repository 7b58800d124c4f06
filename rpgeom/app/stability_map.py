r"""Stability maps: where trajectories of a two-parameter family of initial states end.

:func:`stability_map` integrates every cell of a grid ``grid_a x grid_b`` of initial
states of one of the system's families (:attr:`NumericModel.families
<rpgeom.dynamics.system.NumericModel.families>`, a
:class:`~rpgeom.dynamics.families.Family`) with :func:`rpgeom.simulate_batch`, classifies the
end state, computes the linear stability (:func:`rpgeom.dynamics.stability.linear_classification`,
the rule of :func:`~rpgeom.dynamics.stability.linearize`) and evaluates the system's printed
criteria (:attr:`~rpgeom.dynamics.system.NumericModel.criteria`) beside it. The map
knows nothing about any particular system; the heavy top's families and criteria are
described in its plug-in (``rpgeom_systems.heavy_top``).

Outcome classes
---------------
the family's ``target`` (the heavy top: ``"upright"``): converged (:math:`|f| <`
``field_tol``), ``aligned`` within ``align_tol`` and ``side > 0``; the family's ``other``
(``"inverted/other"``): converged elsewhere; ``"not_converged"``: still moving at
``t_final``; ``"invalid"``: left the domain, diverged, failed, entropy decreased (a
dissipation run with ``allow_indefinite=True``), or started outside the domain (e.g.
:math:`\Gamma\cdot L \le 0` for the heavy top's logarithmic entropy); the batch status of
every cell is kept beside its outcome. The gate of :mod:`rpgeom.dynamics.gate` applies.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, final

import numpy as np

from rpgeom.batch.result import CONVERGED, INTERRUPTED, NOT_CONVERGED
from rpgeom.batch.run import simulate_batch
from rpgeom.core.files import atomic_write_all
from rpgeom.dynamics.gate import admit_run
from rpgeom.dynamics.solvers import Solver, as_solver
from rpgeom.dynamics.stability import MARGINAL, STABLE, UNSTABLE, linear_classification

if TYPE_CHECKING:
    from rpgeom.dynamics.families import Family
    from rpgeom.dynamics.model import NumericModel

__all__ = ["StabilityMap", "stability_map", "printed_criteria", "family_of", "NOT_CONV",
           "INVALID", "NOT_AVAILABLE", "LINEAR_SHORT", "MAP_SUFFIXES"]

#: The files of a saved map: ``<stem>`` followed by each of these.
MAP_SUFFIXES = (".png", ".npz", ".csv", "_summary.txt")

NOT_CONV = "not_converged"
INVALID = "invalid"
NOT_AVAILABLE = "n/a"
#: Short names of the linear classes (tables, CSV).
LINEAR_SHORT = {STABLE: "stable", UNSTABLE: "unstable", MARGINAL: "marginal",
                NOT_AVAILABLE: NOT_AVAILABLE}


def printed_criteria(system: NumericModel, z: np.ndarray, p: np.ndarray | None = None
                     ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The system's printed linear-stability criteria at the equilibria ``z`` (``(N, n)``).

    Returns name -> (predicted_stable, applies) boolean arrays (see
    :data:`rpgeom.dynamics.families.Criteria`); ``{}`` if the system has none or none applies.
    """
    z = np.atleast_2d(np.asarray(z, dtype=float))
    if p is None:
        p = np.tile(system.parameter_vector, (z.shape[0], 1))
    criteria = getattr(system, "criteria", None)  # optional in the model protocol
    if criteria is None:
        return {}
    return criteria(system, z, np.atleast_2d(np.asarray(p, dtype=float)))


def family_of(system: NumericModel, name: str) -> Family:
    """The system's family ``name`` (a clear error if it has none or another name)."""
    families = getattr(system, "families", {})  # optional in the model protocol
    if not families:
        raise ValueError(f"system {system.name!r} defines no state families for stability "
                         "maps (its families)")
    if name not in families:
        raise ValueError(f"unknown family {name!r} (families of {system.name}: "
                         f"{', '.join(families)})")
    return families[name]


@final
@dataclass(frozen=True, eq=False)
class StabilityMap:
    """Result of :func:`stability_map`; every array has shape ``(len(grid_a), len(grid_b))``
    (``[..., n]`` for states), cell ``[i, j]`` being ``(grid_a[i], grid_b[j])``."""

    system_name: str
    family: str
    outcomes: tuple[str, ...]
    at_equilibria: bool
    returned: np.ndarray
    state_names: tuple[str, ...]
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
    entropy: str = ""  # the system's S, for titles

    @property
    def shape(self) -> tuple[int, int]:
        return (self.grid_a.size, self.grid_b.size)

    @property
    def completed(self) -> int:
        """Cells computed; an interrupted run leaves the others ``"interrupted"``."""
        return int(self.outcome.size - np.sum(self.status == INTERRUPTED))

    @property
    def complete(self) -> bool:
        return self.completed == self.outcome.size

    def fractions(self) -> dict[str, float]:
        """Fraction of the computed cells per outcome class (sums to 1; unfinished cells of
        an interrupted run are no outcome and not counted)."""
        total = max(self.completed, 1)
        return {c: float(np.sum(self.outcome == c)) / total for c in self.outcomes}

    def linear_stable(self) -> np.ndarray:
        return self.linear == STABLE

    def linear_available(self) -> np.ndarray:
        """Cells where the linear stability was computed (inside the domain, relaxed)."""
        return self.linear != NOT_AVAILABLE

    def nonlinear_vs_linear(self) -> np.ndarray:
        """Cells where the outcome and the linear stability disagree.

        Linearized at the family's equilibria (e.g. the heavy top's ``"equilibrium"``):
        linearly stable at z* but the perturbed start did not relax back to an aligned
        equilibrium on the same side (the family's ``aligned`` and ``side``), or not stable
        but it did. Linearized at the relaxed state (e.g. ``"tilt_spin"``): relaxed but the
        relaxed state is not linearly stable. Cells still moving at ``t_final`` are
        undecided and never counted.
        """
        relaxed = np.isin(self.outcome, self.outcomes[:2])
        if self.at_equilibria:
            decided = (self.outcome != NOT_CONV) & (self.status != INTERRUPTED)
            return decided & (self.linear != NOT_AVAILABLE) & (self.linear_stable()
                                                               != self.returned)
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
        if not self.complete:
            lines.insert(0, f"INTERRUPTED after {self.completed} of {self.outcome.size} cells: "
                            "a partial map; unfinished cells are not counted below")
        for k, v in self.fractions().items():
            lines.append(f"  {k:16s} {v:.6f}  ({int(np.sum(self.outcome == k))} cells)")
        lines.append("linear stability (cells):")
        for k in (STABLE, UNSTABLE, MARGINAL, NOT_AVAILABLE):
            lines.append(f"  {LINEAR_SHORT[k]:16s} {int(np.sum(self.linear == k))}")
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
               f"linear {LINEAR_SHORT.get(self.linear[i, j], self.linear[i, j])}"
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

    def figure(self) -> Any:
        """A matplotlib figure: outcome classes with the linear boundary and criteria.

        See :func:`rpgeom.app.plotting.stability_map_figure`.
        """
        from rpgeom.app.plotting import stability_map_figure

        return stability_map_figure(self)

    def save(self, out_dir: str | os.PathLike, stem: str = "stability_map") -> list[Path]:
        """Write ``<stem>.png``, ``.npz``, ``.csv`` and ``_summary.txt`` atomically."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        fig = self.figure()

        def png(handle: IO[bytes]) -> None:
            fig.savefig(handle, format="png", dpi=110, metadata={"Software": None})

        def npz(handle: IO[bytes]) -> None:
            # allow_pickle is numpy's default; naming it keeps **arrays off that keyword (mypy)
            np.savez_compressed(handle, allow_pickle=True, **self.arrays())

        contents = (png, npz, self._csv(), self.summary())
        files: dict[Path, Any] = {out / f"{stem}{x}": c
                                  for x, c in zip(MAP_SUFFIXES, contents, strict=True)}
        atomic_write_all(files)
        return list(files)

    def _csv(self) -> str:
        s = io.StringIO()
        w = csv.writer(s, lineterminator="\n")
        names = [f"{x}_final" for x in self.state_names]
        w.writerow(["i", "j", "a", "b", "outcome", "status", "linear", "max_real",
                    *[f"criterion: {k}" for k in self.criteria], *names])
        for i in range(self.shape[0]):
            for j in range(self.shape[1]):
                w.writerow([i, j, repr(float(self.grid_a[i])), repr(float(self.grid_b[j])),
                            self.outcome[i, j], self.status[i, j],
                            LINEAR_SHORT.get(self.linear[i, j], self.linear[i, j]),
                            repr(float(self.max_real[i, j])),
                            *[int(v[i, j]) for v in self.criteria.values()],
                            *[repr(float(x)) for x in self.z_final[i, j]]])
        return s.getvalue()


def stability_map(system: NumericModel, family: str, grid_a: Sequence[float] | np.ndarray,
                  grid_b: Sequence[float] | np.ndarray, t_final: float,
                  solver: Solver | str | None = None, *, method: str | None = None,
                  dt: float | None = None, allow_indefinite: bool = False,
                  field_tol: float = 1e-6, align_tol: float = 1e-3,
                  linear_tol: float = 1e-8, threads: int = 2, chunk_size: int | None = None,
                  progress: Any = None, family_options: Mapping[str, float] | None = None,
                  **batch_options: Any) -> StabilityMap:
    """Integrate every cell of ``grid_a x grid_b`` of ``family`` and classify it.

    Parameters
    ----------
    system : NumericModel
        Must define ``family`` in its ``families``.
    family : str
        A key of ``system.families`` (the heavy top: ``"tilt_spin"``, ``"equilibrium"``).
    grid_a, grid_b : 1-D increasing sequences
    t_final : float
        Integration time.
    solver : Solver or str, optional
        A batch solver (default ``RK4(dt=0.02)``: the outcome class, not 1e-10 accuracy, is
        what a map needs; see benchmarks/bench_batch.py); ``method``/``dt`` its keyword
        spelling.
    allow_indefinite : bool
        Run although the dissipation is proven indefinite (:mod:`rpgeom.dynamics.gate`).
    threads, chunk_size, progress, batch_options
        Passed to :func:`rpgeom.simulate_batch`.
    field_tol : float
        "converged" threshold on :math:`|f|` at ``t_final``.
    align_tol : float
        Relative tolerance of the family's ``aligned`` test.
    linear_tol : float
        ``tol`` of the linear classification (as in ``linearize``).
    family_options : mapping, optional
        Overrides of the family's defaults (e.g. ``{"gamma": 2.0}``).

    Returns
    -------
    StabilityMap
        Deterministic: same inputs, same arrays (the batch is independent of threads and
        chunking).
    """
    if solver is not None and (method is not None or dt is not None):
        raise ValueError("give either solver or method/dt, not both")
    # the map's default step is 0.02 (a coarser step than a batch's: outcomes, not digits)
    default_dt = None if isinstance(solver, Solver) else 0.02
    run_with = as_solver(solver if solver is not None else method, default="rk4",
                         dt=dt if dt is not None else default_dt)
    admit_run(system, "stability_map", allow_indefinite)
    fam = family_of(system, family)
    ga = np.asarray(grid_a, dtype=float).ravel()
    gb = np.asarray(grid_b, dtype=float).ravel()
    if ga.size == 0 or gb.size == 0:
        raise ValueError("grids must not be empty")
    A, B = np.meshgrid(ga, gb, indexing="ij")
    z0, z_eq, opts = fam.build(A.ravel(), B.ravel(), family_options)
    res = simulate_batch(system, z0, t_final, run_with, field_tol=field_tol,
                         threads=threads, chunk_size=chunk_size, progress=progress,
                         on_invalid="mark", allow_indefinite=allow_indefinite, **batch_options)
    zf = res.z_final
    converged = res.status == CONVERGED
    aligned = fam.aligned(zf, align_tol)
    outcome = np.full(zf.shape[0], INVALID, dtype="<U16")
    outcome[converged] = fam.other
    outcome[converged & (fam.side(zf) > 0) & aligned] = fam.target
    outcome[res.status == NOT_CONVERGED] = NOT_CONV
    outcome[res.status == INTERRUPTED] = INTERRUPTED  # no outcome: never counted
    returned = converged & aligned & (fam.side(zf) == fam.side(z0))
    # linear stability: at the family's equilibria, or at the relaxed end states
    at = z_eq if z_eq is not None else zf
    use = (np.ones(zf.shape[0], dtype=bool) if z_eq is not None else converged.copy()) & (
        res.status != INTERRUPTED)
    for f in system.constraint_functions:
        use &= np.asarray(f.map(at.shape[0])(at.T, res.params.T)).reshape(-1) > 0
    linear = np.full(zf.shape[0], NOT_AVAILABLE, dtype="<U60")
    max_real = np.full(zf.shape[0], np.nan)
    if use.any():
        linear[use], max_real[use] = linear_classification(system, at[use], res.params[use],
                                                           tol=linear_tol)
    printed = printed_criteria(system, at, res.params)
    shape = (ga.size, gb.size)

    def grid(v: np.ndarray) -> np.ndarray:
        return v.reshape(*shape, *v.shape[1:])

    return StabilityMap(
        system_name=system.name, family=family, outcomes=(fam.target, fam.other, NOT_CONV,
                                                          INVALID),
        at_equilibria=z_eq is not None, returned=grid(returned),
        state_names=tuple(system.state_names), a_label=fam.a_label, b_label=fam.b_label,
        grid_a=ga, grid_b=gb, t_final=float(t_final), z0=grid(z0), z_final=grid(zf),
        status=grid(res.status), outcome=grid(outcome), linear=grid(linear),
        max_real=grid(max_real),
        criteria={k: grid(np.where(use, v, False)) for k, (v, _) in printed.items()},
        criteria_applies={k: grid(use & a) for k, (_, a) in printed.items()},
        parameters=dict(system.parameters), entropy=str(getattr(system, "entropy", None) or ""),
        options={"method": run_with.name, "dt": res.dt, "field_tol": field_tol,
                 "align_tol": align_tol, "linear_tol": linear_tol, **opts},
        timing={k: res.timing[k] for k in ("build_s", "compile_s", "run_s",
                                           "trajectories_per_s", "threads")})
