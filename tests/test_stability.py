r"""The paper's heavy-top scenarios: relaxation, the relaxed state, its linearization.

The paper states initial conditions as Γ(0) and L(0); rpgeom's state is (L1, L2, L3, Γ1, Γ2, Γ3).
I1 = 1, I3 = 2, ξ = 1 throughout.

The relaxed state is computed independently from the invariants of the flow: at an
equilibrium with L1 = L2 = Γ1 = Γ2 = 0, |Γ|² = Γ3² and H = L3²/(2I3) + ξΓ3, so

    Γ3* = ±|Γ(0)|,   L3* = ±√(2I3(H(0) − ξΓ3*)),

four candidates. The invariants do not pick one (Γ·L is driven, not kept); the flow does.
The paper assumes the upright branch L3*, Γ3* > 0. That is what happens in every scenario but
one: for C = λx²/2, λ = 0.1, L(0) = (1, 0, 2.8), Γ(0) = (1, 0, 4.2) the upright candidate
(L3*, Γ3*) = (3.06, 4.32) violates (L3*)² > 4Γ3*I1ξ, so it is unstable; the top falls and
relaxes to the hanging state (L3*, Γ3*) = (−6.63, −4.32), which is stable.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import (
    cached_system,
    corrected_ab,
    corrected_stable,
    match_multiset,
    paper_ab_linear,
    paper_ab_log,
)

from rpgeom.dynamics.stability import STABLE, UNSTABLE

I1, I3, XI = 1.0, 2.0, 1.0

#: (λ, C, L(0), Γ(0), branch = (sign L3*, sign Γ3*) the flow reaches)
SCENARIOS = [
    (0.1, "linear", (1, 0, 4.2), (1, 0, 2.8), (1, 1)),
    (1.0, "linear", (.5, 0, 5.2), (.3, 0, 3), (1, 1)),
    (0.1, "log", (1, 0, 4.2), (1, 0, 2.8), (1, 1)),
    (1.0, "log", (.5, 0, 5.2), (.3, 0, 3), (1, 1)),
    (0.1, "quadratic", (1, 0, 4.2), (1, 0, 2.8), (1, 1)),
    (0.1, "quadratic", (1, 0, 2.8), (1, 0, 4.2), (-1, -1)),
    (1.0, "quadratic", (.5, 0, 5.2), (.3, 0, 3), (1, 1)),
]
IDS = [f"{c}-lam{lam}-L{L[0]}_{L[2]}-G{G[0]}_{G[2]}" for lam, c, L, G, _ in SCENARIOS]


def system_for(entropy, lam):
    return cached_system("heavy_top", entropy=entropy, lam=lam, I1=I1, I3=I3, xi=XI)


def candidates(L0, G0):
    """(L3*, Γ3*) consistent with H and |Γ|² of the initial state, by hand."""
    L0, G0 = np.asarray(L0, float), np.asarray(G0, float)
    h0 = (L0[0] ** 2 / I1 + L0[1] ** 2 / I1 + L0[2] ** 2 / I3) / 2 + XI * G0[2]
    out = {}
    for sg in (1, -1):
        g3 = sg * float(np.linalg.norm(G0))
        l3sq = 2 * I3 * (h0 - XI * g3)
        if l3sq > 0:
            for sl in (1, -1):
                out[(sl, sg)] = (sl * math.sqrt(l3sq), g3)
    return out


def entropy_of(entropy, lam, x):
    return {"linear": lam * x, "log": lam * math.log(x), "quadratic": lam * x**2 / 2}[entropy]


@pytest.fixture(scope="module")
def relaxed():
    out = {}
    for lam, c, L0, G0, _ in SCENARIOS:
        system = system_for(c, lam)
        out[(lam, c, L0, G0)] = system.relax([*L0, *G0])
    return out


@pytest.mark.parametrize("lam,entropy,L0,G0,branch", SCENARIOS, ids=IDS)
def test_relaxed_state_from_invariants(relaxed, lam, entropy, L0, G0, branch):
    eq = relaxed[(lam, entropy, L0, G0)]
    assert eq.converged, eq.message
    z = eq.z
    assert np.all(np.abs(z[[0, 1, 3, 4]]) < 1e-9)
    cands = candidates(L0, G0)
    l3, g3 = cands[branch]
    assert z[2] == pytest.approx(l3, rel=1e-9)
    assert z[5] == pytest.approx(g3, rel=1e-9)
    assert abs(z[5]) == pytest.approx(np.linalg.norm(G0), rel=1e-10)
    # the reached branch is the only candidate at that point
    assert sum(np.hypot(z[2] - a, z[5] - b) < 1e-6 for a, b in cands.values()) == 1
    # entropy grew (S = C(Γ·L) with Γ·L* = L3*Γ3*)
    x0 = float(np.dot(L0, G0))
    assert entropy_of(entropy, lam, l3 * g3) >= entropy_of(entropy, lam, x0)


def test_fallen_top_by_second_integrator():
    """The fallen-top scenario by the implicit midpoint rule (second method): the trajectory
    itself ends at the hanging state, H and |Γ|² kept to rounding."""
    system = system_for("quadratic", 0.1)
    z0 = [1, 0, 2.8, 1, 0, 4.2]
    traj = system.simulate(z0, 80.0, method="midpoint", dt=0.01, n_out=80)
    assert traj.ok, traj.message
    l3, g3 = candidates((1, 0, 2.8), (1, 0, 4.2))[(-1, -1)]
    np.testing.assert_allclose(traj.final, [0, 0, l3, 0, 0, g3], atol=1e-6)
    assert traj.drift("H", relative=True) < 1e-12
    # the upright candidate is an equilibrium but linearly unstable
    up = candidates((1, 0, 2.8), (1, 0, 4.2))[(1, 1)]
    assert up[0] ** 2 < 4 * up[1] * I1 * XI
    lin = system.linearize([0, 0, up[0], 0, 0, up[1]])
    assert lin.classification == UNSTABLE


@pytest.mark.parametrize("lam,entropy,L0,G0,branch", SCENARIOS, ids=IDS)
def test_linearization_at_relaxed_state(relaxed, lam, entropy, L0, G0, branch):
    system = system_for(entropy, lam)
    l3, g3 = candidates(L0, G0)[branch]
    eq = relaxed[(lam, entropy, L0, G0)]
    lin = system.linearize(eq.z)
    scale = max(1.0, float(np.abs(lin.eigenvalues).max()))
    zeros = [e for e in lin.eigenvalues if abs(e) <= 1e-9 * scale]
    nonzero = [e for e in lin.eigenvalues if abs(e) > 1e-9 * scale]
    assert len(zeros) == 2 and lin.expected_zeros == 2
    want = STABLE if corrected_stable(entropy, l3, g3, lam, I1, XI) else UNSTABLE
    assert want == STABLE  # every scenario relaxes to a stable state
    assert lin.classification == want
    # I3 = 2 I1: the nonzero eigenvalues are A, A, B, B
    a, b = corrected_ab(entropy, l3, g3, lam, I1, XI)
    assert match_multiset(nonzero, [a, a, b, b], 0) < 1e-7 * scale
    if entropy == "linear":  # the paper's formula, as printed
        pa, pb = paper_ab_linear(l3, g3, lam, I1, XI)
        assert match_multiset(nonzero, [pa, pa, pb, pb], 0) < 1e-7 * scale
    if entropy == "log":  # the printed formula is off (see test_paper_formulas)
        pa, pb = paper_ab_log(l3, g3, lam, I1, XI)
        assert match_multiset(nonzero, [pa, pa, pb, pb], 0) > 0.1


def test_structurally_zero_eigenvalues_are_shown_as_zero():
    """At a relaxed heavy top the gradients of H and |Gamma|^2 are left null vectors of the
    Jacobian: two eigenvalues are zero by structure and are shown as 0, not as rounding."""
    from rpgeom import systems

    top = systems.get("heavy_top")
    lin = top.linearize(top.relax([1, 0, 4.2, 1, 0, 2.8]).z)
    shown = lin.structural_eigenvalues()
    assert lin.expected_zeros == len(top.conserved) == 2
    assert int(np.sum(shown == 0)) == 2
    moved = shown != lin.eigenvalues
    assert np.all(np.abs(lin.eigenvalues[moved]) <= lin.tolerance)  # only rounding removed
    np.testing.assert_array_equal(shown[shown != 0], lin.eigenvalues[shown != 0])
