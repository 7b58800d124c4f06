r"""The energy–Casimir certificate (rpgeom.dynamics.certificate).

Hand derivation for the heavy top, S = C(Γ·L), conserved H and |Γ|² (Γ·L is driven), at the
sleeping top z* = (0, 0, L, 0, 0, G), x* = GL:

    ∇S = C'(x*)(0, 0, G, 0, 0, L),  ∇H = (0, 0, L/I3, 0, 0, ξ),  ∇|Γ|² = (0, 0, 0, 0, 0, 2G)
    => μ = C' G I3 / L,  ν = (C' L − μ ξ) / (2G) = C' (L² − I3 ξ G) / (2GL).

T Σ = span(e_L1, e_L2, e_Γ1, e_Γ2), and on each pair (L_i, Γ_i) the Hessian of
F = −S + μH + ν|Γ|² is [[μ/I1, −C'], [−C', 2ν]] (∇x∇xᵀ vanishes on T Σ). So with
I1 = 1, I3 = 2, ξ = 1, λ = 1/10 (linear C): at (L, G) = (5, 3): μ = 3/25, ν = 19/300.
Positive definite iff μ/I1 > 0 and 2νμ/I1 > C'², i.e. (I3 − I1)L² > I3²ξG: L² > 4G here.
Rigid body, S = λ|L|²/2, conserved H only: at the axis c e_k, μ = λ I_k and the projected
Hessian is diag(λ(I_k/I_i − 1)), i ≠ k: a maximum of S iff λ(I_k − I_i) > 0.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy
from helpers import cached_system

from rpgeom.dynamics.certificate import STABLE, UNDECIDED, UNSTABLE, certify


def _top(entropy="linear", **params):
    s = cached_system("heavy_top", entropy=entropy)
    return s.with_parameters(**params) if params else s


def test_sleeping_top_multipliers_and_hessian_by_hand():
    cert = certify(_top(), [0, 0, 5, 0, 0, 3])
    assert cert.verdict == STABLE and cert.exact
    R = sympy.Rational
    assert cert.multipliers == {"H": R(3, 25), "Gamma^2": R(19, 300)}
    mu, nu, c1 = R(3, 25), R(19, 300), R(1, 10)
    # the basis is e_L1, e_L2, e_G1, e_G2 (checked), so P is the block matrix of the docstring
    basis = sympy.Matrix(cert.basis)
    assert basis == sympy.Matrix(6, 4, lambda i, j: 1 if (i, j) in
                                 {(0, 0), (1, 1), (3, 2), (4, 3)} else 0)
    want = sympy.Matrix([[mu, 0, -c1, 0], [0, mu, 0, -c1], [-c1, 0, 2 * nu, 0],
                         [0, -c1, 0, 2 * nu]])
    assert cert.hessian == want
    assert cert.asymptotic is True  # λ > 0: the dissipation damps every tangent mode


def test_unstable_sleeping_top_has_a_tangent_witness_of_higher_entropy():
    s = _top()
    z = [0, 0, 3, 0, 0, 3]  # L² = 9 < 4G = 12
    cert = certify(s, z)
    assert cert.verdict == UNSTABLE
    v = sympy.Matrix(cert.witness)
    # independently: the tangent conditions and the Hessian of F from sympy directly
    L1, L2, L3, G1, G2, G3 = s.coords
    at = dict(zip(s.coords, z, strict=True)) | {sym: sympy.Rational(repr(s.parameters[str(sym)]))
                                                for sym in s.parameter_symbols}
    H = s.hamiltonian
    S, C = s.entropy, G1**2 + G2**2 + G3**2
    for g in (H, C):
        grad = sympy.Matrix([g]).jacobian(list(s.coords)).subs(at)
        assert (grad * v)[0] == 0
    mu, nu = cert.multipliers["H"], cert.multipliers["Gamma^2"]
    hess = sympy.hessian(-S + mu * H + nu * C, list(s.coords)).subs(at)
    assert (v.T * hess * v)[0] == cert.witness_value < 0


def test_verdict_flips_exactly_at_the_predicted_boundary():
    s = _top()
    # boundary L² = 4 I1 ξ G at (L, G) = (4, 4): the quadratic test cannot decide
    assert certify(s, [0, 0, 4, 0, 0, 4]).verdict == UNDECIDED
    assert certify(s, [0, 0, "4001/1000", 0, 0, 4]).verdict == STABLE
    assert certify(s, [0, 0, "3999/1000", 0, 0, 4]).verdict == UNSTABLE
    # the sign of lambda flips it too (S = -|λ|x has its maximum elsewhere)
    assert certify(s.with_parameters(lam=-0.1), [0, 0, 5, 0, 0, 3]).verdict == UNSTABLE


@pytest.mark.parametrize("z", [[0.1, 0, 5, 0, 0, 3], [0, 0, 5, 0.2, 0, 3]])
def test_non_critical_state_is_refused_naming_the_residual(z):
    with pytest.raises(ValueError, match="not a critical point of S.*residual"):
        certify(_top(), z)


def test_resting_top_is_an_equilibrium_on_a_singular_level_set():
    # L = 0: the flow rests (M ∝ |ω|² = 0), but ∇H = (0,0,0,0,0,ξ) ∥ ∇|Γ|² = (0,...,0,2G):
    # Σ is not a manifold there, no multipliers are unique: undecided, said why
    cert = certify(_top(), [0, 0, 0, 0, 0, 3])
    assert cert.verdict == UNDECIDED and "linearly dependent" in cert.reason


def test_log_entropy_domain_is_refused():
    with pytest.raises(ValueError, match="domain"):
        certify(_top("log"), [0, 0, 5, 0, 0, -3])


@pytest.mark.parametrize("lam,stable_axis", [(0.1, 2), (-0.1, 0)])
def test_rigid_body_principal_axes(lam, stable_axis):
    """I = (1, 2, 3): λ > 0 makes only the largest axis an entropy maximum, λ < 0 the smallest;
    the middle axis is never one (classically, both extreme axes are Hamiltonian-stable)."""
    rb = cached_system("rigid_body").with_parameters(lam=lam)
    for k in range(3):
        z = [0, 0, 0]
        z[k] = 1
        cert = certify(rb, z)
        assert cert.multipliers == {"H": sympy.Rational(repr(lam)) * (k + 1)}
        assert cert.verdict == (STABLE if k == stable_axis else UNSTABLE)
        if cert.verdict == UNSTABLE:
            assert cert.witness is not None and cert.witness[k] == 0


def test_relaxed_float_state_is_accepted_as_inexact():
    s = _top()
    eq = s.relax([0.2, 0, 5, 0.1, 0, 2.998])
    assert eq.converged
    cert = certify(s, eq.z)
    assert cert.verdict == STABLE and not cert.exact
    assert "only within" in cert.reason


def test_json_and_html():
    cert = certify(_top(), [0, 0, 3, 0, 0, 3])
    data = json.loads(json.dumps(cert.to_json()))
    assert data["verdict"] == "unstable" and data["multipliers"]["H"] == "1/5"
    assert len(data["witness"]) == 6
    assert "unstable" in cert._repr_html_()
    assert np.isfinite(float(sympy.Rational(data["witness_value"])))


def test_cli_certify_json_and_refusal(capsys):
    from rpgeom.app.cli import main

    assert main(["stability", "heavy_top", "--equilibrium", "0,0,3,0,0,3", "--certify",
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["verdict"] == "unstable" and data["witness"] == ["1/2", "0", "0", "1", "0", "0"]
    assert main(["stability", "heavy_top", "--equilibrium", "0.1,0,5,0,0,3", "--certify"]) == 2
    assert "not a critical point" in capsys.readouterr().err
