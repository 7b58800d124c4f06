"""The covariant derivative of R in the sparse backend equals that of the symbolic backend."""

import pytest
import sympy

from rpgeom import (
    ConstantMetric,
    ContravariantLeviCivita,
    EuclideanMetric,
    LieAlgebra,
    LiePoisson,
    algebras,
)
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


# -- exact integer arrays (no sympy) and the overflow guard ------------------------------
import numpy as np  # noqa: E402

from rpgeom import MetricField  # noqa: E402
from rpgeom.core.integer_coo import LIMIT, contract  # noqa: E402
from rpgeom.core.sparse_rational import SparseRational  # noqa: E402


def _as_dict(arrays):
    idx, nums, den = arrays
    return {tuple(int(x) for x in row): sympy.Rational(int(v), den)
            for row, v in zip(idx, nums, strict=True)}


_ARRAY_CASES = [(d, n) for d in (True, False) for n in ("so3", "sl2", "heavy_top", "bianchi_IV")]


@pytest.mark.parametrize("diagonal,name", _ARRAY_CASES)
def test_component_arrays_are_the_components(name, diagonal):
    p = LiePoisson(algebras.get(name))
    metric = EuclideanMetric(p.dim) if diagonal else _metric(p.dim)
    curv = ContravariantLeviCivita(p, metric).curvature()
    four, endo = curv.component_arrays(), curv.endomorphism_arrays()
    assert _as_dict(four) == curv.components()
    assert _as_dict(endo) == curv.endomorphism_components()
    assert four.indices.dtype == np.int64 and four.numerators.dtype == np.int64
    flat = np.ravel_multi_index(tuple(four.indices.T), (p.dim,) * 4)
    assert (np.diff(flat) > 0).all()  # sorted row-major, distinct


@pytest.mark.parametrize("diagonal,name", [
    # the general-path curvature of the heavy top with the non-diagonal metric takes ~13 s:
    # a long check (CI step 3, -m slow); the other seven cases run everywhere
    pytest.param(d, n, marks=pytest.mark.slow) if (n, d) == ("heavy_top", False) else (d, n)
    for d, n in _ARRAY_CASES])
def test_component_arrays_equal_the_general_path(name, diagonal):
    p = LiePoisson(algebras.get(name))
    metric = EuclideanMetric(p.dim) if diagonal else _metric(p.dim)
    curv = ContravariantLeviCivita(p, metric).curvature()
    slow = ContravariantLeviCivita(p, metric, fast=False).curvature()
    assert _as_dict(slow.component_arrays()) == curv.components()


def test_component_arrays_refuse_non_rational_entries():
    lp = LiePoisson(algebras.get("so3"))
    z = lp.coords
    curv = ContravariantLeviCivita(lp, MetricField(sympy.diag(1 + z[0] ** 2, 1, 1), z)).curvature()
    with pytest.raises(ValueError, match="not rational"):
        curv.component_arrays()


@pytest.mark.parametrize("name", ["se3", "heavy_top"])
def test_numeric_action_and_orbit_count_from_arrays(name):
    p = LiePoisson(algebras.get(name))
    curv = ContravariantLeviCivita(p, _metric(p.dim)).curvature()
    rng = np.random.default_rng(1)
    a, b, c = rng.normal(size=(3, p.dim))
    expected = np.zeros(p.dim)
    for (i, j, k, l), v in curv.endomorphism_components().items():
        expected[l] += float(v) * a[i] * b[j] * c[k]
    assert np.allclose(curv.action(a, b, c), expected, rtol=1e-13, atol=1e-14)
    assert curv.independent_components() == len(curv.orbits())
    assert curv.check_antisymmetry().holds and curv.check_pair_symmetry().holds


def test_symmetry_checks_on_integers_report_the_same_residuals():
    # a tensor that is not pair-symmetric: the integer residual equals the dict formula
    p = LiePoisson(algebras.get("so3"))
    curv = ContravariantLeviCivita(p, EuclideanMetric(3)).curvature()
    b = curv.connection.backend
    t = SparseRational.from_dict({(0, 1, 0, 2): 1, (2, 0, 1, 0): sympy.Rational(1, 3)},
                                 (3, 3, 3, 3))
    res = b.components(t - b.einsum("klij->ijkl", t))
    assert res == {(0, 1, 0, 2): 1, (0, 2, 0, 1): -1, (2, 0, 1, 0): sympy.Rational(1, 3),
                   (1, 0, 2, 0): -sympy.Rational(1, 3)}


def _coo(keys, vals, shape):
    k, v = np.array(keys, dtype=np.int64), np.array(vals, dtype=np.int64)
    return tuple(shape), k, v, int(np.abs(v).max())


