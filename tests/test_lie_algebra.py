"""Lie algebras: tables, validation, Killing forms, and the constructions.

Expected values are hand-derived (ε tables, the sl2 Killing form, K = −2(n−2)δ for
so(n) in the E_ab basis) or come from a second method (trace of ad-matrices,
commutators of explicit matrices, tensor transformation laws).
"""

from __future__ import annotations

import itertools
import random

import numpy as np
import pytest
import sympy
from helpers import algebra, algebra_params, eps, transform

from rpgeom import (
    ConstantMetric,
    ContravariantLeviCivita,
    EuclideanMetric,
    LieAlgebra,
    LieAlgebraError,
    LiePoisson,
)
from rpgeom.algebras import get

R = sympy.Rational


def _rotation_generators():
    """(R_i)_{jk} = −ε_ijk, i.e. R_i v = e_i × v; [R_i, R_j] = ε_ijk R_k."""
    return [sympy.Matrix(3, 3, lambda j, k, i=i: -eps(i, j, k)) for i in range(3)]


def _so_matrices(n):
    """E_ab = e_a e_b^T − e_b e_a^T, a < b lexicographic (the documented so(n) basis)."""
    out = []
    for a, b in itertools.combinations(range(n), 2):
        m = sympy.zeros(n, n)
        m[a, b], m[b, a] = 1, -1
        out.append(m)
    return out


# -- tables ---------------------------------------------------------------------------------------
def test_so3_constants_are_epsilon():
    so3 = get("so3")
    expected = {
        (i, j, k): eps(i, j, k) for i, j, k in itertools.product(range(3), repeat=3) if eps(i, j, k)
    }
    assert so3.constants == expected
    assert so3.dim == 3 and so3.basis == ("L1", "L2", "L3")


def test_so3_bracket_is_cross_product():
    x = sympy.symbols("x0:3")
    y = sympy.symbols("y0:3")
    cross = sympy.Matrix(x).cross(sympy.Matrix(y))
    assert [sympy.expand(a - b) for a, b in zip(get("so3").bracket(x, y), cross, strict=True)] == [
        0,
        0,
        0,
    ]


def test_structure_tensor_and_adjoint_agree_with_constants():
    alg = get("heavy_top")
    c = alg.structure_tensor()
    n = alg.dim
    for i, j, k in itertools.product(range(n), repeat=3):
        assert c[i, j, k] == alg.constants.get((i, j, k), 0)
    # column j of ad_{e_i} holds [e_i, e_j]
    for i in range(n):
        ad = alg.adjoint(i)
        for j in range(n):
            ei = [1 if a == i else 0 for a in range(n)]
            ej = [1 if a == j else 0 for a in range(n)]
            assert list(ad[:, j]) == alg.bracket(ei, ej)


def test_heavy_top_table_by_hand():
    """[L_i, L_j] = ε_ijk L_k, [L_i, Γ_j] = ε_ijk Γ_k, [Γ_i, Γ_j] = 0 (L = 0..2, Γ = 3..5)."""
    expected = {}
    for i, j, k in itertools.product(range(3), repeat=3):
        e = eps(i, j, k)
        if e:
            expected[(i, j, k)] = e
            expected[(i, j + 3, k + 3)] = e
            expected[(j + 3, i, k + 3)] = -e
    assert get("heavy_top").constants == expected
    assert get("se3").constants == expected
    assert get("heavy_top").basis == ("L1", "L2", "L3", "Gamma1", "Gamma2", "Gamma3")


def test_e2_and_sl2_tables_by_hand():
    # e(2): [J, P1] = P2, [J, P2] = −P1
    assert get("e2").constants == {(0, 1, 2): 1, (1, 0, 2): -1, (0, 2, 1): -1, (2, 0, 1): 1}
    # sl2 in (H, E, F): [H,E] = 2E, [H,F] = −2F, [E,F] = H
    assert get("sl2").constants == {
        (0, 1, 1): 2,
        (1, 0, 1): -2,
        (0, 2, 2): -2,
        (2, 0, 2): 2,
        (1, 2, 0): 1,
        (2, 1, 0): -1,
    }


