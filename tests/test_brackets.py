"""4-brackets and the metriplectic bracket.

Expected values: the paper's (F,G) = ¼(|ω|²δ_ij − ω_iω_j) F_{L^i} G_{L^j} for the heavy top and the
rigid body (with the ¼ the paper drops), the Kulkarni–Nomizu product of δ with itself,
Ṡ = (S,S) = ¼ C'² (|ω|²|Γ|² − (ω·Γ)²) ≥ 0, and the eigenvalues of ¼(|ω|²I − ωω^T).
"""

from __future__ import annotations

import itertools
import random

import numpy as np
import pytest
import sympy
from helpers import delta

from rpgeom import (
    ContravariantLeviCivita,
    CurvatureFourBracket,
    EuclideanMetric,
    FourBracket,
    KillingMetric,
    KulkarniNomizuBracket,
    LiePoisson,
    MetriplecticBracket,
)
from rpgeom.algebras import get
from rpgeom.testing import assert_metriplectic

Q = sympy.Rational(1, 4)


def _curvature(name):
    alg = get(name)
    return ContravariantLeviCivita(LiePoisson(alg), EuclideanMetric(alg.dim)).curvature()


def _generic(name, coords):
    return sympy.Function(name)(*coords)


def _grad(f, coords):
    return [sympy.diff(f, z) for z in coords]


# -- four-brackets ---------------------------------------------------------------------------------
def test_four_bracket_on_coordinates_is_the_tensor():
    curv = _curvature("so3")
    fb = CurvatureFourBracket(curv)
    l = fb.coords
    for i, j, k, m in itertools.product(range(3), repeat=4):
        assert fb(l[i], l[j], l[k], l[m]) == Q * (
            delta(i, k) * delta(j, m) - delta(i, m) * delta(j, k)
        )


def test_so3_four_bracket_generic_functions():
    """(F,K;G,N) = ¼(⟨dF,dG⟩⟨dK,dN⟩ − ⟨dF,dN⟩⟨dK,dG⟩) for so3 + Euclidean."""
    fb = CurvatureFourBracket(_curvature("so3"))
    l = fb.coords
    f, k, g, n = (_generic(s, l) for s in "FKGN")
    df, dk, dg, dn = (_grad(h, l) for h in (f, k, g, n))

    def dot(a, b):
        return sum(x * y for x, y in zip(a, b, strict=True))

    expected = Q * (dot(df, dg) * dot(dk, dn) - dot(df, dn) * dot(dk, dg))
    assert sympy.expand(fb(f, k, g, n) - expected) == 0
    # sectional-curvature-like: (F,K;F,K) = ¼(|dF|²|dK|² − ⟨dF,dK⟩²) ≥ 0
    assert sympy.expand(fb(f, k, f, k) - Q * (dot(df, df) * dot(dk, dk) - dot(df, dk) ** 2)) == 0


def test_four_bracket_symmetries_heavy_top_polynomials():
    fb = CurvatureFourBracket(_curvature("heavy_top"))
    z = fb.coords
    f = z[0] ** 2 + z[3] * z[1]
    k = z[1] * z[2] - z[5]
    g = z[2] ** 3 + z[0] * z[4]
    n = z[0] * z[1] * z[2] + z[3]
    v = fb(f, k, g, n)
    assert v != 0
    assert sympy.expand(v + fb(k, f, g, n)) == 0
    assert sympy.expand(v + fb(f, k, n, g)) == 0
    assert sympy.expand(v - fb(g, n, f, k)) == 0


def test_four_bracket_dense_tensor():
    curv = _curvature("so3")
    assert CurvatureFourBracket(curv).four_tensor() == curv.four_tensor()


def test_kulkarni_nomizu_of_delta_is_eight_times_so3_curvature():
    """δ ⊙ δ = 2(δ^{ik}δ^{jl} − δ^{il}δ^{jk}) = 8 · ¼(δ^{ik}δ^{jl} − δ^{il}δ^{jk})."""
    curv = _curvature("so3")
    coords = curv.coords
    kn = KulkarniNomizuBracket(sympy.eye(3), sympy.eye(3), coords)
    assert kn.components() == {idx: 8 * v for idx, v in curv.components().items()}
    f, k, g, n = (_generic(s, coords) for s in "FKGN")
    assert sympy.expand(kn(f, k, g, n) - 8 * CurvatureFourBracket(curv)(f, k, g, n)) == 0


