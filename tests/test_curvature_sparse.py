"""The covariant derivative of R in the sparse backend equals that of the symbolic backend."""

import pytest
import sympy

from rpgeom import ConstantMetric, ContravariantLeviCivita, EuclideanMetric, LiePoisson, algebras
from rpgeom.core.tensor_ops import nonzero_dict


def _metric(n):
    return ConstantMetric(sympy.Matrix(n, n, lambda i, j: 2 if i == j else
                                       (sympy.Rational(1, 2) if abs(i - j) == 1 else 0)))


@pytest.mark.parametrize("name", [
    # the symbolic D R of the 6-dimensional heavy top with a non-diagonal metric takes
    # ~17 s: a long check (CI step 3), the other cases run everywhere
    pytest.param("heavy_top", marks=pytest.mark.slow), "sl2", "bianchi_IV", "e2"])
@pytest.mark.parametrize("diagonal", [True, False])
def test_sparse_dr_equals_dense_dr(name, diagonal):
    p = LiePoisson(algebras.get(name))
    metric = EuclideanMetric(p.dim) if diagonal else _metric(p.dim)
    curv = ContravariantLeviCivita(p, metric).curvature()
    slow = ContravariantLeviCivita(p, metric, fast=False).curvature()
    assert curv.connection.backend.sparse and not slow.connection.backend.sparse
    dense = nonzero_dict(slow.covariant_derivative_array())
    assert curv.covariant_derivative_components() == dense
    assert nonzero_dict(curv.covariant_derivative_array()) == dense


def test_dr_is_not_trivially_zero():
    # for the non-diagonal metric on heavy_top, D R itself does not vanish, so the
    # Bianchi II check adds up nonzero terms (it is not vacuous)
    p = LiePoisson(algebras.get("heavy_top"))
    curv = ContravariantLeviCivita(p, _metric(6)).curvature()
    assert len(curv.covariant_derivative_components()) > 0
    assert curv.check_bianchi_second().holds
