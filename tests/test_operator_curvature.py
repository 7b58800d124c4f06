"""The operator curvature in commutator form (issue 14, item 2).

Both backends (structure constants, matrices) against the exact tensors; the two backends
against each other; the bi-invariant reduction to a double bracket; the dissipation verdict;
the metric operators' errors.

Tolerance: 1e-12 relative to the size of the reference. Each component of Γ is a sum of
O(n) products of O(1) numbers and R composes two such sums, so float rounding leaves
~n * 1e-16 relative (n <= 50 here); 1e-12 keeps three orders of margin and still fails on any
wrong sign or coefficient (those are O(1)).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy

from rpgeom import (
    BasisWeight,
    CallableMetric,
    ConstantMetric,
    ContravariantLeviCivita,
    EuclideanMetric,
    LiePoisson,
    OperatorCurvature,
    TraceForm,
    algebras,
)
from rpgeom.geometry.metric_operator import CoordinateMetric

TOL = 1e-12
# parameters for the registered algebras that need one (rational, so the exact path applies)
PARAMS = {"bianchi_VI": {"h": 2}, "bianchi_VII": {"h": 1}}
FAMILIES = {"so": range(3, 11), "su": range(2, 6), "sl": range(2, 6), "sp": range(1, 5),
            "u": range(1, 6)}


def _registry_cases() -> list[tuple[str, dict]]:
    out = []
    for name in algebras.names():
        if name in FAMILIES:
            out += [(name, {"n": n}) for n in FAMILIES[name]]
        else:
            out.append((name, PARAMS.get(name, {})))
    return out


def _case_id(case: tuple[str, dict]) -> str:
    name, params = case
    return name + "".join(f"-{k}{v}" for k, v in params.items())


def _spd(n: int, seed: int, dense: bool) -> np.ndarray:
    """A seeded random SPD integer cometric: dense for small n (the exact tensors of a
    dense metric get slow fast), diagonal otherwise."""
    rng = np.random.default_rng(seed)
    if not dense:
        return np.diag(rng.integers(1, 6, size=n))
    a = rng.integers(-1, 2, size=(n, n))
    return a @ a.T + n * np.eye(n, dtype=int)


def _close(x, ref, tol=TOL):
    x, ref = np.asarray(x), np.asarray(ref)  # real, or complex matrices
    assert np.abs(x - ref).max() <= tol * max(1.0, float(np.abs(ref).max())), \
        f"max |diff| {np.abs(x - ref).max():.3g}, reference size {np.abs(ref).max():.3g}"


def _contract(components: dict, vecs: list, free: int, n: int) -> np.ndarray:
    """Σ R^{ijkl} over the indices except ``free`` times the given covectors."""
    out = np.zeros(n)
    for idx, v in components.items():
        term = float(v)
        for pos, vec in zip([p for p in range(4) if p != free], vecs, strict=True):
            term *= vec[idx[pos]]
        out[idx[free]] += term
    return out


def _check_against_exact(conn, backends, n, seed=3):
    curv = conn.curvature()
    gam = np.array(conn.christoffel_array(), dtype=float)
    r4 = curv.components()
    rng = np.random.default_rng(seed)
    for _ in range(2):
        a, b, c, d = rng.normal(size=(4, n))
        ref_action = curv.action(a, b, c)
        ref_field = _contract(r4, [a, b, a], 0, n)  # R^{ijkl} a_j b_k a_l
        ref_four = float(_contract(r4, [b, c, d], 0, n) @ a)
        for op in backends:
            _close(op.christoffel(a, b), np.einsum("ijk,i,j->k", gam, a, b))
            _close(op.action(a, b, c), ref_action)
            _close(op.metriplectic_field(a, b), ref_field)
            assert abs(op.four_bracket(a, b, c, d) - ref_four) <= TOL * max(1.0, abs(ref_four))


def _exact_case(name: str, params: dict, kind: str):
    alg = algebras.get(name, **params)
    n = alg.dim
    rep = getattr(alg, "representation", None)
    if kind == "euclidean":
        g = np.eye(n, dtype=int) if rep is None else np.diag(rep.gram)
    else:
        g = _spd(n, 11, dense=n <= 6)
    metric = (EuclideanMetric(n) if kind == "euclidean" and rep is None
              else ConstantMetric(sympy.Matrix(g.tolist())))
    conn = ContravariantLeviCivita(LiePoisson(alg), metric)
    backends = [conn.curvature("operator")]
    if rep is not None:
        op = TraceForm() if kind == "euclidean" else CoordinateMetric(rep, g)
        backends.append(OperatorCurvature.for_matrices(rep, op))
    return conn, backends, n


def _is_small(case) -> bool:
    return algebras.get(case[0], **case[1]).dim <= 10


CASES = _registry_cases()
SMALL = [c for c in CASES if _is_small(c)]
LARGE = [c for c in CASES if not _is_small(c)]


@pytest.mark.parametrize("case", SMALL, ids=_case_id)
@pytest.mark.parametrize("kind", ["euclidean", "spd"])
def test_both_backends_match_exact_tensors_small(case, kind):
    conn, backends, n = _exact_case(*case, kind)
    assert len(backends) == (2 if getattr(conn.poisson.algebra, "representation", None)
                             else 1)
    _check_against_exact(conn, backends, n)


@pytest.mark.slow
@pytest.mark.parametrize("case", LARGE, ids=_case_id)
@pytest.mark.parametrize("kind", ["euclidean", "spd"])
def test_both_backends_match_exact_tensors_large(case, kind):
    conn, backends, n = _exact_case(*case, kind)
    _check_against_exact(conn, backends, n)


def test_registry_sweep_covers_the_families():
    names = {name for name, _ in CASES}
    assert {"so", "su", "sl", "sp", "u", "so3", "heavy_top"} <= names
    assert max(algebras.get(*c[:1], **c[1]).dim for c in CASES) >= 40


# -- the matrix backend against the structure-constant backend ---------------------------
def _metrics(rep):
    rng = np.random.default_rng(5)
    n = rep.dim
    a = rng.normal(size=(n, n))
    return [TraceForm(), BasisWeight(rep, rng.uniform(0.5, 2.0, size=n)),
            CoordinateMetric(rep, a @ a.T / n + np.eye(n))]


@pytest.mark.parametrize("family, n", [("so", 12), ("su", 6), ("sl", 4), ("sp", 2)])
def test_matrix_backend_equals_structure_constant_backend(family, n):
    alg = algebras.get(family, n=n)
    rep = alg.representation
    rng = np.random.default_rng(6)
    for metric in _metrics(rep):
        mat = OperatorCurvature.for_matrices(rep, metric)
        sc = OperatorCurvature.for_algebra(alg, mat.operations.cometric(), sign=-1)
        z, a, b, c = rng.normal(size=(4, rep.dim))
        _close(mat.christoffel(a, b), sc.christoffel(a, b))
        _close(mat.action(a, b, c), sc.action(a, b, c))
        _close(mat.metriplectic_field(a, b), sc.metriplectic_field(a, b))
        _close(mat.hamiltonian_field(z, a), sc.hamiltonian_field(z, a))
        _close(mat.vector_field(z, a, b, 0.5), sc.vector_field(z, a, b, 0.5))
        # the matrix-level API is the same computation
        A, B = rep.to_matrix(a), rep.to_matrix(b)
        _close(rep.dual_from_matrix(mat.metriplectic_field_matrix(A, B)),
               sc.metriplectic_field(a, b))
        _close(rep.from_matrix(mat.christoffel_matrix(A, B)), sc.christoffel(a, b))
        _close(rep.from_matrix(mat.action_matrix(A, B, rep.to_matrix(c))), sc.action(a, b, c))


def test_matrix_methods_take_batches():
    rep = algebras.get("su", n=3).representation
    op = OperatorCurvature.for_matrices(rep, BasisWeight(rep, np.arange(1.0, rep.dim + 1)))
    rng = np.random.default_rng(8)
    hs = rep.to_matrix(rng.normal(size=(2, 4, rep.dim)))  # (2, 4, N, N)
    batch = op.metriplectic_field_matrix(hs[0], hs[1])
    assert batch.shape == (4, rep.n, rep.n)
    for k in range(4):
        _close(batch[k], op.metriplectic_field_matrix(hs[0, k], hs[1, k]))


def test_registered_system_sign_is_respected():
    # sign +1 and -1 give Γ of opposite sign and the same curvature
    alg = algebras.get("su", n=3)
    rng = np.random.default_rng(1)
    a, b, c = rng.normal(size=(3, alg.dim))
    plus = OperatorCurvature.for_matrices(alg.representation, sign=1)
    minus = OperatorCurvature.for_matrices(alg.representation, sign=-1)
    _close(plus.christoffel(a, b), -minus.christoffel(a, b))
    _close(plus.action(a, b, c), minus.action(a, b, c))


# -- the bi-invariant reduction -------------------------------------------------------------
@pytest.mark.parametrize("family, n", [("so", 12), ("su", 6), ("u", 4), ("so", 40)])
def test_trace_form_field_is_the_double_bracket(family, n):
    rep = algebras.get(family, n=n).representation
    op = OperatorCurvature.for_matrices(rep, TraceForm())
    assert op.dissipation_verdict().verdict == "certified"
    rng = np.random.default_rng(2)
    for _ in range(3):
        H, S = (rep.to_matrix(x) for x in rng.normal(size=(2, rep.dim)))
        field = op.metriplectic_field_matrix(H, S)
        hs = H @ S - S @ H
        double = 0.25 * (hs @ H - H @ hs)  # ¼ G[[H, S], H] with G = 1
        _close(field, double)
        # D_a b = (sign/2)[a, b]: the adjoint terms cancel
        _close(op.christoffel_matrix(H, S), -0.5 * hs)
        # S-dot = (1/4)|[H, S]|^2 >= 0 and dH . field = 0
        s_dot = op.operations.pair(field, S)
        assert s_dot >= 0
        assert abs(s_dot - 0.25 * np.real(np.vdot(hs, hs))) <= TOL * s_dot
        assert abs(op.operations.pair(field, H)) <= TOL * np.abs(field).max() * np.abs(H).sum()


@pytest.mark.parametrize("family, n", [("so", 4), ("su", 3), ("u", 2)])
def test_double_bracket_is_exact_on_small_algebras(family, n):
    """Exactly: R^{ijkl} a_j b_k a_l = ¼ (♯[[a, b], a])^i with the trace form (rational a, b)."""
    alg = algebras.get(family, n=n)
    gram = alg.representation.gram
    g = sympy.diag(*[int(x) for x in gram])
    curv = ContravariantLeviCivita(LiePoisson(alg), ConstantMetric(g)).curvature()
    r4 = curv.components()
    a = [sympy.Rational(k + 1, 3) * (-1) ** k for k in range(alg.dim)]
    b = [sympy.Rational(2, k + 2) for k in range(alg.dim)]
    field = [sympy.Integer(0)] * alg.dim
    for (i, j, k, l), v in r4.items():
        field[i] += v * a[j] * b[k] * a[l]
    double = g * sympy.Matrix(alg.bracket(alg.bracket(a, b), a)) / 4
    assert [sympy.nsimplify(x) for x in field] == list(double)


def test_ricci_and_sectional_curvature_through_the_base_class():
    # su(2) with the trace form: bi-invariant, K = ¼|[a, b]|^2 / area
    rep = algebras.get("su", n=2).representation
    op = OperatorCurvature.for_matrices(rep)
    a, b = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    A, B = rep.to_matrix(a), rep.to_matrix(b)
    ab = A @ B - B @ A
    area = rep.inner(A, A) * rep.inner(B, B) - rep.inner(A, B) ** 2
    assert abs(op.sectional_curvature(a, b) - 0.25 * rep.inner(ab, ab) / area) < 1e-14
    m = op.metriplectic_matrix(a + b)
    np.testing.assert_allclose(m, m.T, atol=1e-14)
    assert np.linalg.eigvalsh(m).min() > -1e-14


# -- admissibility ---------------------------------------------------------------------------
def test_dissipation_verdicts():
    so = algebras.get("so", n=5).representation
    sl = algebras.get("sl", n=3).representation
    assert OperatorCurvature.for_matrices(sl).dissipation_verdict().verdict == "undecided"
    weighted = OperatorCurvature.for_matrices(so, BasisWeight(so, np.arange(1, so.dim + 1)))
    verdict = weighted.dissipation_verdict()
    assert verdict.verdict == "undecided" and "LDL" in verdict.reason
    equal = OperatorCurvature.for_matrices(so, BasisWeight(so, np.full(so.dim, 3.0)))
    assert equal.dissipation_verdict().verdict == "certified"
    milnor = ContravariantLeviCivita(LiePoisson(algebras.get("so3")),
                                     ConstantMetric(sympy.diag(1, 1, 5))).curvature("operator")
    assert milnor.dissipation_verdict().verdict == "undecided"
    round_ = ContravariantLeviCivita(LiePoisson(algebras.get("so3")),
                                     EuclideanMetric(3)).curvature("operator")
    assert round_.dissipation_verdict().verdict == "certified"
    user = CallableMetric(lambda x: 2 * x, lambda x: x / 2, bi_invariant=True, positive=True,
                          name="twice the trace form")
    assert "user's claim" in OperatorCurvature.for_matrices(so, user).dissipation_verdict().reason


def test_entropy_production_nonnegative_for_certified_and_energy_kept_always():
    rep = algebras.get("su", n=8).representation
    rng = np.random.default_rng(4)
    lap = rng.uniform(1, 3, size=rep.dim)
    for metric in (TraceForm(), BasisWeight(rep, lap)):
        op = OperatorCurvature.for_matrices(rep, metric)
        H, S = (rep.to_matrix(x) for x in rng.normal(size=(2, rep.dim)))
        field = op.metriplectic_field_matrix(H, S)
        assert abs(op.operations.pair(field, H)) <= 1e-11 * np.abs(field).max() * rep.dim
        if op.dissipation_verdict().verdict == "certified":
            assert op.operations.pair(field, S) >= 0


# -- errors ----------------------------------------------------------------------------------
@pytest.mark.parametrize("make, fragment", [
    (lambda rep: CoordinateMetric(rep, np.eye(rep.dim + 1)), "shape"),
    (lambda rep: CoordinateMetric(rep, np.triu(np.ones((rep.dim, rep.dim)))), "symmetric"),
    (lambda rep: CoordinateMetric(rep, np.zeros((rep.dim, rep.dim))), "singular"),
    (lambda rep: CoordinateMetric(rep, np.full((rep.dim, rep.dim), np.nan)), "non-finite"),
    (lambda rep: BasisWeight(rep, np.ones(rep.dim - 1)), "weights"),
    (lambda rep: BasisWeight(rep, np.zeros(rep.dim)), "nonzero"),
    (lambda rep: OperatorCurvature.for_matrices(
        rep, CallableMetric(lambda x: 2 * x, lambda x: x)), "inverse"),
    (lambda rep: OperatorCurvature.for_matrices(
        rep, CallableMetric(lambda x: x[:1], lambda x: x)), "shape"),
    (lambda rep: OperatorCurvature.for_matrices(rep, sign=2), "sign"),
    (lambda rep: OperatorCurvature.for_matrices(rep).metriplectic_field_matrix(
        np.eye(2), np.eye(2)), r"\(3, 3\)"),
    (lambda rep: OperatorCurvature.for_matrices(rep).action([1.0], [1.0], [1.0]), "entries"),
])
def test_bad_metrics_and_inputs(make, fragment):
    # (the matrix backend's connection is None, stated, not a property that raises:
    # tests/test_entry_points.py)
    rep = algebras.get("so", n=3).representation
    with pytest.raises(ValueError, match=fragment):
        make(rep)


def test_type_errors_and_budgets():
    rep = algebras.get("so", n=3).representation
    with pytest.raises(TypeError, match="MetricOperator"):
        OperatorCurvature.for_matrices(rep, np.eye(3))  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="callable"):
        CallableMetric(1, lambda x: x)  # type: ignore[arg-type]
    sc = ContravariantLeviCivita(LiePoisson(algebras.get("so3")),
                                 EuclideanMetric(3)).curvature("operator")
    with pytest.raises(TypeError, match="matrix backend"):
        sc.christoffel_matrix(np.eye(3), np.eye(3))
    big = OperatorCurvature.for_matrices(algebras.get("so", n=20).representation)
    with pytest.raises(ValueError, match="max_exact_curvature_dim = 120"):
        _ = big.poisson


def test_small_matrix_backend_builds_its_exact_pieces():
    rep = algebras.get("su", n=2).representation
    op = OperatorCurvature.for_matrices(rep, BasisWeight(rep, [1, 2, 3]))
    conn = ContravariantLeviCivita(op.poisson, op.metric)
    assert op.metric.matrix() == sympy.diag(*[int(w * g) for w, g in zip([1, 2, 3], rep.gram,
                                                                          strict=True)])
    _check_against_exact(conn, [op], rep.dim)


# -- BasisWeight's matrix form against its coordinate definition ---------------------------
class _CoordinatesOnly:
    """A representation without a sparse basis: BasisWeight falls back to coordinates."""

    def __init__(self, rep):
        self._rep = rep
        self.dim, self.n, self.dtype, self.gram = rep.dim, rep.n, rep.dtype, rep.gram

    def __getattr__(self, name):
        if name == "_basis":
            raise AttributeError(name)
        return getattr(self._rep, name)


@pytest.mark.parametrize("family, n", [("so", 2), ("so", 5), ("su", 2), ("su", 4), ("sl", 2),
                                       ("sl", 4), ("sp", 1), ("sp", 3), ("u", 1), ("u", 3)])
def test_basis_weight_matrix_form_equals_coordinate_path(family, n):
    rep = algebras.get(family, n=n).representation
    rng = np.random.default_rng(17)
    w = rng.uniform(0.5, 2.0, size=rep.dim) * rng.choice([-1.0, 1.0], size=rep.dim)
    metric, slow = BasisWeight(rep, w), BasisWeight(_CoordinatesOnly(rep), w)
    assert all(f is not None for f in metric._fast)  # the matrix form applies to every family
    assert all(f is None for f in slow._fast)
    a = rep.to_matrix(rng.normal(size=(3, rep.dim)))
    for fast, ww in ((metric.apply, w), (metric.solve, 1 / w)):
        ref = rep.to_matrix(ww * rep.from_matrix(a))
        scale = np.abs(ref).max()
        assert np.abs(fast(a) - ref).max() <= 1e-13 * scale  # batched
        assert np.abs(fast(a[1]) - ref[1]).max() <= 1e-13 * scale
    assert np.abs(slow.apply(a) - metric.apply(a)).max() <= 1e-13 * np.abs(a).max() * 2
    # a basis element is scaled by its own weight
    for k in range(rep.dim):
        e = rep.basis_matrix(k)
        assert np.abs(metric.apply(e) - w[k] * e).max() <= 1e-13 * abs(w[k]) * np.abs(e).max()


def test_basis_weight_field_equals_the_coordinate_path():
    rep = algebras.get("su", n=4).representation
    rng = np.random.default_rng(18)
    w = rng.uniform(0.5, 2.0, size=rep.dim)
    fast = OperatorCurvature.for_matrices(rep, BasisWeight(rep, w))
    slow = OperatorCurvature.for_matrices(rep, BasisWeight(_CoordinatesOnly(rep), w))
    h, s = rng.normal(size=(2, rep.dim))
    ref = slow.metriplectic_field(h, s)
    assert np.abs(fast.metriplectic_field(h, s) - ref).max() <= 1e-13 * np.abs(ref).max()


def test_basis_weight_complex_input_to_a_real_family_uses_coordinates():
    rep = algebras.get("so", n=4).representation
    w = np.arange(1.0, rep.dim + 1)
    a = rep.to_matrix(np.ones(rep.dim)).astype(complex)
    out = BasisWeight(rep, w).apply(a)
    _close(out, rep.to_matrix(w))


@pytest.mark.parametrize("family, n", [("so", 2), ("so", 5), ("su", 2), ("su", 4), ("sl", 3),
                                       ("sp", 1), ("sp", 3), ("u", 1), ("u", 3)])
def test_matrix_operations_conversions_equal_the_representation(family, n):
    rep = algebras.get(family, n=n).representation
    ops = OperatorCurvature.for_matrices(rep, TraceForm()).operations
    assert ops._conversion is not None  # the sparse conversion applies to every family
    rng = np.random.default_rng(19)
    a = rng.normal(size=rep.dim)
    m = rep.to_matrix(a)
    assert np.abs(ops.element(a) - m).max() <= 1e-13 * np.abs(m).max()
    assert np.abs(ops.coordinates(m) - a).max() <= 1e-13 * np.abs(a).max()
    z = rep.dual_from_matrix(m)
    assert np.abs(ops.dual_coordinates(m) - z).max() <= 1e-13 * np.abs(z).max()
    # a transposed (non-contiguous) view and a batch take the same or the fallback path
    assert np.abs(ops.coordinates(m.T) - rep.from_matrix(m.T)).max() <= 1e-13 * np.abs(a).max()
    batch = rep.to_matrix(rng.normal(size=(2, rep.dim)))
    _close(ops.coordinates(batch), rep.from_matrix(batch))
    _close(ops.element(np.stack([a, a])), np.stack([m, m]))
