r"""The laws, written once, over every registered algebra and every registered system.

A new algebra (``rpgeom.algebras.register`` or the ``rpgeom.algebras`` entry point) or a new
plug-in system (the ``rpgeom.systems`` entry point) is picked up here without editing this
file. The checks are the public one-call functions of :mod:`rpgeom.testing`, so this module
also tests them: every check is run on inputs where it must hold and, at the end, on a
deliberately broken input where it must fail with the residual named and its value computed
by hand.

Algebras run with their factory defaults (``so``: n = 3, ``heisenberg``: m = 1, ``bianchi_VI``
and ``bianchi_VII``: the documented default h), plus so(4) and so(5) (dimensions 6 and 10, still
cheap) — an algebra whose factory needs a parameter must give it a small default to be tested.
The Levi-Civita connection uses the Euclidean metric; everything exact is exact (sympy).
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import pytest
import sympy
from helpers import GivenConnection, cached_system, eps
from scipy.integrate import solve_ivp

import rpgeom.algebras as ra
import rpgeom.systems as rs
from rpgeom import ConstantMetric, ContravariantLeviCivita, EuclideanMetric, LiePoisson
from rpgeom.algebras import LieAlgebra, LieAlgebraError
from rpgeom.dynamics.steps import rk4_step
from rpgeom.dynamics.system import MetriplecticSystem
from rpgeom.geometry.curvature import Curvature
from rpgeom.testing import (
    assert_algebra,
    assert_connection,
    assert_curvature,
    assert_report,
    assert_system,
    check_algebra,
    check_connection,
    check_curvature,
    check_system,
    sample_states,
)

ALGEBRAS = [pytest.param(name, {}, id=name) for name in ra.names()] + [
    pytest.param("so", {"n": 4}, id="so-n=4"),
    pytest.param("so", {"n": 5}, id="so-n=5"),
]
#: Registered systems with their defaults, and the heavy top's other entropy kinds.
SYSTEMS = [pytest.param(name, {}, id=name) for name in rs.names()] + [
    pytest.param("heavy_top", {"entropy": e}, id=f"heavy_top-{e}") for e in ("log", "quadratic")
]
ALGEBRA_LAWS = ["antisymmetry", "Jacobi identity (algebra)", "Jacobi identity"]
CURVATURE_LAWS = ["antisymmetry", "skew in the last pair", "pair symmetry", "Bianchi I"]
SYSTEM_LAWS = ["dissipation not proven indefinite", "entropy is a Casimir",
               "Casimirs are Casimirs",
               "conserved invariants are conserved", "H in the kernel of the dissipation",
               "rhs = Hamiltonian part + dissipative part", "entropy production >= 0",
               "CasADi rhs = sympy equations"]


def levi_civita(alg: LieAlgebra) -> ContravariantLeviCivita:
    return ContravariantLeviCivita(LiePoisson(alg), EuclideanMetric(alg.dim))


# -- every registered algebra -------------------------------------------------------------------
def test_registry_is_not_empty():
    """The parametrization below must not silently run over nothing."""
    assert len(ra.names()) >= 10 and len(rs.names()) >= 4


@pytest.mark.parametrize("name,params", ALGEBRAS)
def test_algebra_laws(name, params):
    alg = ra.get(name, **params)
    report = check_algebra(alg)
    assert report.names == ALGEBRA_LAWS
    assert_report(report)
    assert all(r.tolerance is None for r in report)  # exact
    # the raw-table path agrees with the constructed algebra
    assert check_algebra(dict(alg.constants)).holds


@pytest.mark.parametrize("name,params", ALGEBRAS)
def test_levi_civita_and_curvature_laws(name, params):
    """Euclidean metric: torsion-free, metric-compatible; R's symmetries and Bianchi I, exact."""
    conn = levi_civita(ra.get(name, **params))
    assert_connection(conn)
    report = check_curvature(conn.curvature())
    assert report.names == CURVATURE_LAWS
    assert_report(report)


@pytest.mark.parametrize("name,params", [("so", {"n": 6}), ("heavy_top", {}), ("sl2", {})])
def test_operator_curvature_laws_in_floats(name, params):
    """The matrix-free curvature (floats): the same laws to 1e-12 absolute — the components are
    sums of a few products of O(1) rationals, so rounding stays near 1e-15."""
    conn = levi_civita(ra.get(name, **params))
    report = check_curvature(conn.curvature("operator"), tolerance=1e-12)
    assert all(r.tolerance == 1e-12 for r in report)
    assert_report(report)


# -- every registered system --------------------------------------------------------------------
@pytest.mark.parametrize("name,options", SYSTEMS)
def test_system_laws(name, options):
    """Exact: S and the Casimirs are Casimirs of J, H and the conserved invariants have zero
    rate along the exact field, M∇H = 0, ż = J∇H + sM∇S. Sampled at 8 states inside the
    state constraints (relative tolerance 1e-10, see check_system): Ṡ ≥ 0 and the CasADi rhs
    equals the sympy equations."""
    system = cached_system(name, **options)
    report = check_system(system, samples=8, seed=1)
    assert report.names == SYSTEM_LAWS
    assert_report(report)
    assert "H" in system.conserved
    exact = [r for r in report if r.tolerance is None]
    assert [r.name for r in exact] == SYSTEM_LAWS[:6]


