r"""Ricci and scalar curvature against independent formulas.

Milnor (1976, "Curvatures of left invariant metrics on Lie groups", §4): for a 3-D
unimodular algebra with a g-orthonormal basis :math:`f_i` and :math:`[f_2,f_3] = \lambda_1 f_1`,
:math:`[f_3,f_1] = \lambda_2 f_2`, :math:`[f_1,f_2] = \lambda_3 f_3`, the Ricci form is
diagonal with :math:`r(f_1) = 2\mu_2\mu_3` (cyclically),
:math:`\mu_i = \tfrac12(\lambda_1+\lambda_2+\lambda_3) - \lambda_i`.
Normalisation checked by hand against rpgeom's convention: so(3) with the
Euclidean metric has :math:`\lambda_i = 1`, :math:`\mu_i = \tfrac12`, so :math:`r = \tfrac12`,
which is :math:`2 \times K` with rpgeom's sectional curvature :math:`K = \tfrac14` (Ric of a
unit vector = sum of the sectional curvatures of the two planes through it).

Translation to rpgeom: the covectors :math:`dz^i` of the Lie–Poisson chart are the basis
:math:`e_i` of the algebra and the cometric ``diag(a)`` is the inner product on it, so
:math:`f_i = e_i/\sqrt{a_i}`, :math:`\lambda_1 = c_1 a_1/\sqrt{a_1a_2a_3}` for
:math:`[e_2,e_3] = c_1 e_1` (cyclically), and :math:`r(f_i) = \mathrm{Ric}^{ii}/a_i`.
"""

from __future__ import annotations

import itertools

import pytest
import sympy

from rpgeom import (
    ConstantMetric,
    ContravariantLeviCivita,
    LieAlgebra,
    LiePoisson,
    MetricField,
    PoissonTensor,
)


def _milnor_algebra(c: tuple[int, int, int]) -> LieAlgebra:
    table = {}
    for (i, j, k), ck in zip([(1, 2, 0), (2, 0, 1), (0, 1, 2)], c, strict=True):
        if ck:
            table[(i, j, k)] = ck
            table[(j, i, k)] = -ck
    return LieAlgebra(table, name="milnor", dim=3)


CASES = list(itertools.product(
    [(1, 1, 1), (1, 1, 0), (1, -1, 0), (1, 1, -1), (0, 0, 1)],  # su2, e2, e11, sl2, heisenberg
    [(1, 1, 1), (1, 1, 5), (1, 2, 3)]))


@pytest.mark.parametrize(("c", "a"), CASES)
def test_ricci_matches_milnor(c: tuple[int, int, int], a: tuple[int, int, int]) -> None:
    curv = ContravariantLeviCivita(LiePoisson(_milnor_algebra(c)),
                                   ConstantMetric(sympy.diag(*a))).curvature()
    ric = curv.ricci_matrix()
    root = sympy.sqrt(a[0] * a[1] * a[2])
    lam = [sympy.Integer(ci * ai) / root for ci, ai in zip(c, a, strict=True)]
    mu = [sum(lam) / 2 - x for x in lam]
    r = [2 * mu[1] * mu[2], 2 * mu[2] * mu[0], 2 * mu[0] * mu[1]]
    for i in range(3):
        assert sympy.simplify(ric[i, i] / a[i] - r[i]) == 0
        for j in range(3):
            if i != j:
                assert ric[i, j] == 0
    assert sympy.simplify(curv.scalar_curvature() - sum(r)) == 0


def test_so3_euclidean_invariants() -> None:
    from rpgeom import EuclideanMetric, algebras

    curv = ContravariantLeviCivita(LiePoisson(algebras.get("so3")), EuclideanMetric(3)).curvature()
    assert curv.ricci_matrix() == sympy.eye(3) / 2
    assert curv.scalar_curvature() == sympy.Rational(3, 2)
    e1, e2 = [1, 0, 0], [0, 1, 0]
    assert curv.sectional_curvature([sympy.Integer(x) for x in e1],
                                    [sympy.Integer(x) for x in e2]) == sympy.Rational(1, 4)


@pytest.mark.parametrize(("factor", "gauss"), [
    ("hyperbolic", -1), ("sphere", 1)])
def test_gaussian_curvature_of_a_symplectic_plane(factor: str, gauss: int) -> None:
    r"""Canonical :math:`J = \partial_x\wedge\partial_y`, cometric :math:`\phi\,\delta^{ij}`.

    For a symplectic J the contravariant Levi-Civita connection is the Levi-Civita
    connection of the metric :math:`h(J^\sharp\alpha, J^\sharp\beta) = g(\alpha, \beta)`
    carried over by :math:`J^\sharp` (a rotation by a right angle here), so
    :math:`h = \phi(dx^2+dy^2)`: the hyperbolic half plane for :math:`\phi = 1/y^2` (K = -1),
    the stereographic round sphere for
    :math:`\phi = 4/(1+x^2+y^2)^2` (K = +1).  Hand check: :math:`K = -\Delta u / \phi` with
    :math:`\phi = e^{2u}`.
    """
    x, y = sympy.symbols("x y", real=True)
    phi = 1 / y**2 if factor == "hyperbolic" else 4 / (1 + x**2 + y**2) ** 2
    u = sympy.log(phi) / 2
    assert sympy.simplify(-(sympy.diff(u, x, 2) + sympy.diff(u, y, 2)) / phi) == gauss
    curv = ContravariantLeviCivita(PoissonTensor([[0, 1], [-1, 0]], (x, y)),
                                   MetricField(sympy.eye(2) * phi, (x, y))).curvature()
    one, zero = sympy.Integer(1), sympy.Integer(0)
    k = curv.sectional_curvature([one, zero], [zero, one])
    assert sympy.simplify(k - gauss) == 0
    assert sympy.simplify(curv.scalar_curvature() - 2 * gauss) == 0
