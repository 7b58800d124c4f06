"""Shared cases and independent helpers for the geometry tests.

The parametrized laws run over every registered algebra (with its default
parameters, straight from ``rpgeom.algebras.names()``) plus a few extra parameter
values, and over three constant metrics: Euclidean, a positive-definite
tridiagonal one and an indefinite one. The helpers here are deliberately written
from scratch (plain loops, Fractions, Levi-Civita symbols) so that they are a
second method, not a re-use of the library's code.

Test modules import from here with ``from conftest import ...`` (pytest puts
``tests/`` on ``sys.path``), as ``tests/test_codegen.py`` does with ``test_steps``.
"""

from __future__ import annotations

import functools
import itertools
from fractions import Fraction

import numpy as np
import pytest
import sympy

from rpgeom import ConstantMetric, ContravariantLeviCivita, EuclideanMetric, LiePoisson
from rpgeom.algebras import get, names

HALF = sympy.Rational(1, 2)
THIRD = sympy.Rational(1, 3)

#: Extra parameter values beyond each registered algebra's defaults.
EXTRA_CASES = [
    ("so", {"n": 4}),
    ("so", {"n": 5}),
    ("heisenberg", {"m": 2}),
    ("bianchi_VI", {"h": 2}),
    ("bianchi_VI", {"h": sympy.Rational(-1, 2)}),
    ("bianchi_VII", {"h": 1}),
]

ALGEBRA_CASES = [(name, {}) for name in names()] + EXTRA_CASES


def case_id(case: tuple[str, dict]) -> str:
    name, params = case
    return name + "".join(f"-{k}={v}" for k, v in params.items())


def key(case: tuple[str, dict]) -> tuple:
    """Hashable form of a case (for the caches below)."""
    name, params = case
    return (name, tuple(sorted(params.items())))


def algebra_params(max_dim: int | None = None):
    """``pytest.param`` list of the algebra cases (optionally only up to ``max_dim``)."""
    out = []
    for case in ALGEBRA_CASES:
        if max_dim is not None and algebra(key(case)).dim > max_dim:
            continue
        out.append(pytest.param(key(case), id=case_id(case)))
    return out


@functools.cache
def algebra(k: tuple):
    name, params = k
    return get(name, **dict(params))


# -- metrics -------------------------------------------------------------------------------
def tridiagonal_matrix(n: int) -> sympy.Matrix:
    """Identity plus 1/2 on the first off-diagonals; its leading minors are D_k = (k+1)/2^k > 0."""
    return sympy.Matrix(n, n, lambda i, j: 1 if i == j else (HALF if abs(i - j) == 1 else 0))


def indefinite_matrix(n: int) -> sympy.Matrix:
    """diag(1, ..., 1, -1) plus 1/3 on the first off-diagonals.

    Leading minors: D_k = D_{k-1} - D_{k-2}/9 > 0 for k < n, and
    D_n = -D_{n-1} - D_{n-2}/9 < 0, so (Sylvester/Jacobi) exactly one negative eigenvalue.
    """
    return sympy.Matrix(
        n,
        n,
        lambda i, j: (-1 if i == n - 1 else 1) if i == j else (THIRD if abs(i - j) == 1 else 0),
    )


def leading_minors_tridiagonal(diag, off) -> list:
    """D_0 = 1, D_1 = a_1, D_k = a_k D_{k-1} - off^2 D_{k-2} (continuant recurrence)."""
    d = [sympy.Integer(1), sympy.sympify(diag[0])]
    for a in diag[1:]:
        d.append(a * d[-1] - off**2 * d[-2])
    return d[1:]


METRIC_KINDS = ("euclidean", "tridiagonal", "indefinite")


def make_metric(kind: str, n: int):
    if kind == "euclidean":
        return EuclideanMetric(n)
    if kind == "tridiagonal":
        return ConstantMetric(tridiagonal_matrix(n))
    if kind == "indefinite":
        return ConstantMetric(indefinite_matrix(n))
    raise ValueError(kind)


