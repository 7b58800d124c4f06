r"""The certified layer of a stability map (``rpgeom map --certify``).

For a family whose cells are equilibria :math:`z^*(a, b)` (the heavy top's ``"equilibrium"``),
the energy–Casimir criterion of the family (:func:`rpgeom.dynamics.criterion.stability_criterion`)
is evaluated **exactly** at every cell — the grid values and parameters read as the decimals
they print, the conditions in rational arithmetic — so each cell is certified

* ``stable``: the projected Hessian is positive definite (Lyapunov stable);
* ``unstable``: it is not, and :math:`\det P \ne 0` (a negative direction exists);
* ``undecided``: on the analytic boundary :math:`\det P = 0` or where the level set is
  singular (a genericity factor vanishes).

The boundary drawn is the zero set of the criterion's ``boundary`` polynomial. Two logical
consistency checks against the map's sampled linear classification must give zero cells (a
contradiction is a bug in one of them): a certified-stable cell that is linearly *unstable*
(an eigenvalue with Re > 0 contradicts Lyapunov stability), and a certified-unstable cell that
is linearly asymptotically stable on its level set (nearby states of higher entropy could not
converge). The sampled outcome of the perturbed start (``returned``) is compared and reported,
but it is not a contradiction: the perturbation is finite and leaves the level set of
:math:`z^*`.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any, final

import numpy as np
import sympy

from rpgeom.app.stability_map import NOT_CONV
from rpgeom.dynamics.criterion import Criterion, stability_criterion
from rpgeom.dynamics.stability import STABLE, UNSTABLE

if TYPE_CHECKING:
    from rpgeom.app.stability_map import StabilityMap
    from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["CertifiedCells", "certify_cells"]


@final
@dataclass(frozen=True, eq=False)
class CertifiedCells:
    """Per cell ``verdict`` (``"stable"``/``"unstable"``/``"undecided"``, shape of the map) and
    the consistency counts of the module docstring."""

    criterion: Criterion
    verdict: np.ndarray
    contradictions: np.ndarray
    returned: np.ndarray
    converged: np.ndarray

    def summary(self) -> str:
        n = self.verdict.size
        count = {w: int(np.sum(self.verdict == w)) for w in ("stable", "unstable", "undecided")}
        stable = self.verdict == "stable"
        lines = [f"certified (energy–Casimir, exact per cell): criterion {self.criterion.latex()}",
                 *(f"  {w:16s} {c} cells ({c / n:.4f})" for w, c in count.items()),
                 f"contradictions with the linear classification: {int(self.contradictions.sum())}",
                 f"sampled: {int(self.returned.sum())} cells returned ({self.returned.mean():.4f});"
                 f" certified stable but converged elsewhere (a finite perturbation): "
                 f"{int(np.sum(stable & ~self.returned & self.converged))}, not converged by "
                 f"t_final: {int(np.sum(stable & ~self.converged))}; certified unstable but "
                 f"returned: {int(np.sum((self.verdict == 'unstable') & self.returned))}"]
        return "\n".join(lines) + "\n"


def _exact(x: float) -> Fraction:
    return Fraction(repr(float(x)))


def certify_cells(system: MetriplecticSystem, smap: StabilityMap) -> CertifiedCells:
    """The certified layer of ``smap`` (a map of ``system``); see the module docstring."""
    if not smap.at_equilibria:
        raise ValueError(f"family {smap.family!r} is not a family of equilibria: the certified "
                         "layer needs cells that are equilibria (e.g. 'equilibrium')")
    crit = stability_criterion(system, system.families[smap.family])
    a_sym, b_sym = crit.family.coordinates
    values: dict[Any, Any] = {s: _exact(system.parameters[str(s)])
                              for s in system.parameter_symbols}
    A = np.array([[_exact(a)] * smap.grid_b.size for a in smap.grid_a], dtype=object)
    B = np.array([[_exact(b) for b in smap.grid_b]] * smap.grid_a.size, dtype=object)
    syms = [a_sym, b_sym, *values]
    args = [A, B, *values.values()]

    fargs: list[Any] = [np.asarray(A, float), np.asarray(B, float),
                        *map(float, values.values())]

    def exact(expr: Any) -> np.ndarray:
        r"""The value of ``expr`` per cell, exact where its sign matters: the expanded
        polynomial is evaluated in floats with the rounding bound
        :math:`10^{-12}\,\tilde p(|x|)` (:math:`\tilde p`: absolute coefficients; the
        bound dwarfs the float error of evaluation and of reading the decimals), and cells
        within the bound of 0 are evaluated again in Fractions."""
        poly = sympy.Poly(sympy.expand(expr), *syms)
        value = sympy.lambdify(syms, poly.as_expr(), modules="numpy")
        bound = sympy.lambdify(syms, sum((abs(c) * sympy.Mul(*(x**k for x, k in zip(
            syms, m, strict=True))) for m, c in poly.terms()), sympy.S.Zero), modules="numpy")
        approx = np.broadcast_to(np.asarray(value(*fargs), dtype=np.float64), A.shape)
        absolute = [np.abs(x) for x in fargs]
        margin = np.broadcast_to(np.asarray(bound(*absolute), dtype=np.float64), A.shape)
        margin = margin * 1e-12
        out = np.sign(approx).astype(object)
        near = np.abs(approx) <= margin
        if near.any():
            fn = sympy.lambdify(syms, poly.as_expr(), modules="numpy")
            sub = [a[near] if isinstance(a, np.ndarray) else a for a in args]
            out[near] = np.asarray(fn(*sub), dtype=object)
        return out

    stable = np.ones(A.shape, dtype=bool)
    # the conditions are products of integer polynomials (factor_list), so Fractions in give
    # exact Fractions out: every comparison below is exact
    for cond in crit.conditions:
        lhs = exact(cond.lhs - cond.rhs)
        if isinstance(cond, sympy.StrictGreaterThan):
            stable &= (lhs > 0).astype(bool)
        elif isinstance(cond, sympy.StrictLessThan):
            stable &= (lhs < 0).astype(bool)
        else:
            stable &= (lhs != 0).astype(bool)
    degenerate = exact(crit.boundary) == 0
    for g in crit.genericity:
        degenerate |= exact(g) == 0
    verdict = np.where(stable, "stable", np.where(degenerate, "undecided", "unstable"))
    contra = (stable & (smap.linear == UNSTABLE)) | ((verdict == "unstable")
                                                     & (smap.linear == STABLE))
    return CertifiedCells(crit, verdict, contra, np.asarray(smap.returned, bool),
                          smap.outcome != NOT_CONV)
