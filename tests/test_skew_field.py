"""The one-product metriplectic field of so, su, u (rpgeom.geometry.skew_field) against the
straightforward formula it replaces: five Koszul Γ with daggers, written out here."""

from __future__ import annotations

import numpy as np
import pytest

from rpgeom import BasisWeight, OperatorCurvature, TraceForm, algebras
from rpgeom.geometry.metric_operator import CallableMetric, CoordinateMetric
from rpgeom.geometry.skew_field import SkewField


def _dagger(x):
    return np.swapaxes(x, -1, -2).conj()


def reference_field(h, s, apply, solve, sign):
    r"""-G R(h, s)h with R(a, b)c = Γ(a, Γ(b, c)) - Γ(b, Γ(a, c)) - Γ(sign [a, b], c) and
    Γ(a, b) = sign/2 ([a, b] - G^-1(coad(b, Ga) + coad(a, Gb))), coad(b, M) = [b^dagger, M]:
    no skew-Hermitian identity used, every commutator two products."""
    def br(a, b):
        return a @ b - b @ a

    def coad(b, m):
        return br(_dagger(b), m)

    def gam(a, b):
        return 0.5 * sign * (br(a, b) - solve(coad(b, apply(a)) + coad(a, apply(b))))

    r = gam(h, gam(s, h)) - gam(s, gam(h, h)) - gam(sign * br(h, s), h)
    return -apply(r)


def _close(got, want, rel=1e-12):
    scale = np.linalg.norm(want)
    assert scale > 0
    assert np.linalg.norm(got - want) <= rel * scale, np.linalg.norm(got - want) / scale


def _metrics(rep, rng):
    bw = BasisWeight(rep, rng.uniform(0.5, 3.0, size=rep.dim))
    g = rng.normal(size=(rep.dim, rep.dim))
    return {
        "trace": TraceForm(),
        "weights": bw,
        "equal weights": BasisWeight(rep, np.full(rep.dim, 2.5)),
        # a user operator (not claimed bi-invariant): the general one-product form
        "callable": CallableMetric(bw.apply, bw.solve),
        # the user's claim does not select the double bracket (it is not certified)
        "callable claimed": CallableMetric(bw.apply, bw.solve, bi_invariant=True),
        "coordinates": CoordinateMetric(rep, g @ g.T + rep.dim * np.eye(rep.dim)),
    }


FAMILIES = [("su", 5), ("so", 7), ("u", 4), ("su", 2), ("so", 3)]


@pytest.mark.parametrize("family, n", FAMILIES)
@pytest.mark.parametrize("sign", [-1, 1])
def test_fast_field_equals_the_reference(family, n, sign):
    rep = algebras.get(family, n=n).representation
    rng = np.random.default_rng(31 + n)
    for name, metric in _metrics(rep, rng).items():
        fast = SkewField.of(rep, metric, sign)
        assert fast is not None, name  # every one keeps the algebra: the fast path is taken
        assert fast.double_bracket == (name in ("trace", "equal weights")), name
        op = OperatorCurvature.for_matrices(rep, metric, sign)
        for _ in range(3):
            h, s = rng.normal(size=(2, rep.dim))
            H, S = rep.to_matrix(h), rep.to_matrix(s)
            want = reference_field(H, S, metric.apply, metric.solve, sign)
            _close(fast(H, S), want)
            _close(op.metriplectic_field_matrix(H, S), want)
            _close(op.metriplectic_field_matrix(H, S, in_algebra=True), want)
            _close(op.metriplectic_field(h, s), rep.dual_from_matrix(want))
            z = rng.normal(size=rep.dim)
            _close(op.vector_field_matrix(rep.dual_to_matrix(z), H, S, 0.5),
                   -sign * op.operations.coad(H, rep.dual_to_matrix(z)) + 0.5 * want)


def test_fast_field_at_the_benchmark_sizes():
    # su(64) and so(80) (the benchmark rows): the same numbers at the same tolerance
    rng = np.random.default_rng(5)
    for family, n in (("su", 64), ("so", 80)):
        rep = algebras.get(family, n=n).representation
        for metric in (TraceForm(), BasisWeight(rep, rng.uniform(1, 2, size=rep.dim))):
            op = OperatorCurvature.for_matrices(rep, metric)
            H, S = (rep.to_matrix(x) for x in rng.normal(size=(2, rep.dim)))
            _close(op.metriplectic_field_matrix(H, S),
                   reference_field(H, S, metric.apply, metric.solve, -1))


def test_fast_field_takes_batches():
    rep = algebras.get("su", n=4).representation
    rng = np.random.default_rng(8)
    metric = BasisWeight(rep, rng.uniform(1, 2, size=rep.dim))
    op = OperatorCurvature.for_matrices(rep, metric)
    hs = rep.to_matrix(rng.normal(size=(2, 3, rep.dim)))
    batch = op.metriplectic_field_matrix(hs[0], hs[1])
    assert batch.shape == (3, rep.n, rep.n)
    for k in range(3):
        _close(batch[k], reference_field(hs[0, k], hs[1, k], metric.apply, metric.solve, -1))
    # any memory layout: Fortran order, a transposed view of a copy
    H, S = hs[0, 0], hs[1, 0]
    want = reference_field(H, S, metric.apply, metric.solve, -1)
    _close(op.metriplectic_field_matrix(np.asfortranarray(H), S), want)
    _close(op.metriplectic_field_matrix(np.ascontiguousarray(H.T).T, S.T.copy().T), want)


def test_matrices_outside_the_algebra_take_the_general_formula():
    # a Hermitian part (not an element of su): the one-product identities do not hold there,
    # so the field is the literal formula at the given matrices
    rep = algebras.get("su", n=4).representation
    rng = np.random.default_rng(9)
    metric = BasisWeight(rep, rng.uniform(1, 2, size=rep.dim))
    op = OperatorCurvature.for_matrices(rep, metric)
    H, S = (rep.to_matrix(x) for x in rng.normal(size=(2, rep.dim)))
    bump = 1e-3 * (rng.normal(size=(4, 4)) + 1j * rng.normal(size=(4, 4)))
    H2 = H + bump + _dagger(bump)  # Hermitian part 1e-3
    assert not SkewField.accepts(H2, S)
    assert SkewField.accepts(H, S)
    want = reference_field(H2, S, metric.apply, metric.solve, -1)
    _close(op.metriplectic_field_matrix(H2, S), want)
    # and the fast form really differs there (the check matters)
    fast = SkewField.of(rep, metric, -1)
    assert fast is not None
    assert np.linalg.norm(fast(H2, S) - want) > 1e-8 * np.linalg.norm(want)


def test_families_and_metrics_without_the_fast_form():
    # sl(N) is not skew-Hermitian; a callable metric leaving the algebra (u(N) -> i u(N)) is
    # found by the probe: both keep the general formula
    sl = algebras.get("sl", n=3).representation
    assert SkewField.of(sl, TraceForm(), -1) is None
    u = algebras.get("u", n=3).representation
    leaves = CallableMetric(lambda x: 1j * x, lambda x: -1j * x)
    assert SkewField.of(u, leaves, -1) is None
    assert SkewField.of(u, TraceForm(), -1) is not None