@pytest.mark.parametrize("name,options", SYSTEMS)
def test_system_laws_at_given_states_and_parameters(name, options):
    """The same call with explicit states (inside the domain) and changed parameters."""
    system = cached_system(name, **options)
    p = {k: 1.5 * v if v > 0 else v for k, v in system.parameters.items()}
    states = sample_states(system, 3, np.array([p[k] for k in system.parameter_names]), seed=5)
    report = check_system(system, samples=states, parameters=p, exact=False)
    assert report.names == SYSTEM_LAWS[:1] + SYSTEM_LAWS[6:]
    assert_report(report)


# -- each check fails, with the residual named, on a broken input --------------------------------
def _so3_table(changes: dict) -> dict:
    """so3's table [e_i, e_j] = ε_ijk e_k (Levi-Civita symbol from helpers) with ``changes``."""
    table = {(i, j, k): eps(i, j, k) for i, j, k in itertools.product(range(3), repeat=3)
             if eps(i, j, k)}
    table.update(changes)
    return table


def test_invalid_table_jacobi_fails():
    """[e1, e2] = e3 + e1 (antisymmetry kept): [[e1,e2],e3] + [[e2,e3],e1] + [[e3,e1],e2]
    = [e3 + e1, e3] + [e1, e1] + [e2, e2] = [e1, e3] = −e2, so Jac^{012}_1 = −1 only."""
    table = _so3_table({(0, 1, 0): 1, (1, 0, 0): -1})
    with pytest.raises(LieAlgebraError):
        LieAlgebra(table)  # the validating constructor refuses it ...
    report = check_algebra(table)  # ... the raw path diagnoses it
    assert report["antisymmetry"].holds
    assert report["Jacobi identity (algebra)"].residuals == {(0, 1, 2, 1): -1}
    message = "Jacobi identity (algebra): fails at index (0, 1, 2, 1) (zero-based) with residual -1"
    with pytest.raises(AssertionError, match=re.escape(message)):
        assert_algebra(table)


def test_non_antisymmetric_table_fails():
    """C^{00}_1 = 1: C^{00}_1 + C^{00}_1 = 2 at (0, 0, 1)."""
    table = _so3_table({(0, 0, 1): 1})
    assert check_algebra(table)["antisymmetry"].residuals == {(0, 0, 1): 2}
    with pytest.raises(AssertionError,
                       match=r"antisymmetry: fails at index \(0, 0, 1\).*residual 2"):
        assert_algebra(table)
    with pytest.raises(ValueError, match="exact"):
        check_algebra({(0, 1, 2): 0.5, (1, 0, 2): -0.5})


def test_wrong_christoffel_fails():
    """Levi-Civita Γ of so3 plus Δ with Δ^{01}_2 = 1 only. Torsion residual
    T^{ij}_k = Γ^{ij}_k − Γ^{ji}_k − ∂_k J^{ij} = Δ^{ij}_k − Δ^{ji}_k: +1 at (0,1,2), −1 at
    (1,0,2). Compatibility residual (Euclidean g) −(Δ^{ij}_k + Δ^{ik}_j): −1 at (0,1,2) and at
    (0,2,1)."""
    lp = LiePoisson(ra.get("so3"))
    good = levi_civita(ra.get("so3")).christoffel_array()
    gamma = {idx: good[idx] for idx in itertools.product(range(3), repeat=3) if good[idx] != 0}
    gamma[(0, 1, 2)] = gamma.get((0, 1, 2), 0) + 1
    report = check_connection(GivenConnection(lp, EuclideanMetric(3), gamma))
    assert report["torsion-free"].residuals == {(0, 1, 2): 1, (1, 0, 2): -1}
    assert report["metric compatibility"].residuals == {(0, 1, 2): -1, (0, 2, 1): -1}
    with pytest.raises(AssertionError,
                       match=r"torsion-free: fails at index \(0, 1, 2\).*residual 1"):
        assert_connection(GivenConnection(lp, EuclideanMetric(3), gamma))


@dataclass(frozen=True, eq=False)
class _ShiftedCurvature(Curvature):
    """A user curvature whose action adds α_0β_0γ_0 dz^0 to a correct one."""

    connection: Any
    base: Curvature

    def action(self, alpha, beta, gamma):
        out = np.array(self.base.action(alpha, beta, gamma), dtype=object)
        out[0] = out[0] + alpha[0] * beta[0] * gamma[0]
        return out