def test_a_product_beyond_int64_is_exact_not_wrapped():
    # two terms of 2**31 * 2**31 would be 2**63: int64 would wrap; the sum is formed in
    # Python ints instead (the multi-modular product), exactly
    a = _coo([0, 1], [2**31, 2**31], (1, 2))
    b = _coo([0, 1], [2**31, 2**31], (2, 1))
    _, keys, vals, bound = contract(a, b, [1], [0])
    assert keys.tolist() == [0] and vals.tolist() == [2**63] and bound == 2**63
    assert vals.dtype == object
    # just inside the bound the product is exact
    a = _coo([0, 1], [2**30, 2**30], (1, 2))
    b = _coo([0, 1], [2**30, -(2**30 - 1)], (2, 1))
    _, keys, vals, _ = contract(a, b, [1], [0])
    assert keys.tolist() == [0] and vals.tolist() == [2**30 * 2**30 - 2**30 * (2**30 - 1)]
    assert 2 * 2**30 * 2**30 < LIMIT


def test_sums_scaling_and_denominators_beyond_int64_are_exact():
    big = SparseRational.from_dict({(0,): 2**61, (1,): 1}, (2,))
    assert (big + big).to_dict() == {(0,): 2**62, (1,): 2}
    assert big.scaled(2).to_dict() == {(0,): 2**62, (1,): 2}
    third = big + SparseRational.from_dict({(0,): sympy.Rational(1, 3)}, (2,))  # 3 * 2**61
    assert third.to_dict() == {(0,): 2**61 + sympy.Rational(1, 3), (1,): 1}
    assert SparseRational.from_dict({(0,): 2**62}, (1,)).to_dict() == {(0,): 2**62}


def test_a_metric_beyond_int64_stays_on_the_sparse_path():
    # g = diag(2**40, 1, 1) on so3: R's numerators over its common denominator exceed
    # int64; they are Python ints on the sparse backend (no symbolic fallback), exactly
    p = LiePoisson(algebras.get("so3"))
    metric = ConstantMetric(sympy.diag(2**40, 1, 1))
    curv = ContravariantLeviCivita(p, metric).curvature()
    slow = ContravariantLeviCivita(p, metric, fast=False).curvature()
    assert curv.components() == slow.components()
    assert curv.connection.backend.sparse


@pytest.mark.parametrize("scale", [1, 2**40])  # packed key-value sort, and the fallback
def test_coalesce_sums_repeats_exactly(scale):
    from rpgeom.core.integer_coo import coalesce

    rng = np.random.default_rng(0)
    keys = rng.integers(0, 2**30, 5000).repeat(3)
    vals = rng.integers(-5, 6, keys.size) * scale
    ks, vs = coalesce(keys, vals)
    expected: dict[int, int] = {}
    for k, v in zip(keys.tolist(), vals.tolist(), strict=True):
        expected[k] = expected.get(k, 0) + v
    assert dict(zip(ks.tolist(), vs.tolist(), strict=True)) == {
        k: v for k, v in expected.items() if v}
    assert (np.diff(ks) > 0).all()


@pytest.mark.parametrize("name", ["so3", "heavy_top", "bianchi_IV"])
def test_components_view_is_the_components_dict(name):
    p = LiePoisson(algebras.get(name))
    curv = ContravariantLeviCivita(p, _metric(p.dim)).curvature()
    comps, view = dict(curv.components()), curv.components()
    assert len(view) == len(comps) and view == comps and comps == view
    assert dict(view.items()) == comps and list(view) == list(comps)
    assert list(view.values()) == list(comps.values())
    for idx, v in list(comps.items())[:20]:
        assert idx in view and view[idx] == v and view.get(idx) == v
    for missing in [(0, 0, 0, 0), (p.dim, 0, 0, 0), (0, 1), "x", (0.0, 1, 2, 3)]:
        assert missing not in view
        with pytest.raises(KeyError):
            view[missing]
    idx, nums, den = view.arrays()
    assert _as_dict((idx, nums, den)) == comps


def test_an_identity_check_beyond_int64_stays_exact_on_the_sparse_path():
    """An algebra and metric (found by the thorough hypothesis profile) whose Bianchi II
    residual exceeds the int64 sum bound although the tensors themselves fit: every
    identity still holds (they hold for any Levi-Civita connection of a Poisson tensor),
    computed on the sparse backend in Python ints."""
    half = sympy.Rational(1, 2)
    rows = {(0, 1): (9, -9 * half, 9), (0, 2): (18, -9, 18), (1, 2): (-6, 3, -6),
            (3, 1): (3, -3 * half, 3), (3, 2): (6, -3, 6)}
    table = {}
    for (i, j), values in rows.items():
        for k, v in zip((1, 2, 3), values, strict=True):
            table[(i, j, k)], table[(j, i, k)] = v, -v
    alg = LieAlgebra(table, dim=4)
    g = sympy.Matrix([[sympy.Rational(5, 4), 1, 0, 0], [1, sympy.Rational(53, 4), 2, half * 3],
                      [0, 2, sympy.Rational(21, 4), -1], [0, half * 3, -1, 7]])
    conn = ContravariantLeviCivita(LiePoisson(alg), ConstantMetric(g))
    curv = conn.curvature()
    for check in (curv.check_bianchi_second, curv.check_bianchi_first,
                  curv.check_antisymmetry, curv.check_pair_symmetry,
                  conn.check_torsion_free, conn.check_metric_compatibility):
        assert check().holds, check.__name__
    assert conn.backend.sparse
