r"""Curvature: the endomorphism R^{ijk}_l, the 4-bracket tensor R^{ijkl}, identities, orbits.

Sign conventions locked here (see rpgeom.geometry.curvature):
* R(α,β)γ = D_αD_βγ − D_βD_αγ − D_{[α,β]}γ, R(dz^i,dz^j)dz^k = R^{ijk}_l dz^l — checked
  against the composition of covariant derivatives and the Koszul bracket;
* R^{ijkl} := R^{ijl}_a g^{ak} = g(R(dz^i,dz^j)dz^l, dz^k), so that so3 with the Euclidean
  metric has R^{ijkl} = ¼(δ^{ik}δ^{jl} − δ^{il}δ^{jk}) (R^{1212} = +¼ one-based, as the paper
  states) while the literal lowering g(R(dz^1,dz^2)dz^1, dz^2) = −¼.

Independent expected values: the paper's formulas, hand loops, Milnor's curvature of
left-invariant metrics (Lie–Poisson + Euclidean metric in an orthonormal basis has
Milnor's Γ and R), the bi-invariant formula R = −¼ c c g, and the transformation and
scaling laws.
"""

from __future__ import annotations

import itertools
import random
from dataclasses import dataclass
from math import comb

import numpy as np
import pytest
import sympy
from helpers import (
    METRIC_KINDS,
    GivenConnection,
    algebra,
    algebra_params,
    as_array,
    connection,
    delta,
    eps,
    general_path_params,
    hand_christoffel_euclidean,
    hand_endomorphism_constant,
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
from rpgeom.geometry.curvature import canonical_index, generic_independent_components
from rpgeom.testing import assert_bianchi, assert_holds

Q = sympy.Rational(1, 4)


def _so3_expected() -> dict:
    out = {}
    for i, j, k, l in itertools.product(range(3), repeat=4):
        v = Q * (delta(i, k) * delta(j, l) - delta(i, l) * delta(j, k))
        if v:
            out[(i, j, k, l)] = v
    return out


# -- the paper's exact values and the sign convention ----------------------------------------------
def test_so3_euclidean_four_tensor():
    curv = ContravariantLeviCivita(LiePoisson(get("so3")), EuclideanMetric(3)).curvature()
    assert curv.components() == _so3_expected()
    t = curv.four_tensor()
    for i, j, k, l in itertools.product(range(3), repeat=4):
        assert t[i, j, k, l] == Q * (delta(i, k) * delta(j, l) - delta(i, l) * delta(j, k))
    assert t[0, 1, 0, 1] == Q  # R^{1212} = +1/4 (one-based)


def test_literal_lowering_has_the_opposite_sign():
    """g(R(dz^1,dz^2)dz^1, dz^2) = R^{121}_a g^{a2} = −¼ (one-based), i.e. −R^{1212}."""
    conn = ContravariantLeviCivita(LiePoisson(get("so3")), EuclideanMetric(3))
    endo = conn.curvature().endomorphism()
    g = conn.metric.matrix()
    assert sum(endo[0, 1, 0, a] * g[a, 1] for a in range(3)) == -Q


@pytest.mark.parametrize("name", ["so3", "heavy_top", "bianchi_IV"])
def test_four_tensor_is_endomorphism_lowered_on_its_last_index(name):
    """R^{ijkl} = R^{ijl}_a g^{ak} for a non-diagonal constant metric."""
    alg = get(name)
    n = alg.dim
    g = sympy.Matrix(
        n, n, lambda i, j: 2 if i == j else (sympy.Rational(1, 2) if abs(i - j) == 1 else 0)
    )
    curv = ContravariantLeviCivita(LiePoisson(alg), ConstantMetric(g)).curvature()
    endo, t = curv.endomorphism_array(), curv.four_tensor_array()
    gn = as_array(g)
    expected = np.einsum("ijla,ak->ijkl", endo, gn)
    assert (np.vectorize(sympy.expand, otypes=[object])(expected - t) == 0).all()


def _koszul_exact(poisson, i, j):
    """[dz^i, dz^j] = dJ^{ij}."""
    return [sympy.diff(poisson.matrix()[i, j], zk) for zk in poisson.coords]


def _endomorphism_by_composition(conn, i, j, k):
    """R(dz^i,dz^j)dz^k = D_i D_j dz^k − D_j D_i dz^k − D_{[dz^i,dz^j]} dz^k, composed."""
    n = conn.dim
    e = [[1 if a == b else 0 for a in range(n)] for b in range(n)]
    d = conn.covariant_derivative
    t1 = d(e[i], d(e[j], e[k]))
    t2 = d(e[j], d(e[i], e[k]))
    t3 = d(_koszul_exact(conn.poisson, i, j), e[k])
    return [sympy.cancel(a - b - c) for a, b, c in zip(t1, t2, t3, strict=True)]


def test_endomorphism_is_the_standard_definition_so3():
    conn = ContravariantLeviCivita(LiePoisson(get("so3")), EuclideanMetric(3))
    endo = conn.curvature().endomorphism()
    for i, j, k in itertools.product(range(3), repeat=3):
        assert _endomorphism_by_composition(conn, i, j, k) == [endo[i, j, k, l] for l in range(3)]
    # the literal lowering by the invariant route: g(R(dz^1,dz^2)dz^1, dz^2) = −1/4
    assert conn.metric(_endomorphism_by_composition(conn, 0, 1, 0), [0, 1, 0]) == -Q


def test_endomorphism_is_the_standard_definition_metric_field():
    lp = LiePoisson(get("so3"))
    l1, l2, l3 = lp.coords
    conn = ContravariantLeviCivita(lp, MetricField(sympy.diag(1 + l1**2, 1, 2), lp.coords))
    endo = conn.curvature().endomorphism_array()
    for i, j, k in [(0, 1, 0), (0, 1, 2), (1, 2, 1), (0, 2, 2)]:
        comp = _endomorphism_by_composition(conn, i, j, k)
        assert all(sympy.cancel(comp[l] - endo[i, j, k, l]) == 0 for l in range(3))


def test_covariant_derivative_of_curvature_by_composition():
    """(D_m R)(dz^i,dz^j)dz^k = D_m(R(dz^i,dz^j)dz^k) − R(D_m dz^i, dz^j)dz^k
    − R(dz^i, D_m dz^j)dz^k − R(dz^i,dz^j)D_m dz^k, the first term from covariant_derivative."""
    lp = LiePoisson(get("so3"))
    l1 = lp.coords[0]
    conn = ContravariantLeviCivita(lp, MetricField(sympy.diag(1 + l1**2, 1, 1), lp.coords))
    curv = conn.curvature()
    e, gam = curv.endomorphism_array(), conn.christoffel_array()
    dr = curv.covariant_derivative_array()
    n = 3
    unit = [[1 if a == b else 0 for a in range(n)] for b in range(n)]
    for m, i, j, k in [(0, 0, 1, 0), (1, 0, 1, 2), (2, 1, 2, 1), (0, 1, 2, 2)]:
        first = conn.covariant_derivative(unit[m], list(e[i, j, k, :]))
        for l in range(n):
            v = first[l] - sum(
                gam[m, i, a] * e[a, j, k, l]
                + gam[m, j, a] * e[i, a, k, l]
                + gam[m, k, a] * e[i, j, a, l]
                for a in range(n)
            )
            assert sympy.cancel(v - dr[m, i, j, k, l]) == 0


def test_heavy_top_has_the_papers_twelve_components():
    curv = ContravariantLeviCivita(LiePoisson(get("heavy_top")), EuclideanMetric(6)).curvature()
    comp = curv.components()
    assert len(comp) == 12
    assert all(max(idx) < 3 for idx in comp)  # only L indices
    assert comp == _so3_expected()
    # the paper's list, one-based: 1/4 = R^{1212} = ... = −R^{2112} = ...
    plus = [(1, 2, 1, 2), (1, 3, 1, 3), (2, 1, 2, 1), (2, 3, 2, 3), (3, 1, 3, 1), (3, 2, 3, 2)]
    minus = [(2, 1, 1, 2), (3, 1, 1, 3), (1, 2, 2, 1), (3, 2, 2, 3), (1, 3, 3, 1), (2, 3, 3, 2)]
    assert {tuple(i - 1 for i in p): Q for p in plus} | {
        tuple(i - 1 for i in m): -Q for m in minus
    } == comp
    assert curv.independent_components() == 3
    se3 = ContravariantLeviCivita(LiePoisson(get("se3")), EuclideanMetric(6)).curvature()
    assert se3.components() == comp


def _paper_euclidean_endomorphism(c: dict, n: int) -> dict:
    """The paper's R^{ijk}_l for Lie–Poisson + Euclidean metric, written out with C = c."""

    def cc(i, j, k):
        return c.get((i, j, k), 0)

    out = {}
    for i, j, k, l in itertools.product(range(n), repeat=4):
        v = sum(
            Q
            * (cc(j, k, a) - cc(k, a, j) + cc(a, j, k))
            * (cc(i, a, l) - cc(a, l, i) + cc(l, i, a))
            - Q
            * (cc(i, k, a) - cc(k, a, i) + cc(a, i, k))
            * (cc(j, a, l) - cc(a, l, j) + cc(l, j, a))
            - sympy.Rational(1, 2) * cc(i, j, a) * (cc(a, k, l) - cc(k, l, a) + cc(l, a, k))
            for a in range(n)
        )
        if v != 0:
            out[(i, j, k, l)] = v
    return out


@pytest.mark.parametrize("k", algebra_params(max_dim=6))
def test_euclidean_endomorphism_is_the_papers_formula(k):
    alg = algebra(k)
    lp = LiePoisson(alg)
    curv = connection(k, "euclidean").curvature()
    got = {idx: v for idx, v in np.ndenumerate(curv.endomorphism_array()) if v != 0}
    got = {tuple(int(i) for i in idx): v for idx, v in got.items()}
    assert got == _paper_euclidean_endomorphism(lp.coefficients(), alg.dim)
    # and the generic constant-Γ formula with the hand-loop Γ
    gam = hand_christoffel_euclidean(lp.coefficients(), alg.dim)
    assert got == hand_endomorphism_constant(lp.coefficients(), gam, alg.dim)


@pytest.mark.parametrize("metric_kind", ["tridiagonal", "indefinite"])
@pytest.mark.parametrize("name", ["so3", "sl2", "bianchi_IV", "heisenberg", "heavy_top"])
def test_endomorphism_from_christoffel_by_hand_loop(name, metric_kind):
    k = (name, ())
    conn = connection(k, metric_kind)
    n = conn.dim
    gam = {
        tuple(int(i) for i in idx): v
        for idx, v in np.ndenumerate(conn.christoffel_array())
        if v != 0
    }
    got = {
        tuple(int(i) for i in idx): v
        for idx, v in np.ndenumerate(conn.curvature().endomorphism_array())
        if v != 0
    }
    assert got == hand_endomorphism_constant(conn.poisson.coefficients(), gam, n)


# -- Milnor: left-invariant metrics on 3-dimensional groups ----------------------------------------
def _milnor_components(lam) -> dict:
    """Unimodular, [e2,e3] = λ1 e1, [e3,e1] = λ2 e2, [e1,e2] = λ3 e3 orthonormal (Milnor 1976 §4):
    μ_i = ½(λ1+λ2+λ3) − λ_i, sectional K(e_j,e_k) = λ_iμ_i − μ_jμ_k, curvature operator diagonal."""
    mu = [sum(lam) / sympy.Integer(2) - x for x in lam]
    out = {}
    for i in range(3):
        j, k = sorted(set(range(3)) - {i})
        kk = lam[i] * mu[i] - mu[j] * mu[k]
        if kk:
            out.update({(j, k, j, k): kk, (k, j, k, j): kk, (j, k, k, j): -kk, (k, j, j, k): -kk})
    return out


def _lambdas(alg):
    c = alg.constants
    lam = (c.get((1, 2, 0), 0), c.get((2, 0, 1), 0), c.get((0, 1, 2), 0))
    diagonal = {
        (1, 2, 0): lam[0],
        (2, 1, 0): -lam[0],
        (2, 0, 1): lam[1],
        (0, 2, 1): -lam[1],
        (0, 1, 2): lam[2],
        (1, 0, 2): -lam[2],
    }
    assert c == {kk: v for kk, v in diagonal.items() if v}, "not in Milnor's diagonal form"
    return lam


@pytest.mark.parametrize(
    "name,params",
    [
        ("bianchi_I", {}),
        ("bianchi_II", {}),
        ("bianchi_VII", {}),
        ("bianchi_VIII", {}),
        ("bianchi_IX", {}),
        ("so3", {}),
        ("su2", {}),
        ("heisenberg", {}),
        ("e2", {}),
        ("so", {"n": 3}),
    ],
)
def test_milnor_unimodular(name, params):
    alg = get(name, **params)
    curv = ContravariantLeviCivita(LiePoisson(alg), EuclideanMetric(3)).curvature()
    assert curv.components() == _milnor_components(_lambdas(alg))


def test_milnor_values_spelled_out():
    """Heisenberg: K(x,y) = −3/4, K(x,z) = K(y,z) = 1/4; sl(2,R) (Bianchi VIII): −7/4, 1/4, 1/4."""
    for name, kxy, kxz, kyz in [("heisenberg", -3 * Q, Q, Q), ("bianchi_VIII", -7 * Q, Q, Q)]:
        comp = (
            ContravariantLeviCivita(LiePoisson(get(name)), EuclideanMetric(3))
            .curvature()
            .components()
        )
        assert (comp[(0, 1, 0, 1)], comp.get((0, 2, 0, 2)), comp.get((1, 2, 1, 2))) == (
            kxy,
            kxz,
            kyz,
        )


def test_bianchi_V_is_hyperbolic_space():
    """[e1,e3] = e1, [e2,e3] = e2 with the Euclidean metric: constant curvature −1."""
    comp = (
        ContravariantLeviCivita(LiePoisson(get("bianchi_V")), EuclideanMetric(3))
        .curvature()
        .components()
    )
    expected = {}
    for i, j, k, l in itertools.product(range(3), repeat=4):
        v = -(delta(i, k) * delta(j, l) - delta(i, l) * delta(j, k))
        if v:
            expected[(i, j, k, l)] = v
    assert comp == expected


def test_bianchi_III_is_hyperbolic_plane_times_line():
    comp = (
        ContravariantLeviCivita(LiePoisson(get("bianchi_III")), EuclideanMetric(3))
        .curvature()
        .components()
    )
    assert comp == {(0, 2, 0, 2): -1, (2, 0, 2, 0): -1, (0, 2, 2, 0): 1, (2, 0, 0, 2): 1}


# -- ad-invariant metrics --------------------------------------------------------------------------
def _ad_invariant_cases():
    return [
        ("so3", "killing"),
        ("su2", "killing"),
        ("sl2", "killing"),
        ("bianchi_VIII", "killing"),
        ("so4", "killing"),
        ("so4", "euclidean"),
        ("so5", "euclidean"),
        ("bianchi_IX", "euclidean"),
    ]


@pytest.mark.parametrize("name,metric", _ad_invariant_cases())
def test_bi_invariant_curvature(name, metric):
    """For an ad-invariant g: R^{ijk}_l = −¼ c^{ij}_a c^{ak}_l (by Jacobi), so
    R^{ijkl} = −¼ c^{ij}_a c^{al}_b g^{bk}; the endomorphism is also the paper's
    ¼C^{jk}_aC^{ia}_l − ¼C^{ik}_aC^{ja}_l + ½C^{ij}_aC^{ka}_l."""
    alg = get("so", n=int(name[2])) if name in ("so4", "so5") else get(name)
    n = alg.dim
    lp = LiePoisson(alg)
    g = KillingMetric(alg) if metric == "killing" else EuclideanMetric(n)
    curv = ContravariantLeviCivita(lp, g).curvature()
    c = lp.coefficients()
    by_first: dict = {}
    for (i, j, a), v in c.items():
        by_first.setdefault((i, j), []).append((a, v))
    gm = g.matrix()
    expected_t: dict = {}
    expected_e: dict = {}
    for (i, j), row in by_first.items():
        for a, v in row:
            for (a2, l), row2 in by_first.items():
                if a2 != a:
                    continue
                for b, w in row2:
                    # R^{ijl}_b contribution −¼ c^{ij}_a c^{al}_b
                    expected_e[(i, j, l, b)] = expected_e.get((i, j, l, b), 0) - Q * v * w
                    for kk in range(n):
                        if gm[b, kk]:
                            expected_t[(i, j, kk, l)] = (
                                expected_t.get((i, j, kk, l), 0) - Q * v * w * gm[b, kk]
                            )
    assert curv.components() == {kk: v for kk, v in expected_t.items() if v != 0}
    endo = {
        tuple(int(x) for x in idx): v
        for idx, v in np.ndenumerate(curv.endomorphism_array())
        if v != 0
    }
    assert endo == {kk: v for kk, v in expected_e.items() if v != 0}
    if n <= 6:
        paper = {}
        for i, j, k, l in itertools.product(range(n), repeat=4):
            v = sum(
                Q * c.get((j, k, a), 0) * c.get((i, a, l), 0)
                - Q * c.get((i, k, a), 0) * c.get((j, a, l), 0)
                + sympy.Rational(1, 2) * c.get((i, j, a), 0) * c.get((k, a, l), 0)
                for a in range(n)
            )
            if v:
                paper[(i, j, k, l)] = v
        assert endo == paper


def test_killing_metric_four_tensor_is_minus_two_euclidean():
    alg = get("so3")
    e = ContravariantLeviCivita(LiePoisson(alg), EuclideanMetric(3)).curvature()
    k = ContravariantLeviCivita(LiePoisson(alg), KillingMetric(alg)).curvature()
    assert k.components() == {idx: -2 * v for idx, v in e.components().items()}
    assert (k.endomorphism_array() == e.endomorphism_array()).all()


@pytest.mark.parametrize("name", ["sl2", "heavy_top", "bianchi_IV"])
def test_scaling_the_metric_scales_the_four_tensor(name):
    alg = get(name)
    n = alg.dim
    g = sympy.Matrix(
        n, n, lambda i, j: 1 if i == j else (sympy.Rational(1, 2) if abs(i - j) == 1 else 0)
    )
    a = ContravariantLeviCivita(LiePoisson(alg), ConstantMetric(g)).curvature()
    b = ContravariantLeviCivita(LiePoisson(alg), ConstantMetric(3 * g)).curvature()
    assert b.components() == {idx: 3 * v for idx, v in a.components().items()}


@pytest.mark.parametrize("metric_kind", ["euclidean", "indefinite"])
@pytest.mark.parametrize("k", algebra_params())
def test_curvature_does_not_see_the_poisson_sign(k, metric_kind):
    alg = algebra(k)
    from helpers import make_metric

    plus = ContravariantLeviCivita(LiePoisson(alg, sign=1), make_metric(metric_kind, alg.dim))
    assert plus.curvature().components() == connection(k, metric_kind).curvature().components()


# -- identities on every algebra and three metrics -------------------------------------------------
@pytest.mark.parametrize("metric_kind", METRIC_KINDS)
@pytest.mark.parametrize("k", algebra_params())
def test_algebraic_identities(k, metric_kind):
    curv = connection(k, metric_kind).curvature()
    assert curv.check_bianchi_first().holds
    assert curv.check_pair_symmetry().holds
    assert curv.check_antisymmetry().holds


def _bianchi_second_params():
    out = []
    for p in algebra_params():
        for metric_kind in METRIC_KINDS:
            # so(5) (dimension 10): Bianchi II is a dense n^5 contraction; Euclidean metric only
            if algebra(p.values[0]).dim > 6 and metric_kind != "euclidean":
                continue
            out.append(pytest.param(p.values[0], metric_kind, id=f"{p.id}-{metric_kind}"))
    return out


@pytest.mark.parametrize("k,metric_kind", _bianchi_second_params())
def test_bianchi_second(k, metric_kind):
    assert connection(k, metric_kind).curvature().check_bianchi_second().holds


# The general (symbolic) path of the three 6-dimensional algebras with a non-diagonal metric
# takes ~5 s each, and the indefinite metric is thinned (helpers.general_path_params): those
# are slow (CI step 3); the quick run keeps every algebra with the Euclidean and the
# tridiagonal metric up to dimension 5, and random algebras and metrics (test_properties).
@pytest.mark.parametrize("k,metric_kind", general_path_params(6, slow_from_dim=6))
def test_fast_path_equals_general_path(k, metric_kind):
    fast = connection(k, metric_kind).curvature()
    slow = connection(k, metric_kind, fast=False).curvature()
    assert not slow.connection.backend.sparse and fast.connection.backend.sparse
    assert fast.endomorphism() == slow.endomorphism()
    assert fast.four_tensor() == slow.four_tensor()
    assert fast.components() == slow.components()
    assert slow.check_bianchi_first().holds and slow.check_pair_symmetry().holds


@dataclass(frozen=True, eq=False)
class _GivenSparseConnection(ContravariantConnection):
    """The same symbols, declared constant rationals (the sparse backend takes them)."""

    poisson: LiePoisson
    metric: EuclideanMetric
    gamma: dict

    def christoffel_array(self):
        return GivenConnection(self.poisson, self.metric, self.gamma).christoffel_array()

    def allows_sparse_backend(self):
        return True


@pytest.mark.parametrize("name", ["so3", "sl2", "heavy_top"])
def test_fast_identity_checks_agree_with_dense_ones_when_they_fail(name):
    """A random constant Γ breaks every identity; the sparse and the dense checks must report
    the same residuals (so a fast check cannot pass by computing nothing)."""
    lp = LiePoisson(get(name))
    n = lp.dim
    rng = random.Random(n)
    gamma = {}
    for _ in range(3 * n):
        idx = (rng.randrange(n), rng.randrange(n), rng.randrange(n))
        gamma[idx] = sympy.Rational(rng.randint(1, 3), rng.randint(1, 3)) * rng.choice((-1, 1))
    dense = GivenConnection(lp, EuclideanMetric(n), gamma).curvature()
    fast = _GivenSparseConnection(lp, EuclideanMetric(n), gamma).curvature()
    assert fast.connection.backend.sparse and not dense.connection.backend.sparse
    assert fast.components() == dense.components()
    for check in (
        "check_bianchi_first",
        "check_bianchi_second",
        "check_pair_symmetry",
        "check_antisymmetry",
    ):
        a, b = getattr(dense, check)(), getattr(fast, check)()
        assert not a.holds
        assert a.residuals == b.residuals, check


def test_assert_bianchi_passes_on_lie_poisson():
    assert_bianchi(connection(("heavy_top", ()), "tridiagonal").curvature())


# -- symbolic, non-constant and non-linear cases ---------------------------------------------------
@pytest.mark.parametrize("hval", [2, sympy.Rational(-1, 2)])
def test_symbolic_bianchi_VI(hval):
    h = sympy.Symbol("h")
    curv = ContravariantLeviCivita(
        LiePoisson(get("bianchi_VI", h=h)), EuclideanMetric(3)
    ).curvature()
    assert_bianchi(curv)
    # sectional curvatures −h, −1, −h² (symbolic path); the exact path agrees at h = hval
    comp = curv.components()
    assert (comp[(0, 1, 0, 1)], comp[(0, 2, 0, 2)], comp[(1, 2, 1, 2)]) == (-h, -1, -(h**2))
    fast = connection(("bianchi_VI", (("h", hval),)), "euclidean").curvature().components()
    assert {idx: v.subs(h, hval) for idx, v in comp.items()} == fast


def test_so3_with_metric_field_all_identities():
    lp = LiePoisson(get("so3"))
    l1, l2, l3 = lp.coords
    conn = ContravariantLeviCivita(lp, MetricField(sympy.diag(1 + l1**2, 1, 1), lp.coords))
    curv = conn.curvature()
    assert not curv.connection.backend.sparse
    assert conn.check_torsion_free().holds and conn.check_metric_compatibility().holds
    assert_bianchi(curv)  # antisymmetry, pair symmetry, Bianchi I and II
    assert any(not sympy.sympify(v).is_number for v in curv.components().values())


def test_so3_with_non_diagonal_metric_field_algebraic_identities():
    """Bianchi II is left out here: on this field the dense symbolic check takes ~20 s."""
    lp = LiePoisson(get("so3"))
    l1, l2, l3 = lp.coords
    g = MetricField([[1 + l1**2, l2, 0], [l2, 2, 0], [0, 0, 1]], lp.coords)
    conn = ContravariantLeviCivita(lp, g)
    assert conn.check_torsion_free().holds and conn.check_metric_compatibility().holds
    assert_bianchi(conn.curvature(), second=False)


def test_heavy_top_with_metric_field_algebraic_identities():
    """Bianchi II for this case is timed in benchmarks/bench_curvature.py (several seconds)."""
    lp = LiePoisson(get("heavy_top"))
    z = lp.coords
    curv = ContravariantLeviCivita(
        lp, MetricField(sympy.diag(1 + z[0] ** 2, 1, 1, 1, 1, 1), z)
    ).curvature()
    assert_bianchi(curv, second=False)
    assert any(max(idx) >= 3 for idx in curv.components())  # Γ indices no longer decouple


def test_nonlinear_poisson_tensor_with_metric_field_all_identities():
    x, y, zz = sympy.symbols("x y z", real=True)
    c = x**2 + y**2 * zz
    grad = [sympy.diff(c, v) for v in (x, y, zz)]
    p = PoissonTensor(
        sympy.Matrix(3, 3, lambda i, j: sum(eps(i, j, k) * grad[k] for k in range(3))), (x, y, zz)
    )
    assert p.check_jacobi().holds
    conn = ContravariantLeviCivita(p, MetricField(sympy.diag(1 + y**2, 1, 1), (x, y, zz)))
    assert conn.check_torsion_free().holds and conn.check_metric_compatibility().holds
    assert_bianchi(conn.curvature())


# -- almost-Poisson tensors: Bianchi I measures the Jacobiator -------------------------------------
def _eps_poisson(v, coords):
    return PoissonTensor(
        sympy.Matrix(3, 3, lambda i, j: sum(eps(i, j, k) * v[k] for k in range(3))), coords
    )


def test_almost_poisson_bianchi_first_is_the_derivative_of_the_jacobiator():
    r"""For a torsion-free D, cyclic R(X,Y)Z = cyclic (D_X[Y,Z] − D_{[Y,Z]}X) = cyclic [X,[Y,Z]].
    With X, Y, Z = dz^i, dz^j, dz^k: [dz^i, [dz^j, dz^k]] = [dz^i, dJ^{jk}] = d(J^{il}∂_l J^{jk}),
    so R^{ijk}_l + R^{jki}_l + R^{kij}_l = +∂_l Jac^{ijk}, Jac^{ijk} = J^{il}∂_lJ^{jk} + cyclic.

    v = (−y, x, z): Jac^{012} = −2z, so the residual at (0, 1, 2; l = 2) is −2, and it is
    totally antisymmetric in (i, j, k)."""
    x, y, zz = sympy.symbols("x y z", real=True)
    p = _eps_poisson([-y, x, zz], (x, y, zz))
    jac = p.jacobiator()
    assert jac == {(0, 1, 2): -2 * zz}
    assert not jac[(0, 1, 2)].is_number
    curv = ContravariantLeviCivita(p, EuclideanMetric(3)).curvature()
    res = curv.check_bianchi_first()
    assert not res.holds
    expected = {}
    for perm in itertools.permutations(range(3)):
        for l, zl in enumerate((x, y, zz)):
            v = eps(*perm) * sympy.diff(jac[(0, 1, 2)], zl)
            if v:
                expected[perm + (l,)] = v
    assert res.residuals == expected
    assert res.residuals[(0, 1, 2, 2)] == -2
    with pytest.raises(
        AssertionError, match=r"Bianchi I: fails at index \(0, 1, 2, 2\) .*residual -2"
    ):
        assert_holds(res)
    # the same residual with a non-Euclidean metric (the identity does not involve g)
    curv2 = ContravariantLeviCivita(
        p, ConstantMetric([[2, 1, 0], [1, 2, 0], [0, 0, 1]])
    ).curvature()
    assert curv2.check_bianchi_first().residuals == expected


def test_almost_poisson_with_constant_jacobiator_satisfies_bianchi_first():
    x, y, zz = sympy.symbols("x y z", real=True)
    p = _eps_poisson([-y, x, 1], (x, y, zz))
    assert p.check_jacobi().residuals == {(0, 1, 2): -2}
    curv = ContravariantLeviCivita(p, EuclideanMetric(3)).curvature()
    assert curv.check_bianchi_first().holds


def test_assert_bianchi_fails_with_first_residual():
    x, y, zz = sympy.symbols("x y z", real=True)
    curv = ContravariantLeviCivita(
        _eps_poisson([-y, x, zz], (x, y, zz)), EuclideanMetric(3)
    ).curvature()
    pair = curv.check_pair_symmetry()
    assert not pair.holds
    key, value = min(pair.residuals.items())
    with pytest.raises(AssertionError) as info:
        assert_bianchi(curv)
    msg = str(info.value)
    assert "pair symmetry: fails at index " + str(key) in msg
    assert f"residual {value}" in msg


# -- orbits and component counts -----------------------------------------------------------------
def test_so3_orbits():
    curv = connection(("so3", ()), "euclidean").curvature()
    assert len(curv.components()) == 12
    orbits = curv.orbits()
    assert set(orbits) == {(0, 1, 0, 1), (0, 2, 0, 2), (1, 2, 1, 2)}
    assert curv.independent_components() == 3
    comp = curv.components()
    assert sum(len(v) for v in orbits.values()) == 12
    for rep, members in orbits.items():
        assert len(members) == 4
        for idx, sign in members:
            assert comp[idx] == sign * comp[rep]


def test_canonical_index():
    assert canonical_index((1, 0, 2, 3)) == ((0, 1, 2, 3), -1)
    assert canonical_index((1, 0, 3, 2)) == ((0, 1, 2, 3), 1)
    assert canonical_index((2, 3, 0, 1)) == ((0, 1, 2, 3), 1)
    assert canonical_index((3, 2, 1, 0)) == ((0, 1, 2, 3), 1)
    assert canonical_index((0, 2, 1, 0)) == ((0, 1, 0, 2), -1)


def test_generic_independent_components():
    assert generic_independent_components(6) == 105  # the paper's count for the heavy top
    assert [generic_independent_components(n) for n in (1, 2, 3, 4)] == [0, 1, 6, 20]
    for n in range(1, 16):
        big_n = n * (n - 1) // 2
        assert generic_independent_components(n) == big_n * (big_n + 1) // 2 - comb(n, 4)
