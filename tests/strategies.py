"""Hypothesis strategies: random valid Lie algebras, constant metrics, invalid tables.

Every drawn object is wrapped in a small frozen dataclass whose ``repr`` is the
*recipe* (which algebra, which basis change, which representation) plus the
resulting structure constants, so that a falsifying example printed by
hypothesis can be pasted back into a test.

Valid algebras (all with rational structure constants)
------------------------------------------------------
* :func:`base_algebras` -- registered algebras of dimension <= 3 (so3, su2, sl2,
  heisenberg, e2, so(2), every Bianchi type, VI_h and VII_h with small rational h)
  and three hand-built ones (R, R^2, aff(1): [e1, e2] = e2).
* :func:`direct_sums` -- ``LieAlgebra.direct_sum`` of two of those.
* :func:`semidirect_products` -- ``LieAlgebra.semidirect``: a 1-dimensional algebra
  acting on R^k by an arbitrary rational matrix (any matrix is a representation of a
  1-dim algebra); R^2 acting on R^2 by commuting matrices A and aI + bA; aff(1)
  acting on R^2 by rho1 = diag(a+1, a), rho2 = c E12 conjugated by a random
  invertible matrix; sl(2) on R^2 (its defining representation, conjugated)
  when dimension 5 is allowed.
* :func:`lie_algebras` -- any of those after a random invertible basis change
  ``change_basis(I + N)`` with small integer ``N`` (singular ones rejected), so the
  identity is the shrink target.

Metrics
-------
:func:`constant_metrics` draws the Euclidean metric, a definite one
``A A^T + I`` (small rational ``A``) or an indefinite one ``P diag(s) P^T``
(``P = I + N`` invertible, ``s`` in {+1, -1}^n with at least one -1).

Invalid tables
--------------
:func:`perturbed_tables` perturbs one constant of a valid non-abelian table,
``C^{ij}_k += d`` and ``C^{ji}_k -= d`` (antisymmetry kept), and records whether the
result still satisfies the Jacobi identity by an independent Fraction loop
(:func:`jacobi_residual`) -- e.g. rescaling one bracket of so3 keeps it a Lie
algebra (Bianchi class A), so not every perturbation is invalid.
:func:`invalid_tables` keeps only those that violate Jacobi;
:func:`non_antisymmetric_tables` changes only ``C^{ij}_k`` (possibly ``i = j``);
:func:`candidate_representations` draws pairs of matrices for R^2 acting on R^m that
are a representation exactly when they commute.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import sympy
from hypothesis import assume
from hypothesis import strategies as st

from rpgeom import ConstantMetric, EuclideanMetric, LieAlgebra
from rpgeom.algebras import get

__all__ = [
    "AlgebraCase", "MetricCase", "TableCase", "small_rationals", "invertible_matrices",
    "base_algebras", "direct_sums", "semidirect_products", "lie_algebras", "constant_metrics",
    "algebra_and_metric", "quadratic_hamiltonians", "perturbed_tables", "invalid_tables",
    "non_antisymmetric_tables", "jacobi_residual", "table_of", "candidate_representations",
]


# -- printable wrappers --------------------------------------------------------------------
def table_of(alg: LieAlgebra) -> dict[tuple[int, int, int], sympy.Expr]:
    """The constants with i < j (the others follow by antisymmetry)."""
    return {k: v for k, v in sorted(alg.constants.items()) if k[0] < k[1]}


@dataclass(frozen=True, eq=False)
class AlgebraCase:
    """A generated algebra and the recipe that built it."""

    algebra: LieAlgebra
    recipe: str

    @property
    def dim(self) -> int:
        return int(self.algebra.dim)  # type: ignore[arg-type]

    def __repr__(self) -> str:
        return (f"AlgebraCase({self.recipe}; dim={self.dim}; "
                f"C^{{ij}}_k (i<j) = {table_of(self.algebra)})")


@dataclass(frozen=True, eq=False)
class MetricCase:
    metric: Any
    kind: str

    def __repr__(self) -> str:
        return f"MetricCase({self.kind}: {self.metric.matrix().tolist()})"


@dataclass(frozen=True, eq=False)
class TableCase:
    """A (possibly invalid) antisymmetric or non-antisymmetric table."""

    table: dict[tuple[int, int, int], Any]
    dim: int
    recipe: str
    jacobi_holds: bool
    antisymmetric: bool = True
    residual: dict[tuple[int, int, int, int], Fraction] = field(default_factory=dict)

    def __repr__(self) -> str:
        t = {k: v for k, v in sorted(self.table.items()) if k[0] < k[1] or not self.antisymmetric}
        return (f"TableCase({self.recipe}; dim={self.dim}; jacobi_holds={self.jacobi_holds}; "
                f"antisymmetric={self.antisymmetric}; table={t})")


# -- numbers and matrices ------------------------------------------------------------------
def small_rationals(max_num: int = 3, max_den: int = 3, nonzero: bool = False
                    ) -> st.SearchStrategy[sympy.Rational]:
    """p/q with |p| <= max_num, 1 <= q <= max_den (shrinks towards 0, or 1 if nonzero)."""
    s = st.builds(sympy.Rational, st.integers(-max_num, max_num), st.integers(1, max_den))
    return s.filter(lambda r: r != 0) if nonzero else s


@st.composite
def invertible_matrices(draw: Any, n: int, entries: st.SearchStrategy | None = None
                        ) -> sympy.Matrix:
    """``I + N`` with small (default integer, in [-2, 2]) entries of ``N``, det != 0."""
    entries = entries if entries is not None else st.integers(-2, 2)
    flat = draw(st.lists(entries, min_size=n * n, max_size=n * n))
    m = sympy.eye(n) + sympy.Matrix(n, n, flat)
    assume(m.det() != 0)
    return m


# -- valid algebras --------------------------------------------------------------------------
def _abelian(k: int) -> LieAlgebra:
    return LieAlgebra({}, name=f"R^{k}", dim=k)


def _aff1() -> LieAlgebra:
    return LieAlgebra({(0, 1, 1): 1, (1, 0, 1): -1}, name="aff1", dim=2)


#: (label, dimension, factory) of the parameter-free base algebras.
_FIXED: list[tuple[str, int, Any]] = [
    ("so3", 3, lambda: get("so3")),
    ("su2", 3, lambda: get("su2")),
    ("sl2", 3, lambda: get("sl2")),
    ("heisenberg", 3, lambda: get("heisenberg")),
    ("e2", 3, lambda: get("e2")),
    ("so(2)", 1, lambda: get("so", n=2)),
    *[(f"bianchi_{t}", 3, (lambda t=t: get(f"bianchi_{t}")))
      for t in ("I", "II", "III", "IV", "V", "VIII", "IX")],
    ("R", 1, lambda: _abelian(1)),
    ("R^2", 2, lambda: _abelian(2)),
    ("aff1", 2, _aff1),
]


@st.composite
def base_algebras(draw: Any, max_dim: int = 3) -> AlgebraCase:
    """A registered (or tiny hand-built) algebra of dimension <= max_dim, basis unchanged."""
    fixed = [f for f in _FIXED if f[1] <= max_dim]
    kinds = [f[0] for f in fixed] + (["bianchi_VI", "bianchi_VII"] if max_dim >= 3 else [])
    kind = draw(st.sampled_from(kinds))
    if kind == "bianchi_VI":
        h = draw(small_rationals(3, 3).filter(lambda r: r not in (0, 1)))
        return AlgebraCase(get("bianchi_VI", h=h), f"bianchi_VI(h={h})")
    if kind == "bianchi_VII":
        h = draw(small_rationals(3, 3).map(abs))
        return AlgebraCase(get("bianchi_VII", h=h), f"bianchi_VII(h={h})")
    factory = next(f[2] for f in fixed if f[0] == kind)
    return AlgebraCase(factory(), kind)


@st.composite
def direct_sums(draw: Any, max_dim: int = 4) -> AlgebraCase:
    """a (+) b with dim a + dim b <= max_dim (both from :func:`base_algebras`)."""
    a = draw(base_algebras(min(3, max_dim - 1)))
    b = draw(base_algebras(min(3, max_dim - a.dim)))
    return AlgebraCase(LieAlgebra.direct_sum(a.algebra, b.algebra), f"({a.recipe}) + ({b.recipe})")


def _conj(q: sympy.Matrix, mats: list[sympy.Matrix]) -> list[sympy.Matrix]:
    qi = q.inv()
    return [q * m * qi for m in mats]


@st.composite
def semidirect_products(draw: Any, max_dim: int = 4) -> AlgebraCase:
    """g semidirect R^k for a random representation (see the module docstring)."""
    kinds = ["1-dim"]
    if max_dim >= 4:
        kinds += ["R^2 commuting", "aff1 on R^2"]
    if max_dim >= 5:
        kinds += ["sl2 on R^2"]
    kind = draw(st.sampled_from(kinds))
    if kind == "1-dim":
        k = draw(st.integers(1, min(3, max_dim - 1)))
        a = sympy.Matrix(k, k, draw(st.lists(small_rationals(), min_size=k * k, max_size=k * k)))
        g = draw(st.sampled_from(["R", "so(2)"]))
        alg = LieAlgebra.semidirect(_abelian(1) if g == "R" else get("so", n=2), [a])
        return AlgebraCase(alg, f"{g} x| R^{k}, rho = {a.tolist()}")
    if kind == "R^2 commuting":
        a = sympy.Matrix(2, 2, draw(st.lists(small_rationals(), min_size=4, max_size=4)))
        x, y = draw(small_rationals()), draw(small_rationals())
        b = x * sympy.eye(2) + y * a
        alg = LieAlgebra.semidirect(_abelian(2), [a, b])
        return AlgebraCase(alg, f"R^2 x| R^2, rho = {[a.tolist(), b.tolist()]}")
    q = draw(invertible_matrices(2))
    if kind == "aff1 on R^2":
        x, c = draw(small_rationals()), draw(small_rationals())
        rho = _conj(q, [sympy.diag(x + 1, x), sympy.Matrix([[0, c], [0, 0]])])
        alg = LieAlgebra.semidirect(_aff1(), rho)
        return AlgebraCase(alg, f"aff1 x| R^2, rho = {[r.tolist() for r in rho]}")
    sl2 = get("sl2")  # basis H, E, F = the defining matrices
    rho = _conj(q, [sympy.Matrix([[1, 0], [0, -1]]), sympy.Matrix([[0, 1], [0, 0]]),
                    sympy.Matrix([[0, 0], [1, 0]])])
    alg = LieAlgebra.semidirect(sl2, rho)
    return AlgebraCase(alg, f"sl2 x| R^2, rho = {[r.tolist() for r in rho]}")


@st.composite
def lie_algebras(draw: Any, max_dim: int = 4, change_basis: bool = True) -> AlgebraCase:
    """A valid algebra (base, direct sum or semidirect product), then a random basis change."""
    parts = [base_algebras(min(3, max_dim))]
    if max_dim >= 2:
        parts += [direct_sums(max_dim), semidirect_products(max_dim)]
    case = draw(st.one_of(*parts))
    if not change_basis:
        return case
    p = draw(invertible_matrices(case.dim))
    if p == sympy.eye(case.dim):
        return case
    return AlgebraCase(case.algebra.change_basis(p), f"{case.recipe}, basis rows {p.tolist()}")


# -- metrics ---------------------------------------------------------------------------------
@st.composite
def constant_metrics(draw: Any, n: int, kinds: tuple[str, ...] = ("euclidean", "definite",
                                                                  "indefinite")) -> MetricCase:
    kind = draw(st.sampled_from(kinds))
    if kind == "euclidean":
        return MetricCase(EuclideanMetric(n), "euclidean")
    if kind == "definite":
        a = sympy.Matrix(n, n, draw(st.lists(small_rationals(2, 2), min_size=n * n,
                                             max_size=n * n)))
        return MetricCase(ConstantMetric(a * a.T + sympy.eye(n)), "definite A A^T + I")
    p = draw(invertible_matrices(n, small_rationals(2, 2)))
    signs = draw(st.lists(st.sampled_from([1, -1]), min_size=n, max_size=n))
    signs[draw(st.integers(0, n - 1))] = -1
    return MetricCase(ConstantMetric(p * sympy.diag(*signs) * p.T),
                      f"indefinite P diag{tuple(signs)} P^T")


@st.composite
def algebra_and_metric(draw: Any, max_dim: int = 4, **metric_kw: Any
                       ) -> tuple[AlgebraCase, MetricCase]:
    alg = draw(lie_algebras(max_dim))
    return alg, draw(constant_metrics(alg.dim, **metric_kw))


@st.composite
def quadratic_hamiltonians(draw: Any, coords: tuple[sympy.Symbol, ...],
                           positive_definite: bool = False) -> sympy.Expr:
    """``1/2 z^T Q z + b^T z`` with Q symmetric rational (``A A^T + I`` if positive definite)."""
    n = len(coords)
    if positive_definite:
        a = sympy.Matrix(n, n, draw(st.lists(small_rationals(2, 2), min_size=n * n,
                                             max_size=n * n)))
        q = a * a.T + sympy.eye(n)
    else:
        upper = draw(st.lists(small_rationals(), min_size=n * (n + 1) // 2,
                              max_size=n * (n + 1) // 2))
        q = sympy.zeros(n, n)
        pairs = [(r, c) for r in range(n) for c in range(r, n)]
        for (i, j), v in zip(pairs, upper, strict=True):
            q[i, j] = q[j, i] = v
    b = sympy.Matrix(draw(st.lists(small_rationals(), min_size=n, max_size=n)))
    z = sympy.Matrix(coords)
    return sympy.expand((z.T * q * z)[0] / 2 + (b.T * z)[0])


# -- invalid tables ------------------------------------------------------------------------
def jacobi_residual(table: dict[tuple[int, int, int], Any], n: int
                    ) -> dict[tuple[int, int, int, int], Fraction]:
    """Nonzero C^{ij}_a C^{ak}_l + C^{jk}_a C^{ai}_l + C^{ki}_a C^{aj}_l for i<j<k (Fractions).

    Written independently of rpgeom (plain loops).
    """
    c = {k: Fraction(int(sympy.Rational(v).p), int(sympy.Rational(v).q))
         for k, v in table.items() if v != 0}
    out = {}
    for i, j, k in itertools.combinations(range(n), 3):
        for l in range(n):
            r = sum((c.get((i, j, a), 0) * c.get((a, k, l), 0)
                     + c.get((j, k, a), 0) * c.get((a, i, l), 0)
                     + c.get((k, i, a), 0) * c.get((a, j, l), 0) for a in range(n)), Fraction(0))
            if r:
                out[(i, j, k, l)] = r
    return out


@st.composite
def perturbed_tables(draw: Any, max_dim: int = 4) -> TableCase:
    """A valid non-abelian table with one constant C^{ij}_k (i < j) shifted by d != 0."""
    case = draw(lie_algebras(max_dim).filter(lambda c: c.dim >= 3 and c.algebra.constants))
    n = case.dim
    table = dict(case.algebra.constants)
    on_support = draw(st.booleans())
    keys = sorted(k for k in table if k[0] < k[1]) if on_support else \
        [(i, j, k) for i in range(n) for j in range(i + 1, n) for k in range(n)]
    i, j, k = draw(st.sampled_from(keys))
    d = draw(small_rationals(nonzero=True))
    table[(i, j, k)] = table.get((i, j, k), 0) + d
    table[(j, i, k)] = table.get((j, i, k), 0) - d
    res = jacobi_residual(table, n)
    return TableCase(table, n, f"{case.recipe}; C^{{{i}{j}}}_{k} += {d}", not res, True, res)


def invalid_tables(max_dim: int = 4) -> st.SearchStrategy[TableCase]:
    """Perturbed tables that violate the Jacobi identity (independently checked)."""
    return perturbed_tables(max_dim).filter(lambda t: not t.jacobi_holds)


@st.composite
def non_antisymmetric_tables(draw: Any, max_dim: int = 4) -> TableCase:
    """A valid table with C^{ij}_k changed but C^{ji}_k not (or C^{ii}_k made nonzero)."""
    case = draw(lie_algebras(max_dim).filter(lambda c: c.dim >= 2))
    n = case.dim
    table = dict(case.algebra.constants)
    # i == j included: a nonzero C^{ii}_k violates antisymmetry as well
    i, j = draw(st.sampled_from([(i, j) for i in range(n) for j in range(n)]))
    k = draw(st.integers(0, n - 1))
    d = draw(small_rationals(nonzero=True))
    table[(i, j, k)] = table.get((i, j, k), 0) + d
    if table[(i, j, k)] == 0:
        del table[(i, j, k)]
    return TableCase(table, n, f"{case.recipe}; only C^{{{i}{j}}}_{k} += {d}",
                     jacobi_holds=False, antisymmetric=False)


@st.composite
def candidate_representations(draw: Any, max_size: int = 3
                              ) -> tuple[sympy.Matrix, sympy.Matrix]:
    """Two m x m rational matrices, commuting (B = x I + y A) or arbitrary, half each.

    For the abelian g = R^2 they form a representation iff AB = BA.
    """
    m = draw(st.integers(1, max_size))
    entries = st.lists(small_rationals(2, 2), min_size=m * m, max_size=m * m)
    a = sympy.Matrix(m, m, draw(entries))
    if draw(st.booleans()):
        b = draw(small_rationals()) * sympy.eye(m) + draw(small_rationals()) * a
    else:
        b = sympy.Matrix(m, m, draw(entries))
    return a, b
