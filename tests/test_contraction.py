"""The contraction path agrees with the exact tensors (Γ, R, the metriplectic field)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy

from rpgeom import ConstantMetric, ContravariantLeviCivita, EuclideanMetric, LiePoisson, algebras
from rpgeom.geometry.contraction import LiePoissonContraction

CASES = ["so3", "heavy_top", "sl2", "heisenberg", "e2", "bianchi_IV", "bianchi_VIII", "se3"]


def _metric(n: int, indefinite: bool) -> sympy.Matrix:
    m = sympy.Matrix(n, n, lambda i, j: 2 if i == j else
                     (sympy.Rational(1, 2) if abs(i - j) == 1 else 0))
    if indefinite:
        m[0, 0] = -2
    return m


def _exact(name: str, g: sympy.Matrix | None):
    p = LiePoisson(algebras.get(name))
    metric = EuclideanMetric(p.dim) if g is None else ConstantMetric(g)
    conn = ContravariantLeviCivita(p, metric)
    return conn, conn.curvature()


def _dense(d: dict, n: int, rank: int) -> np.ndarray:
    out = np.zeros((n,) * rank)
    for k, v in d.items():
        out[k] = float(v)
    return out


@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("kind", ["euclidean", "definite", "indefinite"])
def test_gamma_curvature_and_field_match_exact_tensors(name, kind):
    n = algebras.get(name).dim
    g = None if kind == "euclidean" else _metric(n, kind == "indefinite")
    conn, curv = _exact(name, g)
    lc = LiePoissonContraction(algebras.get(name),
                               None if g is None else np.array(g.tolist(), dtype=float))
    gam = _dense(conn.sparse_christoffel().to_dict(), n, 3)
    endo = _dense(curv.sparse_endomorphism().to_dict(), n, 4)
    r4 = _dense(curv.components(), n, 4)
    rng = np.random.default_rng(7)
    for _ in range(5):
        a, b, c = rng.normal(size=(3, n))
        np.testing.assert_allclose(lc.gamma(a, b), np.einsum("ijk,i,j->k", gam, a, b),
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(lc.curvature(a, b, c),
                                   np.einsum("ijkl,i,j,k->l", endo, a, b, c),
                                   rtol=1e-11, atol=1e-11)
        # the dissipative field of the metriplectic bracket, via the symmetries of R
        np.testing.assert_allclose(lc.dissipative_field(a, b),
                                   np.einsum("ijkl,j,k,l->i", r4, a, b, a),
                                   rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("system_name", ["heavy_top", "rigid_body", "kirchhoff", "so4_top"])
def test_vector_field_equals_registered_systems(system_name):
    import casadi as ca

    import rpgeom.systems as systems

    s = systems.get(system_name)
    alg = s.poisson.algebra
    lc = LiePoissonContraction(alg)
    z, p = s.sx_symbols[0], s.sx_symbols[1]
    grads = ca.Function("g", [z, p], [ca.gradient(s.invariants(z, p)[0], z),
                                      ca.gradient(s.invariants(z, p)[1], z)])
    rng = np.random.default_rng(8)
    pv = s.parameter_vector
    scale = float(s.dissipation_scale)
    for _ in range(10):
        x = rng.normal(size=s.dim) + 2.0
        dh, ds = (np.asarray(v).ravel() for v in grads(x, pv))
        np.testing.assert_allclose(lc.vector_field(x, dh, ds, scale), s.vector_field(x),
                                   rtol=1e-11, atol=1e-11)


def test_large_so_n_field_keeps_energy_and_is_fast_enough_to_use():
    # so(30), dim 435: H = 1/2 sum z_i^2 / I_i; (F, H) = 0 means dH . field = 0
    alg = algebras.get("so", n=30)
    lc = LiePoissonContraction(alg)
    rng = np.random.default_rng(9)
    z = rng.normal(size=lc.dim)
    inertia = rng.uniform(1, 2, size=lc.dim)
    dh = z / inertia
    ds = z  # S = |z|^2 / 2, a Casimir of so(n)
    v = lc.vector_field(z, dh, ds)
    assert abs(dh @ v) < 1e-10 * np.abs(v).max() * np.abs(dh).max()
    # entropy production (S, S) = ds . M ds >= 0 for the Euclidean so(n) metric (R >= 0)
    assert ds @ lc.dissipative_field(dh, ds) >= -1e-10


@pytest.mark.parametrize("bad, fragment", [
    ({"metric": np.eye(2)}, "3x3"),
    ({"metric": np.array([[1, 1, 0], [0, 1, 0], [0, 0, 1]])}, "not symmetric"),
    ({"metric": np.zeros((3, 3))}, "singular"),
    ({"sign": 2}, "sign"),
])
def test_bad_input(bad, fragment):
    with pytest.raises(ValueError, match=fragment):
        LiePoissonContraction(algebras.get("so3"), **bad)