@functools.cache
def connection(k: tuple, metric_kind: str = "euclidean", fast: bool = True):
    """Cached ContravariantLeviCivita of LiePoisson(algebra) (sign -1) and a metric."""
    alg = algebra(k)
    return ContravariantLeviCivita(LiePoisson(alg), make_metric(metric_kind, alg.dim), fast=fast)


# -- independent helpers ---------------------------------------------------------------------
def eps(*idx: int) -> int:
    """Levi-Civita symbol on zero-based indices (computed from the permutation parity)."""
    if len(set(idx)) != len(idx):
        return 0
    sign = 1
    p = list(idx)
    for a in range(len(p)):
        for b in range(a + 1, len(p)):
            if p[a] > p[b]:
                sign = -sign
    return sign


def delta(i: int, j: int) -> int:
    return 1 if i == j else 0


def hand_christoffel_euclidean(coeffs: dict, n: int) -> dict:
    """Γ^{ij}_k = ½(c^{ij}_k − c^{jk}_i + c^{ki}_j) by a direct loop (Fractions), nonzero only."""
    c = {k: Fraction(int(sympy.Rational(v).p), int(sympy.Rational(v).q)) for k, v in coeffs.items()}
    out = {}
    for i, j, k in itertools.product(range(n), repeat=3):
        v = Fraction(1, 2) * (c.get((i, j, k), 0) - c.get((j, k, i), 0) + c.get((k, i, j), 0))
        if v:
            out[(i, j, k)] = sympy.Rational(v.numerator, v.denominator)
    return out


def hand_endomorphism_constant(coeffs: dict, gamma: dict, n: int) -> dict:
    """R^{ijk}_l = Γ^{jk}_a Γ^{ia}_l − Γ^{ik}_a Γ^{ja}_l − c^{ij}_a Γ^{ak}_l (constant Γ), loops."""
    out = {}
    for i, j, k, l in itertools.product(range(n), repeat=4):
        v = sympy.Integer(0)
        for a in range(n):
            v += (
                gamma.get((j, k, a), 0) * gamma.get((i, a, l), 0)
                - gamma.get((i, k, a), 0) * gamma.get((j, a, l), 0)
                - coeffs.get((i, j, a), 0) * gamma.get((a, k, l), 0)
            )
        v = sympy.expand(v)
        if v != 0:
            out[(i, j, k, l)] = v
    return out


def as_array(t) -> np.ndarray:
    """sympy Array / Matrix / nested list -> numpy object array."""
    return np.array(t.tolist() if hasattr(t, "tolist") else t, dtype=object)


def transform(
    t: np.ndarray,
    p: np.ndarray,
    axes_inverse: tuple[int, ...] = (),
    p_inv: np.ndarray | None = None,
) -> np.ndarray:
    """Apply ``p`` (``T'[..i..] = P[i, a] T[..a..]``) on every axis but ``axes_inverse``.

    For a lower index, ``T'[..k..] = T[..c..] Pinv[c, k]``.
    """
    out = t
    for ax in range(t.ndim):
        if ax in axes_inverse:
            out = np.moveaxis(np.tensordot(p_inv.T, out, axes=([1], [ax])), 0, ax)
        else:
            out = np.moveaxis(np.tensordot(p, out, axes=([1], [ax])), 0, ax)
    return np.vectorize(sympy.expand, otypes=[object])(out)


def polynomial_span_equal(a: list, b: list, coords) -> bool:
    """Whether two lists of polynomials span the same vector space (rank test over monomials)."""
    polys = [sympy.Poly(sympy.expand(p), *coords) for p in list(a) + list(b)]
    monos = sorted({m for p in polys for m in p.monoms()})
    rows = [[p.coeff_monomial(m) for m in monos] for p in polys]
    ma = sympy.Matrix(rows[: len(a)]) if a else sympy.zeros(0, len(monos))
    mb = sympy.Matrix(rows[len(a) :]) if b else sympy.zeros(0, len(monos))
    ra, rb = ma.rank(), mb.rank()
    return ra == rb == sympy.Matrix.vstack(ma, mb).rank()