def test_dense_and_sparse_tables_agree():
    dense = [[[eps(i, j, k) for k in range(3)] for j in range(3)] for i in range(3)]
    assert LieAlgebra(dense).constants == get("so3").constants
    assert LieAlgebra(sympy.Array(dense)).constants == get("so3").constants


@pytest.mark.parametrize("k", algebra_params())
def test_every_registered_algebra_is_antisymmetric_and_satisfies_jacobi(k):
    alg = algebra(k)
    c = alg.constants
    assert all(c.get((j, i, kk), 0) == -v for (i, j, kk), v in c.items())
    assert alg.jacobiator() == {}
    # independent dense Jacobi check: C^{ij}_a C^{ak}_l + cyclic = 0
    n = alg.dim
    for i, j, kk in itertools.combinations(range(n), 3):
        for l in range(n):
            s = sum(
                c.get((x, y, a), 0) * c.get((a, z, l), 0)
                for x, y, z in ((i, j, kk), (j, kk, i), (kk, i, j))
                for a in range(n)
            )
            assert sympy.expand(s) == 0


# -- Killing form and semisimplicity ---------------------------------------------------------------
def test_killing_form_so3():
    assert get("so3").killing_form() == -2 * sympy.eye(3)


def test_killing_form_sl2():
    assert get("sl2").killing_form() == sympy.Matrix([[8, 0, 0], [0, 0, 4], [0, 4, 0]])


