r"""Certified basins on a level set (rpgeom.dynamics.basin, rpgeom.dynamics.level_path).

Hand derivation, heavy top, C = λx (λ = 1), I1 = 1, I3 = 2, ξ = 1, z* = (0, 0, 5, 0, 0, 3):
the level set is H = 25/4 + 3 = 37/4, |Γ|² = 9. Critical points of x = Γ·L on it:

* sleeping tops: Γ3 = ±3, L3² = 2I3(h − ξΓ3) = 25 or 49, so x = ±15, ±21;
* tilted tops (circles, Γ⊥ ≠ 0): from Γ = μω, L = μξe3 + 2νΓ one gets
  L = k(I1Γ1, I1Γ2, I3Γ3) with k² = ξ/((I3 − I1)Γ3) = 1/Γ3, and H = h gives
  6Γ3² − 37Γ3 + 18 = 0; the root Γ3 = (37 − √937)/12 ∈ (0, 3) is real, with
  x = ±(9 + Γ3²)/√Γ3 ≈ ±12.722; the other root (> 3, so |Γ⊥|² < 0) is a complex critical
  point whose value ≈ ±17.15 the eliminant also has (a superset: harmless).

So S_crit = (9 + g²)/√g, g = (37 − √937)/12: the saddle between the upright top and the fall.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import cached_system

from rpgeom.dynamics.basin import basin

Z_STAR = [0, 0, 5, 0, 0, 3]


@pytest.fixture(scope="module")
def top():
    return cached_system("heavy_top", entropy="linear").with_parameters(lam=1.0)


@pytest.fixture(scope="module")
def upright(top):
    return basin(top, Z_STAR)


def on_level_set(theta, l1):
    """Γ = 3(sin θ, 0, cos θ), L = (l1, 0, L3) with L3 > 0 from H = 37/4 (exactly on Σ up to
    rounding)."""
    g3 = 3 * math.cos(theta)
    l3 = math.sqrt(2 * 2 * (37 / 4 - l1**2 / 2 - g3))
    return np.array([l1, 0.0, l3, 3 * math.sin(theta), 0.0, g3])


def test_critical_values_by_hand(upright):
    g = (37 - math.sqrt(937)) / 12
    assert float(upright.p_crit) == pytest.approx((9 + g * g) / math.sqrt(g), rel=1e-11)
    assert upright.s_crit == pytest.approx(float(upright.p_crit))  # S = λx, λ = 1
    roots = sorted(float(a) for a, b in upright.critical_values)
    spurious = (9 + ((37 + math.sqrt(937)) / 12) ** 2) / math.sqrt((37 + math.sqrt(937)) / 12)
    want = sorted([-21, -15, 15, 21, -spurious, spurious,
                   -(9 + g * g) / math.sqrt(g), (9 + g * g) / math.sqrt(g)])
    assert np.allclose(roots, want, rtol=1e-9)
    assert upright.p_star == 15


@pytest.mark.parametrize("theta,l1", [(0.3, 0.2), (0.45, -0.3), (0.5, 0.5)])
def test_certified_states_relax_to_the_equilibrium(top, upright, theta, l1):
    z0 = on_level_set(theta, l1)
    member = upright.contains(z0)
    assert member.certified, member.reason
    traj = top.simulate(z0, 60.0)
    assert np.allclose(traj.final, Z_STAR, atol=1e-5)


def test_below_the_saddle_is_not_certified(top, upright):
    z0 = on_level_set(1.4, 0.0)  # x = Γ·L well below S_crit
    assert float(z0[3:] @ z0[:3]) < float(upright.p_crit)
    member = upright.contains(z0)
    assert not member.certified and "S_crit" in member.reason


def test_off_the_level_set_is_not_certified(upright):
    z0 = on_level_set(0.3, 0.2)
    z0[2] += 1e-3
    member = upright.contains(z0)
    assert not member.certified and "not on the level set" in member.reason


def test_unstable_equilibrium_has_no_basin(top):
    with pytest.raises(ValueError, match="not exactly certified stable"):
        basin(top, [0, 0, 3, 0, 0, 3])


def test_compactness_test():
    """The bounded-level-set test: the heavy top's invariants bound Γ, then L; a hyperbolic
    invariant bounds nothing (hand check)."""
    import sympy

    from rpgeom.dynamics.basin import _compact

    L1, L2, L3, G1, G2, G3 = sympy.symbols("L1 L2 L3 G1 G2 G3")
    h = (L1**2 + L2**2) / 2 + L3**2 / 4 + G3
    c = G1**2 + G2**2 + G3**2
    assert _compact([h, c], [L1, L2, L3, G1, G2, G3])
    assert not _compact([h], [L1, L2, L3, G1, G2, G3])
    assert not _compact([L1**2 - L2**2], [L1, L2])
