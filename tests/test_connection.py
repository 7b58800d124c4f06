"""The contravariant Levi-Civita connection: Christoffel symbols and their defining identities.

Independent checks: the Euclidean Lie–Poisson formula Γ^{ij}_k = ½(c^{ij}_k − c^{jk}_i + c^{ki}_j)
by a hand loop; Γ = ½c for ad-invariant metrics; torsion-freeness and metric
compatibility (which determine the connection uniquely) on the fast and the general
path; the fast path against the general symbolic path; and, for non-constant
metrics, the invariant identities D_αβ − D_βα = [α, β] and
J♯(α)[g(β, γ)] = g(D_αβ, γ) + g(β, D_αγ) for polynomial 1-forms, with the Koszul
bracket implemented here from its definition.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import sympy
from helpers import (
    METRIC_KINDS,
    GivenConnection,
    algebra,
    algebra_params,
    connection,
    eps,
    general_path_params,
    hand_christoffel_euclidean,
)

from rpgeom import (
    ConstantMetric,
    ContravariantConnection,
    ContravariantLeviCivita,
    EuclideanMetric,
    KillingMetric,
    LiePoisson,
    MetricField,
    PoissonTensor,
)
from rpgeom.algebras import get
from rpgeom.geometry.poisson import PoissonStructure
from rpgeom.testing import assert_metric_compatible, assert_torsion_free

HALF = sympy.Rational(1, 2)


def _nonzero(arr) -> dict:
    return {tuple(int(i) for i in idx): arr[idx] for idx in np.ndindex(arr.shape) if arr[idx] != 0}


# -- exact values --------------------------------------------------------------------------------
def test_so3_euclidean_christoffel():
    """c^{ij}_k = −ε_ijk is totally antisymmetric, so Γ^{ij}_k = ½c^{ij}_k = −½ε_ijk."""
    conn = ContravariantLeviCivita(LiePoisson(get("so3")), EuclideanMetric(3))
    gam = conn.christoffel()
    assert gam.shape == (3, 3, 3)
    for i, j, k in itertools.product(range(3), repeat=3):
        assert gam[i, j, k] == -HALF * eps(i, j, k)
    assert gam[0, 1, 2] == -HALF  # index order [i, j, k] = Γ^{ij}_k


@pytest.mark.parametrize("sign", [-1, 1])
@pytest.mark.parametrize("k", algebra_params())
def test_euclidean_christoffel_matches_hand_loop(k, sign):
    alg = algebra(k)
    lp = LiePoisson(alg, sign=sign)
    conn = ContravariantLeviCivita(lp, EuclideanMetric(alg.dim))
    assert conn.uses_fast_path
    assert _nonzero(conn.christoffel_array()) == hand_christoffel_euclidean(
        lp.coefficients(), alg.dim
    )


@pytest.mark.parametrize(
    "name,metric",
    [
        ("so3", "killing"),
        ("sl2", "killing"),
        ("bianchi_VIII", "killing"),
        ("su2", "killing"),
        ("so4", "killing"),
        ("so4", "euclidean"),
        ("so5", "euclidean"),
    ],
)
def test_ad_invariant_metric_gives_half_the_structure_constants(name, metric):
    """For an ad-invariant metric (the paper: Killing metric) Γ^{ij}_k = ½ c^{ij}_k."""
    alg = get("so", n=int(name[2])) if name in ("so4", "so5") else get(name)
    lp = LiePoisson(alg)
    g = KillingMetric(alg) if metric == "killing" else EuclideanMetric(alg.dim)
    conn = ContravariantLeviCivita(lp, g)
    expected = {kk: HALF * v for kk, v in lp.coefficients().items()}
    assert _nonzero(conn.christoffel_array()) == expected


@pytest.mark.parametrize("name", ["so3", "heavy_top", "bianchi_IV"])
def test_christoffel_is_invariant_under_metric_scaling(name):
    alg = get(name)
    n = alg.dim
    g = sympy.Matrix(n, n, lambda i, j: 2 if i == j else (HALF if abs(i - j) == 1 else 0))
    a = ContravariantLeviCivita(LiePoisson(alg), ConstantMetric(g))
    b = ContravariantLeviCivita(LiePoisson(alg), ConstantMetric(3 * g))
    assert (a.christoffel_array() == b.christoffel_array()).all()


def test_sign_flips_christoffel():
    alg = get("heavy_top")
    g = ConstantMetric(
        sympy.Matrix(6, 6, lambda i, j: 1 if i == j else (HALF if abs(i - j) == 1 else 0))
    )
    a = ContravariantLeviCivita(LiePoisson(alg), g).christoffel_array()
    b = ContravariantLeviCivita(LiePoisson(alg, sign=1), g).christoffel_array()
    assert (a == -b).all()


# -- defining identities, every algebra, three metrics ---------------------------------------------
@pytest.mark.parametrize("metric_kind", METRIC_KINDS)
@pytest.mark.parametrize("k", algebra_params())
def test_torsion_free_and_metric_compatible_fast(k, metric_kind):
    conn = connection(k, metric_kind)
    assert conn.uses_fast_path
    assert conn.check_torsion_free().holds
    assert conn.check_metric_compatibility().holds
    assert_torsion_free(conn)
    assert_metric_compatible(conn)


@pytest.mark.parametrize("k,metric_kind", general_path_params(6))  # indefinite thinned
def test_general_path_identities_and_agreement(k, metric_kind):
    slow = connection(k, metric_kind, fast=False)
    assert not slow.uses_fast_path
    assert slow.check_torsion_free().holds
    assert slow.check_metric_compatibility().holds
    fast = connection(k, metric_kind)
    assert fast.christoffel() == slow.christoffel()


def test_uses_fast_path_only_where_it_applies():
    lp = LiePoisson(get("so3"))
    l1 = lp.coords[0]
    assert ContravariantLeviCivita(lp, EuclideanMetric(3)).uses_fast_path
    assert ContravariantLeviCivita(lp, KillingMetric(get("so3"))).uses_fast_path
    assert not ContravariantLeviCivita(lp, EuclideanMetric(3), fast=False).uses_fast_path
    assert not ContravariantLeviCivita(
        lp, MetricField(sympy.diag(1 + l1**2, 1, 1), lp.coords)
    ).uses_fast_path
    assert not ContravariantLeviCivita(
        PoissonTensor(lp.matrix(), lp.coords), EuclideanMetric(3)
    ).uses_fast_path
    symbolic = LiePoisson(get("bianchi_VI", h=sympy.Symbol("h")))
    assert not ContravariantLeviCivita(symbolic, EuclideanMetric(3)).uses_fast_path
    a = sympy.Symbol("a", positive=True)
    assert not ContravariantLeviCivita(lp, ConstantMetric(sympy.diag(a, 1, 1))).uses_fast_path


def test_symbolic_algebra_and_symbolic_metric():
    h = sympy.Symbol("h")
    conn = ContravariantLeviCivita(LiePoisson(get("bianchi_VI", h=h)), EuclideanMetric(3))
    assert conn.check_torsion_free().holds and conn.check_metric_compatibility().holds
    # substituting h = 2 reproduces the exact fast path of bianchi_VI(h=2)
    fast = ContravariantLeviCivita(LiePoisson(get("bianchi_VI", h=2)), EuclideanMetric(3))
    assert conn.christoffel().subs(h, 2) == fast.christoffel()
    a = sympy.Symbol("a", positive=True)
    conn2 = ContravariantLeviCivita(LiePoisson(get("so3")), ConstantMetric(sympy.diag(a, 1, 1)))
    assert conn2.check_torsion_free().holds and conn2.check_metric_compatibility().holds


# -- non-constant metrics and non-linear Poisson tensors -------------------------------------------
def _koszul(poisson: PoissonStructure, alpha, beta):
    """[α, β] = L_{J♯α}β − L_{J♯β}α − d(J(α, β)), with (L_X β)_k = X^b ∂_b β_k + β_b ∂_k X^b."""
    z = poisson.coords
    n = len(z)
    jm = poisson.matrix()

    def sharp(a):
        return [sum(a[i] * jm[i, b] for i in range(n)) for b in range(n)]

    def lie(xv, b):
        return [
            sum(xv[c] * sympy.diff(b[k], z[c]) + b[c] * sympy.diff(xv[c], z[k]) for c in range(n))
            for k in range(n)
        ]

    jab = sum(alpha[i] * jm[i, j] * beta[j] for i in range(n) for j in range(n))
    la, lb = lie(sharp(alpha), beta), lie(sharp(beta), alpha)
    return [la[k] - lb[k] - sympy.diff(jab, z[k]) for k in range(n)]


def _invariant_identities(conn: ContravariantConnection, forms):
    """Torsion-free and metric compatible on arbitrary (non-coordinate) 1-forms."""
    poisson, metric = conn.poisson, conn.metric
    z = poisson.coords
    n = len(z)
    alpha, beta, gamma = forms
    d_ab, d_ba = conn.covariant_derivative(alpha, beta), conn.covariant_derivative(beta, alpha)
    kos = _koszul(poisson, alpha, beta)
    assert all(sympy.cancel(d_ab[k] - d_ba[k] - kos[k]) == 0 for k in range(n))
    d_ag = conn.covariant_derivative(alpha, gamma)
    sharp = poisson.anchor(alpha)
    lhs = sum(sharp[b] * sympy.diff(metric(beta, gamma), z[b]) for b in range(n))
    rhs = metric(d_ab, gamma) + metric(beta, d_ag)
    assert sympy.cancel(lhs - rhs) == 0


def _so3_field():
    lp = LiePoisson(get("so3"))
    l1, l2, l3 = lp.coords
    return lp, MetricField([[1 + l1**2, l2, 0], [l2, 2, 0], [0, 0, 1 + l3**2]], lp.coords)


def test_so3_with_metric_field():
    lp, g = _so3_field()
    conn = ContravariantLeviCivita(lp, g)
    assert_torsion_free(conn)
    assert_metric_compatible(conn)
    assert any(not sympy.sympify(v).is_number for v in conn.christoffel_array().flat)
    l1, l2, l3 = lp.coords
    forms = ([l2, 1, l1 * l3], [l3**2, l1, -1], [1, l1 * l2, l2])
    _invariant_identities(conn, forms)


def test_heavy_top_with_metric_field():
    lp = LiePoisson(get("heavy_top"))
    z = lp.coords
    g = MetricField(sympy.diag(1 + z[0] ** 2, 1, 1, 1, 1, 1), z)
    conn = ContravariantLeviCivita(lp, g)
    assert not conn.uses_fast_path
    assert_torsion_free(conn)
    assert_metric_compatible(conn)
    forms = ([z[1], 0, 1, z[3], 0, 0], [0, z[0], 0, 1, z[5], 0], [1, 0, 0, 0, z[2], z[4]])
    _invariant_identities(conn, forms)


def test_nonlinear_poisson_tensor_with_metric_field():
    x, y, zz = sympy.symbols("x y z", real=True)
    c = x**2 + y**2 * zz
    grad = [sympy.diff(c, v) for v in (x, y, zz)]
    p = PoissonTensor(
        sympy.Matrix(3, 3, lambda i, j: sum(eps(i, j, k) * grad[k] for k in range(3))), (x, y, zz)
    )
    g = MetricField(sympy.diag(1 + y**2, 1, 2 + x**2), (x, y, zz))
    conn = ContravariantLeviCivita(p, g)
    assert_torsion_free(conn)
    assert_metric_compatible(conn)
    _invariant_identities(conn, ([y, 1, 0], [0, x, zz], [1, 1, x * y]))


def test_almost_poisson_connection_is_still_torsion_free_and_compatible():
    """Torsion-freeness and compatibility do not need the Jacobi identity."""
    x, y, zz = sympy.symbols("x y z", real=True)
    v = [-y, x, zz]
    p = PoissonTensor(
        sympy.Matrix(3, 3, lambda i, j: sum(eps(i, j, k) * v[k] for k in range(3))), (x, y, zz)
    )
    conn = ContravariantLeviCivita(p, EuclideanMetric(3))
    assert conn.check_torsion_free().holds and conn.check_metric_compatibility().holds


def test_covariant_derivative_rules():
    """D_{dz^i} dz^j = Γ^{ij}_k dz^k, D_{fα}β = f D_αβ, D_α(fβ) = f D_αβ + J♯(α)[f] β."""
    lp, g = _so3_field()
    conn = ContravariantLeviCivita(lp, g)
    z = lp.coords
    gam = conn.christoffel_array()
    for i, j in itertools.product(range(3), repeat=2):
        ei = [1 if a == i else 0 for a in range(3)]
        ej = [1 if a == j else 0 for a in range(3)]
        assert all(
            sympy.cancel(a - b) == 0
            for a, b in zip(conn.covariant_derivative(ei, ej), gam[i, j, :], strict=True)
        )
    alpha, beta, f = [z[1], 1, 0], [0, z[2], z[0]], z[0] * z[1] + 3
    d = conn.covariant_derivative(alpha, beta)
    d_fa = conn.covariant_derivative([f * a for a in alpha], beta)
    assert all(sympy.cancel(a - f * b) == 0 for a, b in zip(d_fa, d, strict=True))
    d_fb = conn.covariant_derivative(alpha, [f * b for b in beta])
    jf = sum(s * sympy.diff(f, zb) for s, zb in zip(lp.anchor(alpha), z, strict=True))
    assert all(sympy.cancel(a - f * b - jf * c) == 0 for a, b, c in zip(d_fb, d, beta, strict=True))


# -- failing checks and the assertion helpers ------------------------------------------------------
def test_zero_connection_has_torsion():
    """Γ = 0 on so3: T^{ij}_k = −∂_k J^{ij} = −c^{ij}_k; first residual T^{01}_2 = −c^{01}_2 = 1."""
    lp = LiePoisson(get("so3"))
    conn = GivenConnection(lp, EuclideanMetric(3), {})
    res = conn.check_torsion_free()
    expected = {(i, j, k): -lp.coefficients()[(i, j, k)] for (i, j, k) in lp.coefficients()}
    assert res.residuals == expected
    assert res.first() == ((0, 1, 2), 1)
    with pytest.raises(
        AssertionError, match=r"torsion-free: fails at index \(0, 1, 2\).* residual 1"
    ):
        assert_torsion_free(conn)
    assert_metric_compatible(conn)  # Γ = 0 is compatible with a constant metric


def test_symmetric_perturbation_breaks_only_compatibility():
    """Γ = ½c + S with S^{ij}_k = δ^{ij}δ_{k0}: torsion-free; compatibility residual
    −(g^{ka}S^{ij}_a + g^{ja}S^{ik}_a) = −(δ^{ij}δ^{k0} + δ^{ik}δ^{j0}), first at (0,0,0) = −2."""
    lp = LiePoisson(get("so3"))
    gamma = {kk: HALF * v for kk, v in lp.coefficients().items()}
    for i in range(3):
        gamma[(i, i, 0)] = gamma.get((i, i, 0), 0) + 1
    conn = GivenConnection(lp, EuclideanMetric(3), gamma)
    assert_torsion_free(conn)
    res = conn.check_metric_compatibility()
    expected = {}
    for i, j, k in itertools.product(range(3), repeat=3):
        v = -((i == j) * (k == 0) + (i == k) * (j == 0))
        if v:
            expected[(i, j, k)] = v
    assert res.residuals == expected
    with pytest.raises(
        AssertionError, match=r"metric compatibility: fails at index \(0, 0, 0\).*-2"
    ):
        assert_metric_compatible(conn)
    # the describe() line names the residual's formula
    assert "J^{ia} d_a g^{jk}" in res.describe()


def test_metric_field_in_foreign_symbols_is_refused():
    lp = LiePoisson(get("so3"))
    foreign = sympy.symbols("L1 L2 L3")  # same names, not the real=True coordinates of lp
    g = MetricField(sympy.diag(1 + foreign[0] ** 2, 1, 1), foreign)
    with pytest.raises(ValueError, match="must be the same symbols"):
        ContravariantLeviCivita(lp, g)
    # without declaring coordinates, the foreign symbol is caught by name
    g2 = MetricField(sympy.diag(1 + foreign[0] ** 2, 1, 1))
    with pytest.raises(ValueError, match="different sympy assumptions"):
        ContravariantLeviCivita(lp, g2)
