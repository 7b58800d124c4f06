"""The exact backend at any size (issue 22): dense and large-entry rational metrics stay on
the sparse exact path (no symbolic fallback), agree with independent computations, FLINT
linear algebra gives the same verdicts, and derived quantities are cached.

Expected values come from elsewhere: the general symbolic backend (``fast=False``, an
independent implementation of the same formulas over sympy), the matrix-free operator
curvature in floats (``kind="operator"``, another algorithm), dense Python-int products,
and eigenvalues in floats where they decide with a margin.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy

from rpgeom import algebras
from rpgeom.core.exact_linalg import fmpq_matrix, is_positive_semidefinite, rational_inverse
from rpgeom.core.multimodular import sparse_product
from rpgeom.core.sparse_rational import SparseRational
from rpgeom.dynamics import admissibility as adm
from rpgeom.geometry.connection import ContravariantLeviCivita
from rpgeom.geometry.metric import ConstantMetric
from rpgeom.geometry.poisson import LiePoisson
from rpgeom.geometry.tensor_curvature import TensorCurvature


def _dense_metric(dim: int, amp: int = 3, seed: int = 0) -> list[list[int]]:
    """g = B B^T + 8 I with B's entries in {-amp..amp}: dense, SPD, integer."""
    b = np.random.default_rng(seed).integers(-amp, amp + 1, size=(dim, dim))
    return (b @ b.T + 8 * np.eye(dim, dtype=np.int64)).tolist()


def _connection(name: str, n: int | None, g: list[list[int]] | None = None,
                fast: bool = True) -> ContravariantLeviCivita:
    alg = algebras.get(name, n=n) if n is not None else algebras.get(name)
    metric = ConstantMetric(g if g is not None else _dense_metric(alg.dim))
    return ContravariantLeviCivita(LiePoisson(alg), metric, fast=fast)


def _exact_dense(curv: TensorCurvature) -> np.ndarray:
    """R^{ijk}_l as floats from the exact integer arrays."""
    a = curv.endomorphism_arrays()
    out = np.zeros((curv.dim,) * 4)
    out[tuple(a.indices.T)] = a.floats()
    return out


def _operator_dense(conn: ContravariantLeviCivita) -> np.ndarray:
    """R^{ijk}_l from the matrix-free operator curvature, one basis triple at a time."""
    op = conn.curvature(kind="operator")
    n = conn.dim
    eye = np.eye(n)
    out = np.zeros((n,) * 4)
    for i in range(n):
        for j in range(n):
            for k in range(n):
                out[i, j, k] = op.action(eye[i], eye[j], eye[k])
    return out


def _assert_matches_operator(conn: ContravariantLeviCivita) -> None:
    curv = conn.curvature()
    exact = _exact_dense(curv)
    assert conn.uses_fast_path  # never the symbolic fallback for rational data
    ref = _operator_dense(conn)
    scale = float(np.abs(ref).max())
    assert scale > 0
    np.testing.assert_allclose(exact, ref, rtol=0, atol=1e-12 * scale)
    # the exact structure: Bianchi I and the pair symmetry hold exactly
    assert curv.check_bianchi_first().holds and curv.check_pair_symmetry().holds


@pytest.mark.parametrize(("name", "n"), [("su", 3), ("sp", 2), ("so", 4), ("so", 5)])
def test_dense_metric_matches_the_operator_curvature(name: str, n: int) -> None:
    # su(3): dim 8, sp(4): dim 10, so(4): 6, so(5): 10 (dense metrics up to dimension 10)
    _assert_matches_operator(_connection(name, n))