def test_kulkarni_nomizu_is_an_algebraic_curvature_tensor():
    rng = random.Random(3)
    n = 4

    def sym():
        a = sympy.Matrix(n, n, lambda i, j: sympy.Rational(rng.randint(-4, 4), rng.randint(1, 3)))
        return a + a.T

    sigma, mu = sym(), sym()
    coords = sympy.symbols("x0:4")
    t = KulkarniNomizuBracket(sigma, mu, coords).components()
    swapped = KulkarniNomizuBracket(mu, sigma, coords).components()
    assert t == swapped
    for i, j, k, l in itertools.product(range(n), repeat=4):
        v = t.get((i, j, k, l), 0)
        # definition by hand
        assert v == (
            sigma[i, k] * mu[j, l]
            - sigma[i, l] * mu[j, k]
            + mu[i, k] * sigma[j, l]
            - mu[i, l] * sigma[j, k]
        )
        assert v == -t.get((j, i, k, l), 0) == -t.get((i, j, l, k), 0) == t.get((k, l, i, j), 0)
        assert v + t.get((j, k, i, l), 0) + t.get((k, i, j, l), 0) == 0  # algebraic Bianchi


def test_bianchi_V_curvature_is_minus_half_delta_kulkarni_nomizu():
    """Constant curvature −1: R = −½ δ ⊙ δ."""
    curv = _curvature("bianchi_V")
    kn = KulkarniNomizuBracket(sympy.eye(3), sympy.eye(3), curv.coords)
    assert curv.components() == {
        idx: -sympy.Rational(1, 2) * v for idx, v in kn.components().items()
    }


def test_kulkarni_nomizu_errors():
    coords = sympy.symbols("x0:3")
    with pytest.raises(ValueError, match="not symmetric"):
        KulkarniNomizuBracket(sympy.Matrix([[1, 2, 0], [0, 1, 0], [0, 0, 1]]), sympy.eye(3), coords)
    with pytest.raises(ValueError, match="3x3"):
        KulkarniNomizuBracket(sympy.eye(2), sympy.eye(3), coords)


# -- the metriplectic bracket ----------------------------------------------------------------------
I1, I2, I3, XI = sympy.symbols("I1 I2 I3 xi", positive=True)


def _heavy_top_metriplectic():
    curv = _curvature("heavy_top")
    z = curv.coords
    h = (z[0] ** 2 / I1 + z[1] ** 2 / I1 + z[2] ** 2 / I3) / 2 + XI * z[5]
    return MetriplecticBracket(curv, h), z


def _rigid_body_matrix(omega, n_total):
    w2 = sum(w**2 for w in omega)
    m = sympy.zeros(n_total, n_total)
    for i, j in itertools.product(range(3), repeat=2):
        m[i, j] = Q * (w2 * delta(i, j) - omega[i] * omega[j])
    return m


def test_heavy_top_metriplectic_bracket_is_the_papers():
    """(F,G) = ¼(|ω|²δ_ij − ω_iω_j) F_{L^i} G_{L^j}, ω = ∂H/∂L = (L1/I1, L2/I1, L3/I3)."""
    mb, z = _heavy_top_metriplectic()
    omega = [z[0] / I1, z[1] / I1, z[2] / I3]
    expected = _rigid_body_matrix(omega, 6)
    assert (mb.matrix() - expected).applyfunc(sympy.cancel).is_zero_matrix
    f, g = _generic("F", z), _generic("G", z)
    df, dg = _grad(f, z), _grad(g, z)
    paper = sum(expected[i, j] * df[i] * dg[j] for i in range(3) for j in range(3))
    assert sympy.cancel(mb(f, g) - paper) == 0


def test_rigid_body_metriplectic_bracket():
    curv = _curvature("so3")
    l = curv.coords
    h = sum(l[i] ** 2 / s for i, s in enumerate((I1, I2, I3))) / 2
    mb = MetriplecticBracket(curv, h)
    omega = [l[0] / I1, l[1] / I2, l[2] / I3]
    assert (mb.matrix() - _rigid_body_matrix(omega, 3)).applyfunc(sympy.cancel).is_zero_matrix
    assert_metriplectic(mb, points=[[1, 2, 3], [-1, 0.5, 2]], parameters={I1: 1, I2: 2, I3: 3})


