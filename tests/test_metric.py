"""Metrics on 1-forms: constructors, validation, inverses, signatures."""

from __future__ import annotations

import pytest
import sympy
from helpers import indefinite_matrix, leading_minors_tridiagonal, tridiagonal_matrix

from rpgeom import (
    ConstantMetric,
    ContravariantLeviCivita,
    EuclideanMetric,
    KillingMetric,
    LiePoisson,
    MetricField,
)
from rpgeom.algebras import get

HALF, THIRD = sympy.Rational(1, 2), sympy.Rational(1, 3)


@pytest.mark.parametrize("n", [1, 3, 6])
def test_euclidean(n):
    g = EuclideanMetric(n)
    assert g.matrix() == sympy.eye(n) and g.inverse() == sympy.eye(n)
    assert g.dim == n and g.is_constant() and g.signature() == (n, 0)


@pytest.mark.parametrize("n", [0, -1, 2.0])
def test_euclidean_rejects_bad_dimension(n):
    with pytest.raises(ValueError, match="positive integer"):
        EuclideanMetric(n)


@pytest.mark.parametrize("n", [3, 5, 6, 10])
def test_tridiagonal_metric_is_positive_definite(n):
    """Leading minors D_k = (k + 1)/2^k (continuant recurrence D_k = D_{k−1} − D_{k−2}/4)."""
    m = tridiagonal_matrix(n)
    minors = leading_minors_tridiagonal([1] * n, HALF)
    assert minors == [sympy.Rational(k + 1, 2**k) for k in range(1, n + 1)]
    assert [m[:k, :k].det() for k in range(1, n + 1)] == minors
    g = ConstantMetric(m)
    assert g.signature() == (n, 0)
    assert g.matrix() * g.inverse() == sympy.eye(n)


@pytest.mark.parametrize("n", [3, 5, 6, 10])
def test_indefinite_metric_has_one_negative_direction(n):
    m = indefinite_matrix(n)
    minors = leading_minors_tridiagonal([1] * (n - 1) + [-1], THIRD)
    assert [m[:k, :k].det() for k in range(1, n + 1)] == minors
    assert all(d > 0 for d in minors[:-1]) and minors[-1] < 0
    g = ConstantMetric(m)
    assert g.signature() == (n - 1, 1)
    assert (g.matrix() * g.inverse() - sympy.eye(n)).is_zero_matrix


def test_metric_call_is_the_bilinear_form():
    m = tridiagonal_matrix(3)
    g = ConstantMetric(m)
    a, b = sympy.symbols("a0:3"), sympy.symbols("b0:3")
    expected = (sympy.Matrix(a).T * m * sympy.Matrix(b))[0]
    assert sympy.expand(g(a, b) - expected) == 0


def test_constant_metric_accepts_exact_entries():
    g = ConstantMetric([[2, "1/3"], ["1/3", sympy.Rational(5, 7)]])
    assert g.matrix() == sympy.Matrix([[2, THIRD], [THIRD, sympy.Rational(5, 7)]])


def test_killing_metrics():
    k = KillingMetric(get("so3"))
    assert k.matrix() == -2 * sympy.eye(3)
    assert k.signature() == (0, 3)  # compact: negative definite
    assert KillingMetric(get("sl2")).signature() == (2, 1)
    assert KillingMetric(get("so", n=4)).matrix() == -4 * sympy.eye(6)


@pytest.mark.parametrize("name", ["heisenberg", "e2", "heavy_top", "bianchi_I"])
def test_killing_metric_on_non_semisimple_algebra_raises(name):
    with pytest.raises(ValueError, match="not semisimple"):
        KillingMetric(get(name))


def test_singular_metric_raises():
    with pytest.raises(ValueError, match="singular"):
        ConstantMetric([[1, 2], [2, 4]])
    with pytest.raises(ValueError, match="singular"):
        ConstantMetric(sympy.zeros(3, 3))
    l1 = sympy.Symbol("L1", real=True)
    with pytest.raises(ValueError, match="singular"):
        MetricField([[l1, l1], [l1, l1]], (l1,))


def test_non_symmetric_metric_raises_naming_entries():
    with pytest.raises(ValueError, match=r"not symmetric: g\[0,1\] = 2 but g\[1,0\] = 3"):
        ConstantMetric([[1, 2], [3, 4]])
    l1 = sympy.Symbol("L1", real=True)
    with pytest.raises(ValueError, match="not symmetric"):
        MetricField([[1, l1], [0, 1]], (l1,))


def test_non_square_metric_raises():
    with pytest.raises(ValueError, match="square"):
        ConstantMetric([[1, 0, 0], [0, 1, 0]])


def test_float_metric_entries_refused():
    with pytest.raises(TypeError, match="float"):
        ConstantMetric([[1.0, 0], [0, 1]])
    with pytest.raises(TypeError, match="float"):
        ConstantMetric([[1, sympy.Float("0.5")], [sympy.Float("0.5"), 1]])


def test_metric_field():
    lp = LiePoisson(get("so3"))
    l1, l2, _ = lp.coords
    g = MetricField(sympy.diag(1 + l1**2, 1, 1), lp.coords)
    assert not g.is_constant()
    assert not g.is_constant(lp.coords) and g.is_constant((l2,))
    assert g.inverse() == sympy.diag(1 / (1 + l1**2), 1, 1)
    with pytest.raises(ValueError, match="depends on the point"):
        g.signature()
    # a non-diagonal field: inverse checked by multiplication
    g2 = MetricField([[1 + l1**2, l2, 0], [l2, 2, 0], [0, 0, 1]], lp.coords)
    assert (g2.matrix() * g2.inverse()).applyfunc(sympy.cancel) == sympy.eye(3)


def test_metric_and_poisson_dimensions_must_agree():
    with pytest.raises(ValueError, match="metric has dimension 4, Poisson structure 3"):
        ContravariantLeviCivita(LiePoisson(get("so3")), EuclideanMetric(4))
    with pytest.raises(ValueError, match="dimension"):
        ContravariantLeviCivita(LiePoisson(get("heavy_top")), KillingMetric(get("so3")))