@pytest.mark.parametrize("n", [3, 4, 5])
def test_killing_form_so_n(n):
    """K(X, Y) = (n − 2) tr(XY) and tr(E_ab E_ab) = −2, so K = −2(n − 2) δ."""
    assert get("so", n=n).killing_form() == -2 * (n - 2) * sympy.eye(n * (n - 1) // 2)


@pytest.mark.parametrize("k", algebra_params())
def test_killing_form_is_trace_of_adjoints(k):
    alg = algebra(k)
    ads = [alg.adjoint(i) for i in range(alg.dim)]
    expected = sympy.Matrix(alg.dim, alg.dim, lambda i, j: sympy.expand((ads[i] * ads[j]).trace()))
    assert (alg.killing_form() - expected).applyfunc(sympy.expand).is_zero_matrix


SEMISIMPLE = {"so3", "su2", "sl2", "bianchi_VIII", "bianchi_IX", "so", "su", "sl", "sp"}


@pytest.mark.parametrize("k", algebra_params())
def test_semisimplicity(k):
    name, _ = k
    assert algebra(k).is_semisimple() is (name in SEMISIMPLE)


def test_semisimple_named_cases():
    for name, params in [("so3", {}), ("sl2", {}), ("su2", {}), ("so", {"n": 4})]:
        assert get(name, **params).is_semisimple()
    for name in ("heisenberg", "e2", "heavy_top"):
        assert not get(name).is_semisimple()


# -- constructions ---------------------------------------------------------------------------------
def test_from_matrices_rotation_generators_is_so3():
    assert LieAlgebra.from_matrices(_rotation_generators()).constants == get("so3").constants


def test_from_matrices_transposed_generators_flip_the_sign():
    """R_i^T = −R_i, so [R_i^T, R_j^T] = −ε_ijk R_k^T: constants −ε."""
    alg = LieAlgebra.from_matrices([m.T for m in _rotation_generators()])
    assert alg.constants == {k: -v for k, v in get("so3").constants.items()}


def test_from_matrices_so4_matches_registered_table():
    assert LieAlgebra.from_matrices(_so_matrices(4)).constants == get("so", n=4).constants


def test_su2_is_so3():
    assert get("su2").constants == get("so3").constants
    # -i sigma_k / 2 commutators, computed by hand for one pair: [s1, s2] = s3
    i = sympy.I
    s1 = -i / 2 * sympy.Matrix([[0, 1], [1, 0]])
    s2 = -i / 2 * sympy.Matrix([[0, -i], [i, 0]])
    s3 = -i / 2 * sympy.Matrix([[1, 0], [0, -1]])
    assert (s1 * s2 - s2 * s1 - s3).applyfunc(sympy.expand).is_zero_matrix


def test_from_matrices_errors():
    with pytest.raises(LieAlgebraError, match="linearly dependent"):
        LieAlgebra.from_matrices([[[0, 1], [0, 0]], [[0, 2], [0, 0]]])
    with pytest.raises(LieAlgebraError, match="not closed"):
        LieAlgebra.from_matrices([[[0, 1], [0, 0]], [[0, 0], [1, 0]]])
    with pytest.raises(LieAlgebraError):
        LieAlgebra.from_matrices([])


def test_direct_sum():
    a, b = get("so3"), get("sl2")
    s = LieAlgebra.direct_sum(a, b)
    assert s.dim == 6
    assert s.basis == ("L1", "L2", "L3", "H", "E", "F")
    expected = dict(a.constants)
    expected.update({(i + 3, j + 3, k + 3): v for (i, j, k), v in b.constants.items()})
    assert s.constants == expected
    ka, kb = a.killing_form(), b.killing_form()
    assert s.killing_form() == sympy.diag(ka, kb)
    assert s.is_semisimple()
    # repeated names are made disjoint
    ss = LieAlgebra.direct_sum(a, a)
    assert len(set(ss.basis)) == 6


def test_direct_sum_curvature_is_the_sum():
    """With the Euclidean metric the Levi-Civita data of a ⊕ b split into the two blocks."""
    s = LieAlgebra.direct_sum(get("so3"), get("heisenberg"))
    comp = ContravariantLeviCivita(LiePoisson(s), EuclideanMetric(6)).curvature().components()
    expected = {}
    for off, alg in ((0, get("so3")), (3, get("heisenberg"))):
        c = ContravariantLeviCivita(LiePoisson(alg), EuclideanMetric(3)).curvature().components()
        expected.update({tuple(i + off for i in idx): v for idx, v in c.items()})
    assert comp == expected


def test_semidirect_rejects_non_representation():
    with pytest.raises(LieAlgebraError, match="not a representation"):
        LieAlgebra.semidirect(get("so3"), [sympy.eye(3)] * 3)
    with pytest.raises(LieAlgebraError, match="representation has 2 matrices"):
        LieAlgebra.semidirect(get("so3"), [sympy.eye(3)] * 2)
    with pytest.raises(LieAlgebraError, match="one size"):
        LieAlgebra.semidirect(get("so3"), [sympy.eye(3), sympy.eye(3), sympy.eye(2)])


def test_semidirect_default_basis_and_abelian_ideal():
    alg = LieAlgebra.semidirect(get("so3"), _rotation_generators())
    assert alg.basis == ("L1", "L2", "L3", "f1", "f2", "f3")
    assert alg.constants == get("heavy_top").constants
    assert not any(i >= 3 and j >= 3 for (i, j, _) in alg.constants)


def _random_invertible(n, seed):
    rng = random.Random(seed)
    while True:
        p = sympy.Matrix(n, n, lambda i, j: R(rng.randint(-3, 3), rng.randint(1, 3)))
        if p.det() != 0:
            return p


@pytest.mark.parametrize("name", ["so3", "sl2", "bianchi_IV", "heavy_top"])
def test_change_basis(name):
    """C' = P P C P^{-1}; Jacobi holds, K' = P K P^T, brackets commute with the map."""
    alg = get(name)
    n = alg.dim
    p = _random_invertible(n, seed=n + len(name))
    new = alg.change_basis(p)
    assert new.jacobiator() == {}
    assert (new.killing_form() - p * alg.killing_form() * p.T).is_zero_matrix
    # e'_i = P_ia e_a: vectors with new components x' have old components P^T x'
    rng = random.Random(7)
    x = [R(rng.randint(-5, 5), rng.randint(1, 4)) for _ in range(n)]
    y = [R(rng.randint(-5, 5), rng.randint(1, 4)) for _ in range(n)]
    lhs = p.T * sympy.Matrix(new.bracket(x, y))
    rhs = sympy.Matrix(alg.bracket(list(p.T * sympy.Matrix(x)), list(p.T * sympy.Matrix(y))))
    assert (lhs - rhs).is_zero_matrix


@pytest.mark.parametrize("name", ["so3", "heavy_top"])
def test_change_basis_transforms_connection_and_curvature(name):
    """dz'^i = P_ia dz^a, so g' = P g P^T, Γ' = P P Γ P^{-1} and R'^{ijkl} = P P P P R."""
    alg = get(name)
    n = alg.dim
    p = _random_invertible(n, seed=11 * n)
    pn, pinv = np.array(p.tolist(), dtype=object), np.array(p.inv().tolist(), dtype=object)
    old = ContravariantLeviCivita(LiePoisson(alg), EuclideanMetric(n))
    new = ContravariantLeviCivita(LiePoisson(alg.change_basis(p)), ConstantMetric(p * p.T))
    assert new.uses_fast_path
    gam = transform(old.christoffel_array(), pn, axes_inverse=(2,), p_inv=pinv)
    assert (new.christoffel_array() == gam).all()
    rt = transform(old.curvature().four_tensor_array(), pn)
    assert (new.curvature().four_tensor_array() == rt).all()


def test_change_basis_errors():
    with pytest.raises(ValueError, match="singular"):
        get("so3").change_basis(sympy.zeros(3, 3))
    with pytest.raises(ValueError, match="3x3"):
        get("so3").change_basis(sympy.eye(2))


# -- invalid input ---------------------------------------------------------------------------------
def test_non_antisymmetric_table_names_the_triple():
    with pytest.raises(LieAlgebraError, match=r"antisymmetry fails for \(i, j, k\) = \(0, 1, 2\)"):
        LieAlgebra({(0, 1, 2): 1}, dim=3)
    with pytest.raises(LieAlgebraError, match=r"\(0, 2, 1\)"):
        LieAlgebra({(0, 1, 2): 1, (1, 0, 2): -1, (0, 2, 1): 1, (2, 0, 1): 1}, dim=3)


def test_failing_jacobi_names_the_triple_and_residual():
    """[e0,e1] = e2, [e1,e2] = e1: [[e0,e1],e2] + [[e1,e2],e0] + [[e2,e0],e1] = 0 − e2 + 0."""
    table = {(0, 1, 2): 1, (1, 0, 2): -1, (1, 2, 1): 1, (2, 1, 1): -1}
    with pytest.raises(
        LieAlgebraError,
        match=r"Jacobi identity fails for the triple \(i, j, k\) = \(0, 1, 2\).*"
        r"component 2 .* is -1",
    ):
        LieAlgebra(table, dim=3)


def test_floats_are_refused():
    with pytest.raises(TypeError, match="float"):
        LieAlgebra({(0, 1, 2): 0.5, (1, 0, 2): -0.5}, dim=3)
    with pytest.raises(TypeError, match="float"):
        LieAlgebra({(0, 1, 2): sympy.Float(1), (1, 0, 2): -1}, dim=3)


def test_shape_and_basis_errors():
    with pytest.raises(LieAlgebraError, match="shape"):
        LieAlgebra([[[0, 0], [0, 0]], [[0, 0], [0, 0]], [[0, 0], [0, 0]]])
    with pytest.raises(LieAlgebraError, match="basis names"):
        LieAlgebra({}, basis=("a", "b"), dim=3)
    with pytest.raises(LieAlgebraError, match="distinct"):
        LieAlgebra({}, basis=("a", "a", "b"))
    with pytest.raises(LieAlgebraError, match="not a triple"):
        LieAlgebra({(0, 1, 5): 1, (1, 0, 5): -1}, dim=3)


def test_symbolic_structure_constants():
    h = sympy.Symbol("h")
    alg = get("bianchi_VI", h=h)
    assert not alg.exact_rational()
    assert alg.constants[(1, 2, 1)] == h
    assert alg.jacobiator() == {}
    with pytest.raises(ValueError, match="symbolic"):
        alg.fraction_constants()
    # a symbolic table that violates Jacobi unless a = 0: [e0,e1] = a e2, [e1,e2] = e1
    a = sympy.Symbol("a")
    with pytest.raises(LieAlgebraError, match="Jacobi"):
        LieAlgebra({(0, 1, 2): a, (1, 0, 2): -a, (1, 2, 1): 1, (2, 1, 1): -1}, dim=3)
