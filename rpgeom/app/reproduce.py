"""``rpgeom reproduce``: regenerate and check the results of the source thesis.

Everything the thesis computes is recomputed here: the so3 and heavy_top curvature
components and brackets, the seven heavy-top figures (same parameters and initial
states as the captions and text), the eigenvalues at the equilibrium actually
reached and at the thesis' nominal equilibrium, compared with the printed values.
The printed values below are the thesis' *claims*; they are compared against, never
used to steer a computation.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rpgeom import algebras
from rpgeom.app.plotting import greek, map_title
from rpgeom.core.files import atomic_write_all
from rpgeom.geometry.connection import ContravariantLeviCivita
from rpgeom.geometry.metric import EuclideanMetric
from rpgeom.geometry.poisson import LiePoisson

__all__ = ["SCENARIOS", "ERRATA", "reproduce"]


@dataclass(frozen=True)
class Scenario:
    figure: int
    entropy: str
    lam: float
    L0: tuple[float, float, float]
    G0: tuple[float, float, float]
    printed_eigenvalues: tuple[complex, ...] | None
    nominal: tuple[float, float] | None  # (L3*, Gamma3*) the thesis evaluates at, if stated
    note: str = ""

    @property
    def z0(self) -> list[float]:
        return [*self.L0, *self.G0]


# I1 = 1, I3 = 2, xi = 1 throughout the thesis.
SCENARIOS = (
    Scenario(1, "linear", 0.1, (1, 0, 4.2), (1, 0, 2.8),
             (-.38 + 1.76j, -.38 - 1.76j, -.38 + 1.76j, -.38 - 1.76j, 0, 0), (5.0, 3.0),
             "eigenvalues stated 'with initial conditions such that L* ≈ 5, Γ* ≈ 3'"),
    Scenario(2, "linear", 1.0, (.5, 0, 5.2), (.3, 0, 3),
             (-7.03, -7.03, -.46, -.46, 0, 0), (5.0, 3.0),
             "eigenvalues stated for λ = 1 at the same nominal L* ≈ 5, Γ* ≈ 3"),
    Scenario(3, "log", 1.0, (.5, 0, 5.2), (.3, 0, 3),
             (-.25 + 2j, -.25 + 2j, -.25 + 2j, -.25 + 2j, 0, 0), (5.2, 3.0),
             "printed as four equal values -0.25 + 2i (conjugates missing); "
             "'relaxes to Γ3* ≈ 3.0 and L3* ≈ 5.2'"),
    Scenario(4, "log", 0.1, (1, 0, 4.2), (1, 0, 2.8),
             (-.025 + 1.67j, -.025 + 1.67j, -.025 - 1.67j, -.025 - 1.67j, 0, 0), None,
             "no equilibrium stated"),
    Scenario(5, "quadratic", 0.1, (1, 0, 4.2), (1, 0, 2.8),
             (-8.31, -8.31, -.21, -.21, 0, 0), None, "no equilibrium stated"),
    Scenario(6, "quadratic", 0.1, (1, 0, 2.8), (1, 0, 4.2), None, None,
             "the thesis' example of a state that does not relax upright"),
    Scenario(7, "quadratic", 1.0, (.5, 0, 5.2), (.3, 0, 3),
             (-11.85, -11.85, -.317, -.317, 0, 0), None, "no equilibrium stated"),
)

ERRATA = (
    ("Hamiltonians", "Both Hamiltonians print L^i/I_i where (L^i)^2/I_i is meant; the printed "
     "equations of motion follow from the squared form, which rpgeom uses."),
    ("entropy argument", "The entropy is printed as S = C(Γ·ω) but the equations of motion use "
     "C'(Γ·L); Γ·L is the Casimir, and rpgeom uses S = C(Γ·L)."),
    ("metric compatibility", "The coordinate form of metric compatibility prints ∂g^{jk}/∂z^j; "
     "the correct derivative index is a: J^{ia}∂_a g^{jk} = g^{ka}Γ^{ij}_a + g^{ja}Γ^{ik}_a."),
    ("curvature sign", "With R(α,β)γ = D_αD_βγ − D_βD_αγ − D_[α,β]γ and (F,K;G,N) = "
     "g(R(dF,dK)dG,dN) literally, so3 gives R^{1212} = −1/4; the stated +1/4 (and the heavy-top "
     "list) hold for the opposite global sign, which rpgeom adopts: R^{ijkl} = R^{ijl}_a g^{ak}."),
    ("factor 1/4", "The metriplectic bracket of so3 and of the heavy top is "
     "1/4(|ω|²δ_ij − ω_iω_j); the thesis drops the 1/4 (absorbed into C). rpgeom's systems use a "
     "dissipation scale 4 so that their equations are the printed ones."),
    ("invariants of the relaxed state", "Γ·L is not conserved (it is the entropy's argument and "
     "grows); the relaxed state is fixed by H and |Γ|² only."),
    ("log-entropy eigenvalues", "For C = λ log x the printed eigenvalue formula has 16Γ*I1³ξ "
     "under the root where 16(Γ*)³I1³ξ is meant, i.e. A, B = (−λ ∓ √(λ² − 4I1²(L*)² + "
     "16Γ*I1³ξ))/(4I1²); the printed one is right only when (Γ*)² = 1. At the equilibrium the "
     "thesis' own λ = 1 scenario reaches (L* = 5.242151, Γ* = 3.014963) it gives −0.25 ± 2.5448i "
     "where the linearization gives −0.25 ± 1.9475i (each twice)."),
    ("log-entropy stability criterion", "The printed criterion Γ*(L*)² > 4I1ξ follows from the "
     "misprinted formula; the correct one (λ > 0) is (L3*)² > 4Γ3*I1ξ, the same as for C = λx. "
     "Counterexample: I1 = ξ = 1, I3 = 2, λ = 0.1, L* = Γ* = 2: the printed criterion holds "
     "(8 > 4) but (L*)² = 4 < 8 and the eigenvalue (−0.1 + √16.01)/4 = +0.9753 > 0: unstable."),
    ("linear criterion at equality", "For C = λx the printed criterion (L*)² ≥ 4Γ*I1ξ must be "
     "strict: at equality an eigenvalue pair is 0 and the equilibrium is only marginal."),
    ("eigenvalue claims", "The printed eigenvalues of figures 1 and 2 hold at the nominal "
     "equilibrium (5, 3), not at the state the stated initial conditions relax to; figure 3 "
     "prints four equal values −0.25 + 2i (conjugates missing); figure 7 (C = λx²/2, λ = 1) "
     "prints the eigenvalues of λ = 0.1; see the table above for the deviations."),
)


def _match(printed: tuple[complex, ...], ours: np.ndarray) -> list[dict[str, Any]]:
    r"""Pair printed and computed eigenvalues by optimal assignment; deviations.

    The pairing minimises :math:`\sum |\lambda_\text{printed} - \lambda_\text{computed}|`
    (:func:`scipy.optimize.linear_sum_assignment`), each distance taken up to conjugation:
    a real matrix has conjugate pairs and the thesis sometimes prints a pair twice without
    conjugating (figure 3). A nonzero printed value gets the relative deviation
    :math:`|p - q|/|p|`; a printed 0 the absolute deviation :math:`|q|` (never a percentage).
    """
    from scipy.optimize import linear_sum_assignment

    comp = np.asarray(ours, dtype=complex)
    pr = np.asarray(sorted(printed, key=lambda c: (c.real, abs(c.imag))), dtype=complex)
    cost = np.minimum(np.abs(pr[:, None] - comp[None, :]),
                      np.abs(pr[:, None] - comp[None, :].conj()))
    rows_i, cols_i = linear_sum_assignment(cost)
    rows = []
    for i, k in zip(rows_i, cols_i, strict=True):
        p, q = complex(pr[i]), complex(comp[k])
        if abs(p - q.conjugate()) < abs(p - q):
            q = q.conjugate()
        entry: dict[str, Any] = {"printed": [p.real, p.imag], "computed": [q.real, q.imag]}
        if p != 0:
            entry["relative_deviation"] = abs(p - q) / abs(p)
        else:
            entry["absolute_deviation"] = abs(q)
        rows.append(entry)
    return rows


def _ev_list(ev: np.ndarray) -> list[list[float]]:
    return [[float(e.real), float(e.imag)] for e in ev]


def curvature_section() -> dict[str, Any]:
    """so3 and heavy_top curvature components (1-based, exact strings) and brackets."""
    out: dict[str, Any] = {}
    for name in ("so3", "heavy_top"):
        p = LiePoisson(algebras.get(name))
        curv = ContravariantLeviCivita(p, EuclideanMetric(p.dim)).curvature()
        comps = curv.components()
        out[name] = {
            "components": [{"index": [i + 1 for i in k], "value": str(v)}
                           for k, v in sorted(comps.items())],
            "nonzero": len(comps),
            "independent_components": curv.independent_components(),
            "only_L_indices": all(max(k) < 3 for k in comps),
            "checks": {c.name: c.holds for c in (curv.check_bianchi_first(),
                                                 curv.check_pair_symmetry())},
        }
    return out


MAP_RANGES = {"L3": (0.25, 8.0), "Gamma3": (0.25, 5.0)}
# λ per entropy: λ = 1 for C = λx and λ log x (relaxation rates ~0.5 and ~0.25: settled
# by t = 100), λ = 0.1 for C = λx²/2 (its effective rate λ Γ·L is already large).
MAP_LAMBDA = {"linear": 1.0, "log": 1.0, "quadratic": 0.1}
MAP_T_FINAL = 100.0


def maps_section(out: Path, resolution: int, tick: Callable[[], Any] = lambda: None
                 ) -> list[dict[str, Any]]:
    """One stability map per entropy: equilibria (0,0,L3*,0,0,Γ3*) perturbed, over a grid.

    Each cell is integrated (RK4, dt = 0.02) to t = 100 and its end state classified; the
    linear stability at z* and the thesis' printed criteria are drawn beside it.
    """
    from rpgeom import systems
    from rpgeom.app.stability_map import stability_map

    rows = []
    ga = np.linspace(*MAP_RANGES["L3"], resolution)
    gb = np.linspace(*MAP_RANGES["Gamma3"], resolution)
    for entropy in ("linear", "log", "quadratic"):
        sysm = systems.get("heavy_top", entropy=entropy, lam=MAP_LAMBDA[entropy])
        smap = stability_map(sysm, "equilibrium", ga, gb, MAP_T_FINAL, progress=False)
        stem = f"map_{entropy}"
        files = smap.save(out, stem)
        if not smap.complete:  # the saved map says it is partial; no report from it
            raise KeyboardInterrupt(f"interrupted in {stem}")
        disagree = {k: int(v.sum()) for k, v in smap.criterion_disagreements().items()}
        rows.append({"entropy": entropy, "lam": MAP_LAMBDA[entropy], "shape": list(smap.shape),
                     "t_final": MAP_T_FINAL, "fractions": smap.fractions(),
                     "nonlinear_vs_linear_disagreements": int(smap.nonlinear_vs_linear().sum()),
                     "printed_criterion_disagreements": disagree,
                     "files": [p.name for p in files], "summary": smap.summary(),
                     "title": map_title(smap)})
        tick()
    return rows


def reproduce(out_dir: Any = "rpgeom-results", *, t_final: float = 200.0, n_out: int = 2000,
              progress: bool = True, figures: bool = True,
              map_resolution: int = 96) -> dict[str, Any]:
    """Regenerate the thesis' results into ``out_dir``; returns the report dictionary.

    Writes ``figure<N>.png`` (six state panels), ``figure<N>_invariants.png``, one
    stability map per entropy (``map_<entropy>.png/.npz/.csv/_summary.txt``, skipped
    with ``map_resolution=0``), ``report.json`` and ``report.md``. Deterministic for
    fixed arguments.
    """
    from tqdm import tqdm

    from rpgeom import systems
    from rpgeom.app.plotting import plot_invariants, plot_states

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report: dict[str, Any] = {"parameters": {"I1": 1.0, "I3": 2.0, "xi": 1.0},
                              "t_final": t_final, "curvature": curvature_section()}
    base = systems.get("heavy_top")
    report["bracket"] = {
        "heavy_top_matrix_L_block": [[str(base.bracket.matrix()[i, j]) for j in range(3)]
                                     for i in range(3)],
        "equations": {n: str(e) for n, e in zip(base.state_names, base.equations, strict=True)},
    }
    rows = []
    bar = tqdm(total=len(SCENARIOS) + (3 if map_resolution > 0 else 0), desc="rpgeom reproduce",
               disable=not progress, unit="step")
    for sc in SCENARIOS:
        sysm = systems.get("heavy_top", entropy=sc.entropy, lam=sc.lam)
        traj = sysm.simulate(sc.z0, t_final, n_out=n_out)
        entry: dict[str, Any] = {
            "figure": sc.figure, "entropy": sc.entropy, "lam": sc.lam, "z0": sc.z0,
            "note": sc.note, "status": traj.status, "final": traj.final.tolist(),
            "max_abs_drift": traj.max_drifts(), "entropy_monotone": traj.entropy_monotone(),
        }
        if figures:
            title = (f"Figure {sc.figure}: C {sc.entropy}, λ = {sc.lam:g}, "
                     f"L(0) = {sc.L0}, Γ(0) = {sc.G0}")
            plot_states(traj, out / f"figure{sc.figure}.png", title, log_time=True)
            plot_invariants(traj, out / f"figure{sc.figure}_invariants.png", title,
                            log_time=True)
            entry["files"] = [f"figure{sc.figure}.png", f"figure{sc.figure}_invariants.png"]
        eq = sysm.relax(sc.z0)
        entry["relaxed"] = {"converged": eq.converged, "z": eq.z.tolist(), "message": eq.message,
                            "upright": bool(eq.converged and eq.z[5] > 0)}
        if eq.converged:
            lin = sysm.linearize(eq.z)
            entry["relaxed"]["eigenvalues"] = _ev_list(lin.structural_eigenvalues())
            entry["relaxed"]["classification"] = lin.classification
            if sc.printed_eigenvalues:
                entry["printed_vs_relaxed"] = _match(sc.printed_eigenvalues, lin.eigenvalues)
        if sc.nominal and sc.printed_eigenvalues:
            zn = [0, 0, sc.nominal[0], 0, 0, sc.nominal[1]]
            lin_n = sysm.linearize(zn)
            entry["nominal"] = {"L3": sc.nominal[0], "Gamma3": sc.nominal[1],
                                "eigenvalues": _ev_list(lin_n.structural_eigenvalues())}
            entry["printed_vs_nominal"] = _match(sc.printed_eigenvalues, lin_n.eigenvalues)
        entry["printed_eigenvalues"] = (None if sc.printed_eigenvalues is None else
                                        [[c.real, c.imag] for c in map(complex,
                                                                        sc.printed_eigenvalues)])
        entry["verdict"] = _verdict(entry)
        rows.append(entry)
        bar.update(1)
    report["figures"] = rows
    if map_resolution > 0:
        report["maps"] = maps_section(out, map_resolution, lambda: bar.update(1))
    bar.close()
    report["errata"] = [{"topic": t, "text": x} for t, x in ERRATA]
    atomic_write_all({out / "report.json": json.dumps(report, indent=2, sort_keys=True) + "\n",
                      out / "report.md": _markdown(report)})
    return report


def _worst(rows: list[dict[str, Any]]) -> float:
    """The largest relative deviation (printed zeros, compared absolutely, are left out)."""
    return max((r["relative_deviation"] for r in rows if "relative_deviation" in r),
               default=0.0)


def _verdict(e: dict[str, Any]) -> str:
    tol = 0.05  # the thesis prints two or three significant digits
    if "printed_vs_relaxed" not in e:
        if e["printed_eigenvalues"] is None:
            return ("no eigenvalues printed; relaxed state " +
                    ("upright" if e["relaxed"].get("upright") else "NOT upright (Γ3* < 0)")
                    if e["relaxed"]["converged"] else "did not relax")
        return "relaxation did not converge: printed eigenvalues not checked"
    at_relaxed = _worst(e["printed_vs_relaxed"])
    at_nominal = _worst(e["printed_vs_nominal"]) if "printed_vs_nominal" in e else None
    if at_relaxed <= tol:
        return f"agrees at the reached equilibrium (worst deviation {at_relaxed:.1%})"
    if at_nominal is not None and at_nominal <= tol:
        return (f"DISAGREES at the reached equilibrium (worst {at_relaxed:.1%}) but agrees at "
                f"the thesis' nominal equilibrium ({at_nominal:.1%}): the printed values were "
                "evaluated at an approximate equilibrium, not the one this state relaxes to")
    extra = "" if at_nominal is None else f", {at_nominal:.1%} at the nominal equilibrium"
    return (f"DISAGREES (worst deviation {at_relaxed:.1%} at the reached equilibrium{extra}); "
            "likely an error in the printed values")


def _fmt(c: list[float]) -> str:
    re, im = c
    return f"{re:.4g}" if abs(im) < 1e-9 else f"{re:.4g}{'+' if im >= 0 else '-'}{abs(im):.4g}i"


def _pair_text(x: dict[str, Any]) -> str:
    dev = (f"{x['relative_deviation']:.1%}" if "relative_deviation" in x
           else f"|λ| = {x['absolute_deviation']:.2g}")
    return f"{_fmt(x['printed'])} ↔ {_fmt(x['computed'])} ({dev})"


def _markdown(r: dict[str, Any]) -> str:
    lines = ["# rpgeom reproduction of the metriplectic heavy top thesis", "",
             f"Parameters I1 = 1, I3 = 2, ξ = 1; t ∈ [0, {r['t_final']:g}]; CVODES rtol 1e-10.",
             "", "## Curvature (Euclidean metric, 4-bracket convention "
             "R^{ijkl} = R^{ijl}_a g^{ak})", ""]
    for name, c in r["curvature"].items():
        comp = ", ".join(f"R^{''.join(map(str, x['index']))} = {x['value']}"
                         for x in c["components"])
        lines += [f"- **{name}**: {c['nonzero']} nonzero components, {c['independent_components']} "
                  f"symmetry orbits, only L indices: {c['only_L_indices']}. {comp}", ""]
    lines += ["## Figures and eigenvalues", "",
              "| fig | C | λ | status | relaxed (L3*, Γ3*) | eigenvalues at relaxed state "
              "| printed | verdict |",
              "|---|---|---|---|---|---|---|---|"]
    for e in r["figures"]:
        z = e["relaxed"]["z"]
        ev = ", ".join(_fmt(x) for x in e["relaxed"].get("eigenvalues", []))
        pr = ", ".join(_fmt(x) for x in e["printed_eigenvalues"] or []) or "—"
        lines.append(f"| {e['figure']} | {e['entropy']} | {e['lam']:g} | {e['status']} | "
                     f"({z[2]:.5g}, {z[5]:.5g}) | {ev} | {pr} | {e['verdict']} |")
    lines += ["", "Printed and computed eigenvalues are paired by optimal assignment (minimal "
              "total distance, up to conjugation; scipy's linear_sum_assignment). Deviations are "
              "relative, |printed − computed| / |printed|; a printed 0 is compared absolutely.",
              ""]
    for e in r["figures"]:
        for key, where in (("printed_vs_relaxed", "reached"), ("printed_vs_nominal", "nominal")):
            if key in e:
                pairs = "; ".join(_pair_text(x) for x in e[key])
                lines.append(f"- figure {e['figure']}, at the {where} equilibrium: {pairs}")
    lines += ["", "Where a nominal equilibrium is stated, eigenvalues there:", ""]
    for e in r["figures"]:
        if "nominal" in e:
            ev = ", ".join(_fmt(x) for x in e["nominal"]["eigenvalues"])
            lines.append(f"- figure {e['figure']}: at (L3*, Γ3*) = ({e['nominal']['L3']}, "
                         f"{e['nominal']['Gamma3']}): {ev}")
    if r.get("maps"):
        lines += ["", f"## Stability maps (t = {MAP_T_FINAL:g}; equilibria perturbed, "
                  "see map_*.png)", ""]
        for m in r["maps"]:
            fr = ", ".join(f"{k} {v:.1%}" for k, v in m["fractions"].items())
            crit = ", ".join(f"{greek(k)}: {v} cells"
                             for k, v in m["printed_criterion_disagreements"].items())
            lines += [f"- **{m['title']}**, "
                      f"({m['shape'][0]}×{m['shape'][1]}): {fr}; nonlinear "
                      f"outcome vs linear stability disagree in "
                      f"{m['nonlinear_vs_linear_disagreements']} cells"
                      + (f"; printed criteria disagree with the computed linear stability: {crit}"
                         if crit else "")]
    lines += ["", "## Errata", ""] + [f"- **{x['topic']}**: {x['text']}" for x in r["errata"]]
    return "\n".join(lines) + "\n"
