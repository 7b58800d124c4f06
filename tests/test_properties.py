"""Property-based tests of the geometry on random Lie algebras and constant metrics.

Generators: :mod:`strategies` (registered algebras of dimension <= 3, direct sums,
semidirect products, each after a random invertible integer basis change; Euclidean,
definite ``A A^T + I`` and indefinite ``P diag(+-1) P^T`` metrics; perturbed tables).
Everything is exact: every identity must hold with residual exactly 0.

Each property is checked twice where cheap: with the library's ``check_*`` method and
with an independent plain-loop computation from the dense arrays (so a bug shared by
the fast sparse path and its own checker cannot hide).

Examples per property and profile (``HYPOTHESIS_PROFILE``, see
:mod:`conftest_hypothesis`); every example draws a fresh algebra (and metric, H,
table ...), so these are also the numbers of algebras and metrics generated per run:

=========================================================  ====  ========  =======
property                                                    ci   thorough  max dim
=========================================================  ====  ========  =======
generated algebras satisfy Jacobi (independent check)        10     300       5
torsion-free + metric compatible (fast path, sign +-1)       10     300       5
curvature: Bianchi I, pair symmetry, antisymmetry (+-1)      10     300       5
Bianchi II                                                    4      60       4
metriplectic bracket symmetric, H in kernel                   3     150       4
fast path == general symbolic path (Gamma, R, checks)         5     300       4
curvature is a tensor under basis change (g -> P g P^T)      10     300       4
Jacobi-violating tables rejected                             10     300       4
perturbed tables: accepted iff Jacobi, same jacobiator       10     300       4
non-antisymmetric tables rejected                            10     300       4
semidirect accepts exactly the representations (R^2 on R^m)  10     300     2+3
casimirs(2) are independent Casimirs, count basis-free        5     300       4
system: dH/dt = 0, Casimirs kept by J, dS/dt = (S, S)         3      80       4
=========================================================  ====  ========  =======

Per run the ci profile draws 100 examples (90 algebra/metric or table cases and 10
representation pairs), the thorough profile 3290. About half of the (algebra, metric)
pairs have dimension 4 (the generators' maximum is 4 or 5; see the last column).
The ci profile is the README's quick run: 10 examples per property, and only a few for
those whose single example costs 0.1-10 s (a dimension-4 symbolic connection, bracket
matrix or derived system, whose exact admissibility decision alone takes seconds); ~25 s
of CPU for the module. Hypothesis's first example is always the simplest one (so3,
Euclidean), so ``ci=3`` means two random cases. The many come from the thorough profile,
which .ci/run runs in its step 3: ~8-10 min (most of it the metriplectic bracket, whose
``matrix()`` factors every entry and is recomputed on every call).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import sympy
from conftest_hypothesis import examples
from hypothesis import given
from hypothesis import strategies as st
from strategies import (
    algebra_and_metric,
    base_algebras,
    candidate_representations,
    constant_metrics,
    direct_sums,
    invalid_tables,
    invertible_matrices,
    jacobi_residual,
    lie_algebras,
    non_antisymmetric_tables,
    perturbed_tables,
    quadratic_hamiltonians,
    semidirect_products,
)

from rpgeom import (
    ConstantMetric,
    ContravariantLeviCivita,
    LieAlgebra,
    LieAlgebraError,
    LiePoisson,
    MetriplecticBracket,
)
from rpgeom.dynamics.system import MetriplecticSystem
from rpgeom.testing import assert_holds


def _connection(case, metric_case, fast=True, sign=-1):
    return ContravariantLeviCivita(LiePoisson(case.algebra, sign=sign), metric_case.metric,
                                   fast=fast)


def _dense(d, n, rank):
    out = np.full((n,) * rank, sympy.Integer(0), dtype=object)
    for k, v in d.items():
        out[k] = v
    return out


# -- generators -----------------------------------------------------------------------------
@given(st.one_of(lie_algebras(5), direct_sums(5), semidirect_products(5), base_algebras()))
def test_generated_algebras_are_lie_algebras(case):
    """Independent Fraction-loop Jacobi check of everything the generators produce."""
    alg = case.algebra
    assert alg.exact_rational()
    for (i, j, k), v in alg.constants.items():
        assert alg.constants.get((j, i, k), 0) == -v
    assert jacobi_residual(alg.constants, case.dim) == {}


# -- connection -----------------------------------------------------------------------------
@given(algebra_and_metric(5), st.sampled_from([-1, 1]))
def test_levi_civita_torsion_free_and_metric_compatible(am, sign):
    case, mcase = am
    conn = _connection(case, mcase, sign=sign)
    assert conn.uses_fast_path
    assert_holds(conn.check_torsion_free())
    assert_holds(conn.check_metric_compatibility())
    # independent: Gamma^{ij}_k - Gamma^{ji}_k = sign C^{ij}_k and
    # g^{ka} Gamma^{ij}_a + g^{ja} Gamma^{ik}_a = 0 (constant metric), by loops
    n = case.dim
    gam = conn.christoffel_array()
    g = mcase.metric.matrix()
    c = case.algebra.constants
    for i, j, k in itertools.product(range(n), repeat=3):
        assert gam[i, j, k] - gam[j, i, k] == sign * c.get((i, j, k), 0), (i, j, k)
        assert sum(g[k, a] * gam[i, j, a] + g[j, a] * gam[i, k, a] for a in range(n)) == 0


# -- curvature ------------------------------------------------------------------------------
@given(algebra_and_metric(5), st.sampled_from([-1, 1]))
def test_curvature_algebraic_identities(am, sign):
    case, mcase = am
    curv = _connection(case, mcase, sign=sign).curvature()
    assert_holds(curv.check_bianchi_first())
    assert_holds(curv.check_pair_symmetry())
    assert_holds(curv.check_antisymmetry())
    # independent, from the dense arrays
    n = case.dim
    e = curv.endomorphism_array()
    r = _dense(curv.components(), n, 4)
    assert all(v == 0 for v in (e + e.transpose(1, 2, 0, 3) + e.transpose(2, 0, 1, 3)).flat)
    assert all(v == 0 for v in (r + r.transpose(1, 0, 2, 3)).flat)
    assert all(v == 0 for v in (r + r.transpose(0, 1, 3, 2)).flat)
    assert all(v == 0 for v in (r - r.transpose(2, 3, 0, 1)).flat)
    # R^{ijkl} = R^{ijl}_a g^{ak}
    g = np.array(mcase.metric.matrix().tolist(), dtype=object)
    lowered = np.einsum("ijla,ak->ijkl", e, g)
    assert all(sympy.expand(v) == 0 for v in (lowered - r).flat)


@examples(ci=4, thorough=60)
@given(algebra_and_metric(4))
def test_bianchi_second(am):
    case, mcase = am
    assert_holds(_connection(case, mcase).curvature().check_bianchi_second())


# -- metriplectic bracket ---------------------------------------------------------------------
@examples(ci=3, thorough=150)
@given(st.data())
def test_metriplectic_bracket_symmetric_with_h_in_kernel(data):
    case, mcase = data.draw(algebra_and_metric(4), label="algebra, metric")
    conn = _connection(case, mcase)
    h = data.draw(quadratic_hamiltonians(conn.poisson.coords), label="H")
    mb = MetriplecticBracket(conn.curvature(), h)
    assert_holds(mb.check_symmetric())
    assert_holds(mb.check_kernel())
    # independent: M^{ik} = R^{ijkl} H_j H_l by loops; M = M^T and M grad H = 0
    z = conn.poisson.coords
    n = len(z)
    dh = [sympy.diff(h, x) for x in z]
    m = sympy.zeros(n, n)
    for (i, j, k, l), v in conn.curvature().components().items():
        m[i, k] += v * dh[j] * dh[l]
    assert (m - mb.matrix()).applyfunc(sympy.expand) == sympy.zeros(n, n)
    assert (m - m.T).applyfunc(sympy.expand) == sympy.zeros(n, n)
    assert (m * sympy.Matrix(dh)).applyfunc(sympy.expand) == sympy.zeros(n, 1)


# -- fast path vs general path ----------------------------------------------------------------
@examples(ci=5, thorough=300)
@given(algebra_and_metric(4))
def test_fast_path_equals_general_path(am):
    case, mcase = am
    fast, slow = _connection(case, mcase), _connection(case, mcase, fast=False)
    assert fast.uses_fast_path and not slow.uses_fast_path
    gf, gs = fast.christoffel_array(), slow.christoffel_array()
    assert all(sympy.simplify(v) == 0 for v in (gf - gs).flat)
    cf, cs = fast.curvature(), slow.curvature()
    ef, es = cf.endomorphism_array(), cs.endomorphism_array()
    assert all(sympy.simplify(v) == 0 for v in (ef - es).flat)
    df, ds = cf.components(), cs.components()
    assert set(df) == set(ds)
    assert all(sympy.simplify(df[k] - ds[k]) == 0 for k in df)
    # the general path's own checks
    for check in (slow.check_torsion_free, slow.check_metric_compatibility,
                  cs.check_bianchi_first, cs.check_pair_symmetry, cs.check_antisymmetry):
        assert_holds(check())


# -- covariance under a change of basis -------------------------------------------------------
@given(st.data())
def test_curvature_is_a_tensor_under_basis_change(data):
    r"""e'_i = P_ia e_a gives z'_i = P_ia z_a, g' = P g P^T and R'^{ijkl} = P P P P R."""
    case = data.draw(lie_algebras(4, change_basis=False), label="algebra")
    n = case.dim
    mcase = data.draw(constant_metrics(n), label="metric")
    p = data.draw(invertible_matrices(n), label="P")
    alg2 = case.algebra.change_basis(p)
    g2 = ConstantMetric(p * mcase.metric.matrix() * p.T)
    r1 = _dense(_connection(case, mcase).curvature().components(), n, 4)
    r2 = _dense(ContravariantLeviCivita(LiePoisson(alg2), g2).curvature().components(), n, 4)
    pa = np.array(p.tolist(), dtype=object)
    t = r1
    for axis in range(4):
        t = np.moveaxis(np.tensordot(pa, t, axes=([1], [axis])), 0, axis)
    assert all(sympy.expand(v) == 0 for v in (t - r2).flat)


# -- invalid tables -------------------------------------------------------------------------
@given(invalid_tables(4))
def test_jacobi_violating_tables_are_rejected(tc):
    with pytest.raises(LieAlgebraError, match="Jacobi"):
        LieAlgebra(tc.table, dim=tc.dim)


@given(perturbed_tables(4))
def test_perturbed_tables_accepted_iff_jacobi_holds(tc):
    if tc.jacobi_holds:
        alg = LieAlgebra(tc.table, dim=tc.dim)
        assert alg.jacobiator() == {}
    else:
        with pytest.raises(LieAlgebraError, match="Jacobi"):
            LieAlgebra(tc.table, dim=tc.dim)
    # the jacobiator itself (bypassing validation) matches the independent one
    alg = object.__new__(LieAlgebra)
    object.__setattr__(alg, "dim", tc.dim)
    object.__setattr__(alg, "constants", {k: sympy.Rational(v) for k, v in tc.table.items()
                                          if v != 0})
    got = {k: sympy.Rational(v) for k, v in alg.jacobiator().items()}
    want = {k: sympy.Rational(v.numerator, v.denominator) for k, v in tc.residual.items()}
    assert got == want


@given(non_antisymmetric_tables(4))
def test_non_antisymmetric_tables_are_rejected(tc):
    with pytest.raises(LieAlgebraError, match="antisymmetry"):
        LieAlgebra(tc.table, dim=tc.dim)


@given(candidate_representations())
def test_semidirect_accepts_exactly_the_representations(ab):
    """R^2 acting on R^m by (A, B): a representation iff AB = BA; otherwise refused."""
    a, b = ab
    g = LieAlgebra({}, dim=2)
    if a * b == b * a:
        alg = LieAlgebra.semidirect(g, [a, b])
        assert jacobi_residual(alg.constants, alg.dim) == {}
    else:
        with pytest.raises(LieAlgebraError, match="representation"):
            LieAlgebra.semidirect(g, [a, b])


# -- Casimirs and the derived system ----------------------------------------------------------
@examples(ci=5, thorough=300)
@given(st.data())
def test_casimirs_are_casimirs_and_basis_independent(data):
    """poisson.casimirs(2) returns independent Casimirs; their number is basis independent."""
    case = data.draw(lie_algebras(4, change_basis=False), label="algebra")
    p = data.draw(invertible_matrices(case.dim), label="P")
    counts = []
    for alg in (case.algebra, case.algebra.change_basis(p)):
        poisson = LiePoisson(alg)
        cas = poisson.casimirs(2)
        for c in cas:
            assert c != 0 and poisson.is_casimir(c), c
            assert all(sympy.expand(poisson.bracket(c, z)) == 0 for z in poisson.coords)
        if cas:
            polys = [sympy.Poly(c, *poisson.coords) for c in cas]
            monos = sorted({m for q in polys for m in q.monoms()})
            assert sympy.Matrix([[q.coeff_monomial(m) for m in monos] for q in polys]).rank() \
                == len(cas)
        counts.append(len(cas))
    assert counts[0] == counts[1]


@examples(ci=3, thorough=80)
@given(st.data())
def test_system_conserves_energy_and_produces_entropy_consistently(data):
    """dH/dt = 0 exactly; Casimirs are kept by the Hamiltonian part; dS/dt = s (S, S)."""
    case, mcase = data.draw(algebra_and_metric(4), label="algebra, metric")
    poisson = LiePoisson(case.algebra)
    h = data.draw(quadratic_hamiltonians(poisson.coords), label="H")
    cas = poisson.casimirs(2)
    s_expr = cas[data.draw(st.integers(0, len(cas) - 1), label="Casimir")] if cas else \
        poisson.coords[0]
    # without a Casimir, S = z^1 is not one: the identities below hold all the same, and
    # the system must be asked for explicitly (it is not metriplectic)
    system = MetriplecticSystem("prop", poisson, mcase.metric, h, s_expr, {},
                                casimirs={f"C{i}": c for i, c in enumerate(cas)},
                                allow_non_casimir_entropy=not cas)
    z = poisson.coords
    grad = lambda f: [sympy.diff(f, x) for x in z]  # noqa: E731
    dot = lambda u, v: sympy.expand(sum(a * b for a, b in zip(u, v, strict=True)))  # noqa: E731
    assert dot(grad(h), system.equations) == 0
    for c in cas:
        assert dot(grad(c), system.hamiltonian_field) == 0
    mb = MetriplecticBracket(_connection(case, mcase).curvature(), h)
    assert sympy.expand(system.entropy_production - mb(s_expr, s_expr)) == 0
    assert "H" in system.conserved