def test_broken_curvature_fails():
    """The shift makes R^{0000} = 1 (Euclidean g): antisymmetry R^{0000} + R^{0000} = 2,
    skew in the last pair also 2, Bianchi I 3·1 = 3 at (0,0,0,0); pair symmetry still holds."""
    conn = levi_civita(ra.get("so3"))
    bad = _ShiftedCurvature(conn, conn.curvature())
    report = check_curvature(bad)
    assert report["antisymmetry"].residuals == {(0, 0, 0, 0): 2}
    assert report["skew in the last pair"].residuals == {(0, 0, 0, 0): 2}
    assert report["Bianchi I"].residuals == {(0, 0, 0, 0): 3}
    assert report["pair symmetry"].holds
    with pytest.raises(AssertionError, match=r"antisymmetry: fails at index \(0, 0, 0, 0\).*"
                                             r"residual 2 .*and 2 more failing law"):
        assert_curvature(bad)


def _rigid_body(metric, entropy, **options):
    lp = LiePoisson(ra.get("so3"))
    l1, l2, l3 = lp.coords
    h = (l1**2 + l2**2 / 2 + l3**2 / 3) / 2
    return MetriplecticSystem(name="broken", poisson=lp, metric=metric, hamiltonian=h,
                              entropy=entropy(lp.coords), **options), lp.coords


def test_entropy_not_a_casimir_fails():
    """S = L1 on so3 ({L^i, L^j} = −ε^{ijk}L^k): (J∇S)^i = J^{i0} = −ε^{i0k}L^k, i.e.
    (0, L3, −L2); only that law fails (H stays conserved: M∇H = 0 for any S). The
    constructor refuses such a system unless asked explicitly; the law check still names
    the failure when it was built anyway."""
    with pytest.raises(ValueError, match="the entropy L1 is not a Casimir"):
        _rigid_body(EuclideanMetric(3), lambda z: z[0])
    system, (l1, l2, l3) = _rigid_body(EuclideanMetric(3), lambda z: z[0],
                                       allow_non_casimir_entropy=True)
    report = check_system(system, samples=4)
    assert report["entropy is a Casimir"].residuals == {(1,): l3, (2,): -l2}
    assert report.failures() == (report["entropy is a Casimir"],)
    with pytest.raises(AssertionError, match=r"system broken: entropy is a Casimir: fails at "
                                             r"index \(1,\) \(zero-based\) with residual L3"):
        assert_system(system, samples=4)


def test_negative_entropy_production_is_caught():
    """Milnor's left-invariant metric diag(1, 1, 5) on su(2) has planes of negative sectional
    curvature (DESIGN.md): with S = |L|²/2 a Casimir every exact law holds, and the sampled Ṡ
    is negative at some of 8 states; each flagged value equals the exact Ṡ there."""
    system, z = _rigid_body(ConstantMetric(sympy.diag(1, 1, 5)),
                            lambda z: (z[0] ** 2 + z[1] ** 2 + z[2] ** 2) / 2)
    report = check_system(system, samples=8, seed=0)
    # the gate's law (the exact witness) and the sampled production both see it
    assert report.failures() == (report["dissipation not proven indefinite"],
                                 report["entropy production >= 0"])
    assert check_system(system, samples=8, seed=0, allow_indefinite=True).failures() == (
        report["entropy production >= 0"],)
    states = sample_states(system, 8, np.array([]), seed=0)
    bad = report["entropy production >= 0"].residuals
    assert bad
    for (s,), value in bad.items():
        exact = system.entropy_production.subs(dict(zip(z, states[s], strict=True)))
        assert float(exact) < 0
        assert value == pytest.approx(float(exact), rel=1e-12)
    with pytest.raises(AssertionError, match=r"entropy production >= 0: fails at index"):
        assert_system(system, samples=8, seed=0, allow_indefinite=True)


# -- the fixed-step integrator on every registered system ------------------------------------------
@pytest.mark.parametrize("name", rs.names())
def test_rk4_step_is_fourth_order_on_every_system(name):
    """Halving dt divides the RK4 error at t = 1 by 2⁴ = 16 (ratio in (14, 18)), against DOP853
    at rtol 1e-13. The coarsest step count whose error stays above 1e-9 (far above the
    reference's own error) is used, so a slowly varying field does not hide in round-off."""
    system = cached_system(name)
    p = system.parameter_vector
    z0 = sample_states(system, 1, p, seed=2)[0]
    step = rk4_step(system.rhs)
    ref = solve_ivp(lambda t, z: np.asarray(system.rhs(z, p)).ravel(), (0.0, 1.0), z0,
                    method="DOP853", rtol=1e-13, atol=1e-14).y[:, -1]

    def error(n: int) -> float:
        z = ca.DM(z0)
        for _ in range(n):
            z = step(z, p, 1.0 / n)
        return float(np.linalg.norm(np.asarray(z).ravel() - ref))

    n = next(n for n in (40, 20, 10, 5, 3) if error(2 * n) > 1e-9)
    assert 14.0 < error(n) / error(2 * n) < 18.0