@pytest.mark.slow
@pytest.mark.parametrize(("name", "n"), [("so", 6), ("so", 7)])
def test_dense_metric_matches_the_operator_curvature_at_dim_15_and_21(name: str, n: int) -> None:
    alg = algebras.get(name, n=n)
    # entries up to about 10^3, as the benchmark's
    amp = int(np.sqrt(1000 // alg.dim))
    _assert_matches_operator(_connection(name, n, _dense_metric(alg.dim, amp)))


def test_dense_metric_equals_the_symbolic_backend_so3() -> None:
    fast, slow = _connection("so3", None), _connection("so3", None, fast=False)
    assert fast.backend.sparse and not slow.backend.sparse
    assert (fast.curvature().endomorphism_array() == slow.curvature().endomorphism_array()).all()


@pytest.mark.slow
@pytest.mark.parametrize(("name", "n"), [("so", 4), ("su", 3), ("sp", 2)])
def test_dense_metric_equals_the_symbolic_backend(name: str, n: int) -> None:
    fast, slow = _connection(name, n), _connection(name, n, fast=False)
    assert fast.uses_fast_path and not slow.backend.sparse
    assert (fast.curvature().endomorphism_array() == slow.curvature().endomorphism_array()).all()


def test_huge_entries_stay_exact_and_equal_the_symbolic_backend() -> None:
    # numerators far beyond int64 (2^90 entries and a dense block): Python ints, exactly
    g = [[2**90 + 3, 2**89, 0], [2**89, 2**90 + 7, 5], [0, 5, 2**91 + 1]]
    fast, slow = _connection("so3", None, g), _connection("so3", None, g, fast=False)
    a = fast.curvature().endomorphism_arrays()
    assert fast.uses_fast_path and a.numerators.dtype == object
    assert (fast.curvature().endomorphism_array() == slow.curvature().endomorphism_array()).all()
    assert fast.curvature().check_bianchi_second().holds


def test_multimodular_product_equals_python_integers() -> None:
    rng = np.random.default_rng(1)
    a = rng.integers(-2**62, 2**62, size=(7, 5)).astype(object) * (2**70 + 1)
    b = rng.integers(-2**62, 2**62, size=(5, 6)).astype(object) * 3**50
    a[a.shape[0] // 2] = 0  # a zero row, and a cancellation below
    b[:, 0] = 0
    expected = a.dot(b)
    ra, ca = np.nonzero(a != 0)
    rb, cb = np.nonzero(b != 0)
    bound = 5 * int(np.abs(a).max()) * int(np.abs(b).max())
    r, c, v = sparse_product((ra, ca, a[ra, ca]), (rb, cb, b[rb, cb]), (7, 5, 6), bound)
    got = np.zeros((7, 6), dtype=object)
    got[r, c] = v
    assert (got == expected).all() and not (v == 0).any()


def test_sparse_rational_sums_beyond_int64_are_exact() -> None:
    x = SparseRational.from_dict({(0,): sympy.Integer(2**61 + 1), (1,): sympy.Rational(1, 3)},
                                 (2,))
    y = x + x + x + x  # bound 2^63: summed in Python ints
    assert y.to_dict() == {(0,): 4 * (2**61 + 1), (1,): sympy.Rational(4, 3)}
    assert y.scaled(2**70).to_dict()[(0,)] == 2**72 * (2**61 + 1)


# -- exact linear algebra through FLINT ------------------------------------------------------
def test_psd_verdicts_equal_float_eigenvalues_with_a_margin() -> None:
    rng = np.random.default_rng(2)
    for _ in range(40):
        b = rng.integers(-3, 4, size=(5, 5))
        m = b + b.T + int(rng.integers(-2, 6)) * np.eye(5, dtype=np.int64)
        ev = np.linalg.eigvalsh(m.astype(float))
        if abs(ev).min() < 1e-6:
            continue  # floats do not decide a (near-)singular case
        assert adm.ldl_positive_semidefinite(m.tolist()) is bool(ev.min() > 0)


def test_psd_exact_on_singular_and_rational_matrices() -> None:
    b = sympy.Matrix([[1, 2, 0], [sympy.Rational(1, 3), -1, 1]])
    gram = (b.T * b).tolist()  # rank 2 of 3: PSD, singular, by construction
    assert adm.ldl_positive_semidefinite(gram)
    shifted = (sympy.Matrix(gram) - sympy.Rational(1, 10**30) * sympy.eye(3)).tolist()
    assert not adm.ldl_positive_semidefinite(shifted)  # an eigenvalue -1e-30 exactly
    assert adm.ldl_positive_semidefinite([]) and is_positive_semidefinite(fmpq_matrix([[0]]))
    with pytest.raises(ValueError):
        adm.ldl_positive_semidefinite([["x", 1], [1, 1]])


def test_rational_inverse_equals_sympy() -> None:
    g = sympy.Matrix(_dense_metric(6))
    inv = rational_inverse(g)
    assert inv == g.inv() and g * inv == sympy.eye(6)
    with pytest.raises(ValueError):
        rational_inverse(sympy.Matrix([[1, 2], [2, 4]]))


# -- caching --------------------------------------------------------------------------------
def test_ricci_and_scalar_are_computed_once(monkeypatch: pytest.MonkeyPatch) -> None:
    conn = _connection("so", 4)
    curv = conn.curvature()
    calls = []
    original = TensorCurvature.endomorphism_arrays

    def counted(self: TensorCurvature) -> object:
        calls.append(1)
        return original(self)

    monkeypatch.setattr(TensorCurvature, "endomorphism_arrays", counted)
    scal = curv.scalar_curvature()
    assert curv.scalar_curvature() == scal and len(calls) == 1
    ric = curv.ricci_matrix()
    ric[0, 0] = 12345  # a copy: the cache is not changed by a caller
    assert curv.ricci_matrix()[0, 0] != 12345 and len(calls) == 1
    # the independent formula: scal = g_jk Ric^jk with Ric^jk = R^{ijk}_i from the dense array
    e = curv.endomorphism_array()
    n = conn.dim
    ricci = sympy.Matrix(n, n, lambda j, k: sum(e[i, j, k, i] for i in range(n)))
    assert ricci == curv.ricci_matrix()
    inv = conn.metric.inverse()
    assert conn.metric.inverse() is inv  # the cometric inverse is cached on the metric
    assert scal == sum(inv[j, k] * ricci[j, k] for j in range(n) for k in range(n))
