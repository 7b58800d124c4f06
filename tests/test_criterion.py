r"""Stability criteria in parameters (rpgeom.dynamics.criterion).

References, derived independently of the code:

* heavy top, sleeping tops (L3*, Γ3*) = (L, G), by hand (tests/test_certificate.py's
  docstring): the projected Hessian is positive definite iff C'(GL)·G·L > 0 and
  (I3 − I1)L² > I3²ξG; with the thesis's I3 = 2I1 and L, G, λ, ξ > 0 this is L² > 4GI1ξ for all
  three entropies — the thesis's linear criterion for C = λx, and its erratum for C = λ log x
  (printed: Γ3*(L3*)² > 4I1ξ). ``helpers.corrected_stable`` is the same criterion obtained from
  the eigenvalues of the linearization (tests/test_paper_formulas.py).
* rigid body, axis k: λ(I_k − I_i) > 0 for both i ≠ k.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy
from helpers import cached_system, corrected_stable

from rpgeom.dynamics.criterion import EquilibriumFamily, stability_criterion
from rpgeom.dynamics.stability import STABLE, linear_classification

ENTROPIES = ("linear", "log", "quadratic")


def _positive_form(rel):
    """``f > 0`` or ``f < 0`` as the expression that must be positive."""
    return rel.lhs - rel.rhs if isinstance(rel, sympy.StrictGreaterThan) else rel.rhs - rel.lhs


@pytest.mark.parametrize("entropy", ENTROPIES)
def test_heavy_top_reproduces_the_corrected_thesis_criterion(entropy):
    s = cached_system("heavy_top", entropy=entropy)
    crit = stability_criterion(s, s.families["equilibrium"],
                               positive=["L3^*", "Gamma3^*", "lam", "xi"],
                               substitute={"I3": "2*I1"})
    L, G = crit.family.coordinates
    I1, xi = (sym for sym in s.parameter_symbols if str(sym) in ("I1", "xi"))
    assert len(crit.conditions) == 1
    ratio = sympy.cancel(_positive_form(crit.conditions[0]) / (L**2 - 4 * G * I1 * xi))
    assert ratio.is_number and ratio > 0
    # the printed log criterion is not it: at (L, G) = (2, 3) it says stable, ours unstable
    printed = G * L**2 > 4 * I1 * xi
    at = {L: 2, G: 3, I1: 1, xi: 1}
    assert bool(printed.subs(at)) and not bool(crit.as_expr().subs(at))


@pytest.mark.parametrize("entropy", ENTROPIES)
def test_heavy_top_general_inertia_by_hand(entropy):
    s = cached_system("heavy_top", entropy=entropy)
    crit = stability_criterion(s, s.families["equilibrium"], positive=["L3^*", "Gamma3^*"])
    L, G = crit.family.coordinates
    I1, I3, xi, lam = s.parameter_symbols
    want = (I3 - I1) * L**2 - I3**2 * xi * G
    forms = [_positive_form(c) for c in crit.conditions if not isinstance(c, sympy.Ne)]
    assert any(sympy.cancel(f / want).is_number and sympy.cancel(f / want) > 0 for f in forms)
    others = [f for f in forms if not (sympy.cancel(f / want).is_number)]
    assert all(f.free_symbols <= {lam} for f in others)  # only λ > 0 (log, quadratic)


@pytest.mark.parametrize("entropy", ENTROPIES)
@pytest.mark.parametrize("i3", [2.0, 3.0, 0.7])
def test_energy_casimir_and_linear_stability_agree_off_the_boundary(entropy, i3):
    """At random sleeping tops the derived criterion and the spectrum of the Jacobian (an
    independent computation) agree: for this dissipation linear and nonlinear stability
    coincide off the boundary — also for I3 != 2 I1, where the Hamiltonian (gyroscopic)
    criterion L² > 4 I1 ξ G would differ (dissipation-induced instability)."""
    s = cached_system("heavy_top", entropy=entropy).with_parameters(I3=i3)
    crit = stability_criterion(s, s.families["equilibrium"])
    rng = np.random.default_rng(7)
    L, G = rng.uniform(-6, 6, 300), rng.uniform(-4, 4, 300)
    if entropy == "log":
        keep = L * G > 0.05
        L, G = L[keep], G[keep]
    z = np.zeros((L.size, 6))
    z[:, 2], z[:, 5] = L, G
    classes, _ = linear_classification(s, z)
    got = crit.holds({"L3^*": L, "Gamma3^*": G, **s.parameters})
    assert np.array_equal(got, classes == STABLE)
    if i3 == 2.0:
        want = [corrected_stable(entropy, a, b, 0.1, 1.0, 1.0) for a, b in zip(L, G, strict=True)]
        assert np.array_equal(got, want)


def test_printed_criteria_hook_against_the_derived_criterion():
    """The heavy top's hand-written hook: its linear criterion agrees with the derived one
    where the thesis states it (L3*, Γ3* > 0); its log criterion is the printed, wrong one."""
    for entropy, name in (("linear", "(L3*)^2 >= 4 G3* I1 xi"), ("log", "G3* (L3*)^2 > 4 I1 xi")):
        s = cached_system("heavy_top", entropy=entropy)
        crit = stability_criterion(s, s.families["equilibrium"])
        rng = np.random.default_rng(3)
        L, G = rng.uniform(0.1, 6, 400), rng.uniform(0.1, 4, 400)
        z = np.zeros((L.size, 6))
        z[:, 2], z[:, 5] = L, G
        hook, applies = s.criteria(s, z, np.tile(s.parameter_vector, (L.size, 1)))[name]
        ours = crit.holds({"L3^*": L, "Gamma3^*": G, **s.parameters})
        agree = np.array_equal(hook[applies], ours[applies])
        assert agree == (entropy == "linear")


@pytest.mark.parametrize("lam", [0.1, -0.1])
def test_rigid_body_axes_are_the_classical_extremes(lam):
    rb = cached_system("rigid_body")
    c = sympy.Symbol("c", real=True)
    i = sympy.symbols("I1 I2 I3")
    for k in range(3):
        point = [sympy.S.Zero] * 3
        point[k] = c
        crit = stability_criterion(rb, EquilibriumFamily(f"axis{k + 1}", (c,), tuple(point)))
        assert crit.genericity == (c,)
        for perm in ([1, 2, 3], [3, 1, 2], [2, 3, 1], [1, 3, 2]):
            values = {"lam": lam, **{str(s): v for s, v in zip(i, perm, strict=True)}}
            extreme = max(perm) if lam > 0 else min(perm)
            assert bool(crit.holds(values)) == (perm[k] == extreme)


def test_non_equilibrium_family_is_refused():
    s = cached_system("heavy_top", entropy="linear")
    a, b = sympy.symbols("a b", real=True)
    tilted = EquilibriumFamily("tilted", (a, b), (a, 0, b, 0, 0, 1))
    with pytest.raises(ValueError, match="not critical points"):
        stability_criterion(s, tilted)
    with pytest.raises(ValueError, match="no equilibria"):
        stability_criterion(s, s.families["tilt_spin"])


def test_latex_and_kirchhoff_family():
    s = cached_system("kirchhoff")
    a, b = sympy.symbols("a b", real=True)
    fam = EquilibriumFamily("axis3", (a, b), (0, 0, a, 0, 0, b))
    crit = stability_criterion(s, fam, positive=["a", "b"])
    assert crit.latex() and crit.conditions
    rng = np.random.default_rng(1)
    A, B = rng.uniform(0.2, 4, 60), rng.uniform(0.2, 4, 60)
    z = np.zeros((A.size, 6))
    z[:, 2], z[:, 5] = A, B
    classes, _ = linear_classification(s, z)
    assert np.array_equal(crit.holds({"a": A, "b": B, **s.parameters}), classes == STABLE)


def test_certified_map_cells_exact_and_consistent():
    """The map layer on a small grid (a stand-in map carrying what certify_cells reads): the
    exact per-cell verdicts equal helpers.corrected_stable off the boundary, the cell (4, 4)
    on L² = 4G is undecided, and a planted inconsistency is counted as a contradiction."""
    from types import SimpleNamespace

    from rpgeom.app.certified_map import certify_cells
    from rpgeom.app.stability_map import NOT_CONV

    s = cached_system("heavy_top", entropy="linear")
    ga, gb = np.array([1.0, 3.0, 4.0, 6.0]), np.array([0.5, 2.0, 4.0])
    want = np.array([[corrected_stable("linear", a, b, 0.1, 1.0, 1.0) for b in gb] for a in ga])
    linear = np.where(want, STABLE, "unstable").astype(object)
    linear[0, 0] = STABLE  # planted: (L, G) = (1, 0.5) is certified unstable
    fake = SimpleNamespace(at_equilibria=True, family="equilibrium", grid_a=ga, grid_b=gb,
                           linear=linear, returned=want, outcome=np.full(want.shape, "upright"))
    cells = certify_cells(s, fake)
    assert cells.verdict[2, 2] == "undecided"
    off = np.ones(want.shape, bool)
    off[2, 2] = False
    assert np.array_equal(cells.verdict[off] == "stable", want[off])
    assert cells.contradictions.sum() == 1 and cells.contradictions[0, 0]
    assert "contradictions with the linear classification: 1" in cells.summary()
    assert NOT_CONV not in fake.outcome