def test_metriplectic_symmetric_kernel_and_semidefinite():
    mb, z = _heavy_top_metriplectic()
    assert mb.check_symmetric().holds
    assert mb.check_kernel().holds
    f = _generic("F", z)
    assert sympy.cancel(mb(f, mb.hamiltonian)) == 0  # (F, H) = 0 for every F
    rng = np.random.default_rng(0)
    points = rng.normal(size=(5, 6)).tolist()
    params = {I1: 1.0, I3: 2.0, XI: 1.0}
    assert mb.check_positive_semidefinite(points, params).holds
    assert_metriplectic(mb, points=points, parameters=params)
    # eigenvalues of ¼(|ω|²I − ωω^T) on L: ¼|ω|² twice, 0 along ω; the Γ block is zero
    assert mb.signature([1, 2, 3, 1, 1, 1], params) == (2, 0, 4)


def test_entropy_production_is_nonnegative():
    """S = C(Γ·L): Ṡ = (S,S) = ¼ C'(Γ·L)² (|ω|²|Γ|² − (ω·Γ)²) ≥ 0 (paper, with the ¼)."""
    mb, z = _heavy_top_metriplectic()
    big_l, gam = z[:3], z[3:]
    x = sum(a * b for a, b in zip(big_l, gam, strict=True))
    c = sympy.Function("C")
    s = c(x)
    omega = [z[0] / I1, z[1] / I1, z[2] / I3]
    w2 = sum(w**2 for w in omega)
    g2 = sum(g**2 for g in gam)
    wg = sum(w * g for w, g in zip(omega, gam, strict=True))
    cprime = sympy.diff(s, z[0]) / gam[0]  # chain rule: ∂S/∂L1 = C'(Γ·L) Γ1
    expected = Q * cprime**2 * (w2 * g2 - wg**2)
    assert sympy.cancel(sympy.expand(mb(s, s) - expected)) == 0


def test_killing_metric_bracket_is_negative_and_fails_the_psd_check():
    """With g = K = −2δ the 4-tensor is −2× the Euclidean one: M = −½(|ω|²I − ωω^T);
    at L = (1, 2, 3), I = 1 the smallest eigenvalue is −½|L|² = −7."""
    alg = get("so3")
    curv = ContravariantLeviCivita(LiePoisson(alg), KillingMetric(alg)).curvature()
    l = curv.coords
    mb = MetriplecticBracket(curv, sum(x**2 for x in l) / 2)
    res = mb.check_positive_semidefinite([[1, 2, 3]])
    assert not res.holds
    assert res.residuals[(0,)] == pytest.approx(-7.0)
    with pytest.raises(AssertionError, match=r"positive semi-definite: fails at index \(0,\)"):
        assert_metriplectic(mb, points=[[1, 2, 3]])
    assert (
        mb.check_symmetric().holds and mb.check_kernel().holds
    )  # still symmetric with H in the kernel


class _Lopsided(FourBracket):
    """T^{0010} = 1 only: not antisymmetric, so M is neither symmetric nor annihilates dH."""

    def __init__(self, coords):
        self.coords = tuple(coords)

    def components(self):
        return {(0, 0, 1, 0): sympy.Integer(1)}


def test_asymmetric_four_bracket_fails_with_first_residual():
    """M^{ik} = T^{ijkl}H_jH_l: only M^{01} = H_0², so M − M^T has first residual (0,1) = H_0²."""
    x, y = sympy.symbols("x y", real=True)
    h = x**2 + y
    mb = MetriplecticBracket(_Lopsided((x, y)), h)
    assert mb.matrix() == sympy.Matrix([[0, 4 * x**2], [0, 0]])
    sym = mb.check_symmetric()
    assert sym.residuals == {(0, 1): 4 * x**2, (1, 0): -4 * x**2}
    assert mb.check_kernel().residuals == {(0,): 4 * x**2}
    with pytest.raises(
        AssertionError, match=r"symmetric: fails at index \(0, 1\) .*residual 4\*x\*\*2"
    ):
        assert_metriplectic(mb)


def test_metriplectic_requires_a_bracket():
    with pytest.raises(TypeError, match="Curvature or a 4-bracket"):
        MetriplecticBracket(object(), 0)


def test_metriplectic_with_kulkarni_nomizu_bracket():
    """(F,G) built from δ ⊙ δ is 8 × the so3 curvature one."""
    curv = _curvature("so3")
    l = curv.coords
    h = sum(l[i] ** 2 / s for i, s in enumerate((I1, I2, I3))) / 2
    a = MetriplecticBracket(curv, h).matrix()
    b = MetriplecticBracket(KulkarniNomizuBracket(sympy.eye(3), sympy.eye(3), l), h).matrix()
    assert (b - 8 * a).applyfunc(sympy.cancel).is_zero_matrix
