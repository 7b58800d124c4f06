r"""The paper's linear-stability formulas for the symmetric heavy top, checked and corrected.

At the exact equilibria z* = (0, 0, L*, 0, 0, Γ*) the Jacobian has two zero rows (δL3, δΓ3)
and a 4×4 block on (δL1, δL2, δΓ1, δΓ2). Writing κ = C'(L*Γ*) (λ, λ/x, λx for the linear, log
and quadratic entropies) and I3 = 2 I1, the block's characteristic polynomial is, derived
below with sympy from rpgeom's exact equations,

    (μ² + (κL*Γ*/(2I1²)) μ + ((L*)² − 4Γ*I1ξ)/(4I1²))²,

so the spectrum is (0, 0, A, A, B, B) with

    A, B = (−κL*Γ* ∓ √(κ²(L*Γ*)² − 4I1²(L*)² + 16Γ*I1³ξ)) / (4I1²),

and the top is linearly (asymptotically, on the level set) stable iff κL*Γ* > 0 and
(L*)² > 4Γ*I1ξ. For C = λx this is the paper's formula. For C = λ log x (κL*Γ* = λ) the paper
prints 16Γ*I1³ξ where 16(Γ*)³I1³ξ is needed (after its multiplication by Γ*), and from it the
criterion Γ*(L*)² > 4I1ξ, which is wrong; the right one is (L*)² > 4Γ*I1ξ (for λ > 0), the
same as for C = λx. See docs/errata.rst.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy
from helpers import (
    cached_system,
    corrected_ab,
    corrected_stable,
    kappa,
    match_multiset,
    paper_ab_linear,
    paper_ab_log,
)

from rpgeom.dynamics.stability import MARGINAL, STABLE, UNSTABLE

BLOCK = [0, 1, 3, 4]  # δL1, δL2, δΓ1, δΓ2


# -- the paper's printed criteria and the corrected discriminant -----------------------------
# (the printed and corrected eigenvalue formulas are in helpers.py, shared with test_stability)
def paper_criterion_linear(L, G, I1, xi):
    """Printed: 'When the root is real, the system is linearly stable iff (L*)² ≥ 4Γ*I1ξ'."""
    return L**2 >= 4 * G * I1 * xi


def paper_criterion_log(L, G, I1, xi):
    """Printed: 'The system is linearly stable when Γ*(L*)² > 4I1ξ'."""
    return G * L**2 > 4 * I1 * xi


def discriminant(entropy, L, G, lam, I1, xi):
    b = kappa(entropy, L, G, lam) * L * G
    return b**2 - 4 * I1**2 * L**2 + 16 * G * I1**3 * xi


def nonzero_eigenvalues(lin, scale):
    ev = lin.eigenvalues
    zeros = [e for e in ev if abs(e) <= 1e-12 * scale]
    return [e for e in ev if abs(e) > 1e-12 * scale], len(zeros)


def equilibrium(L, G):
    return np.array([0.0, 0.0, L, 0.0, 0.0, G])


# -- exact, symbolic ---------------------------------------------------------------------------
def _block(system, I3_is_2I1=True):
    z = system.coords
    p = dict(zip(system.parameter_names, system.parameter_symbols, strict=True))
    Ls, Gs = sympy.symbols("Lstar Gstar", real=True)
    at = dict(zip(z, [0, 0, Ls, 0, 0, Gs], strict=True))
    jac = sympy.Matrix(system.equations).jacobian(z).subs(at)
    if I3_is_2I1:
        jac = jac.subs(p["I3"], 2 * p["I1"])
    return jac.applyfunc(sympy.simplify), Ls, Gs, p


@pytest.mark.parametrize("entropy", ["linear", "log", "quadratic"])
def test_equilibria_are_exact(entropy):
    system = cached_system("heavy_top", entropy=entropy)
    z = system.coords
    Ls, Gs = sympy.symbols("Lstar Gstar", positive=True)
    at = dict(zip(z, [0, 0, Ls, 0, 0, Gs], strict=True))
    assert [sympy.simplify(e.subs(at)) for e in system.equations] == [0] * 6
    rng = np.random.default_rng(0)
    for _ in range(20):
        zs = equilibrium(rng.uniform(0.1, 8), rng.uniform(0.1, 5))
        assert np.all(system.vector_field(zs) == 0.0)


@pytest.mark.parametrize("entropy", ["linear", "log", "quadratic"])
def test_printed_linearization_matrix(entropy):
    """The paper's linearized equations (general I1, I3), typed from the tex, equal the
    Jacobian of rpgeom's equations at z*; the δL3 and δΓ3 rows and columns vanish."""
    system = cached_system("heavy_top", entropy=entropy)
    jac, L, G, p = _block(system, I3_is_2I1=False)
    I1, I3, xi, lam = p["I1"], p["I3"], p["xi"], p["lam"]
    c = {"linear": lam, "log": lam / (L * G), "quadratic": lam * L * G}[entropy]
    k = 1 / I1 - 1 / I3
    # rows: δL1', δL2', δΓ1', δΓ2'; columns: δL1, δL2, δΓ1, δΓ2
    printed = sympy.Matrix([
        [-c * L * G / (I1 * I3), -L * k, c * L**2 / I3**2, xi],
        [L * k, -c * L * G / (I1 * I3), -xi, c * L**2 / I3**2],
        [0, -G / I1, 0, L / I3],
        [G / I1, 0, -L / I3, 0],
    ])
    assert sympy.simplify(jac.extract(BLOCK, BLOCK) - printed) == sympy.zeros(4, 4)
    assert jac.row(2) == sympy.zeros(1, 6) and jac.row(5) == sympy.zeros(1, 6)
    assert jac.col(2) == sympy.zeros(6, 1) and jac.col(5) == sympy.zeros(6, 1)


@pytest.mark.parametrize("entropy", ["linear", "log", "quadratic"])
def test_block_characteristic_polynomial(entropy):
    """det(μ − M_block) = ((μ − A)(μ − B))² with the corrected A, B (all three entropies);
    the printed A, B satisfy this for C = λx and do not for C = λ log x."""
    system = cached_system("heavy_top", entropy=entropy)
    jac, L, G, p = _block(system)
    I1, xi, lam = p["I1"], p["xi"], p["lam"]
    mu = sympy.Symbol("mu")
    cp = jac.extract(BLOCK, BLOCK).charpoly(mu).as_expr()

    def squared_quadratic(a, b):
        return (mu**2 - sympy.expand(a + b) * mu + sympy.expand(a * b)) ** 2

    c = {"linear": lam, "log": lam / (L * G), "quadratic": lam * L * G}[entropy]
    bb = c * L * G
    root = sympy.sqrt(bb**2 - 4 * I1**2 * L**2 + 16 * G * I1**3 * xi)
    a_c, b_c = (-bb - root) / (4 * I1**2), (-bb + root) / (4 * I1**2)
    assert sympy.simplify(cp - squared_quadratic(a_c, b_c)) == 0
    if entropy == "linear":
        root = sympy.sqrt(-4 * I1**2 * L**2 + G**2 * L**2 * lam**2 + 16 * G * I1**3 * xi)
        a_p, b_p = (-G * L * lam - root) / (4 * I1**2), (-G * L * lam + root) / (4 * I1**2)
        assert sympy.simplify(cp - squared_quadratic(a_p, b_p)) == 0
    if entropy == "log":
        root = sympy.sqrt(-4 * G**2 * I1**2 * L**2 + G**2 * lam**2 + 16 * G * I1**3 * xi)
        a_p, b_p = (-G * lam - root) / (4 * I1**2 * G), (-G * lam + root) / (4 * I1**2 * G)
        diff = sympy.simplify(cp - squared_quadratic(a_p, b_p))
        assert diff != 0
        # the printed product AB is L²/(4I1²) − ξ/(I1Γ) instead of L²/(4I1²) − Γξ/I1:
        assert sympy.simplify(a_p * b_p - (L**2 / (4 * I1**2) - xi / (I1 * G))) == 0
        assert sympy.simplify(a_c * b_c - (L**2 / (4 * I1**2) - G * xi / I1)) == 0
        # ... and it is right only when Γ*² = 1
        assert sympy.simplify(diff.subs(G, 1)) == 0
        # writing the paper's form with (Γ*)³ in the root gives the right answer:
        root3 = sympy.sqrt(-4 * G**2 * I1**2 * L**2 + G**2 * lam**2 + 16 * G**3 * I1**3 * xi)
        a_f, b_f = (-G * lam - root3) / (4 * I1**2 * G), (-G * lam + root3) / (4 * I1**2 * G)
        assert sympy.simplify(cp - squared_quadratic(a_f, b_f)) == 0


# -- numerical, at many random equilibria --------------------------------------------------
def _random_cases(rng, n_sets, per_set, signs):
    for _ in range(n_sets):
        lam = float(rng.uniform(0.02, 2.0))
        I1 = float(rng.uniform(0.3, 3.0))
        xi = float(rng.uniform(0.2, 3.0))
        pts = []
        while len(pts) < per_set:
            L = float(rng.uniform(0.3, 8.0)) * (rng.choice([-1, 1]) if signs else 1)
            G = float(rng.uniform(0.2, 5.0)) * (rng.choice([-1, 1]) if signs else 1)
            margin = abs(L**2 - 4 * G * I1 * xi) / max(L**2, 4 * abs(G) * I1 * xi)
            if margin < 0.03:
                continue  # too close to the stability boundary to classify robustly
            pts.append((L, G))
        yield lam, I1, xi, pts


@pytest.mark.parametrize("entropy,signs", [("linear", True), ("log", False)])
def test_random_equilibria_against_formulas(entropy, signs):
    """~200 random (L*, Γ*, λ, I1, ξ) with I3 = 2I1: eigenvalues of ``linearize`` vs the
    formulas, classification vs the criteria (paper's and corrected)."""
    rng = np.random.default_rng(20240 + len(entropy))
    base = cached_system("heavy_top", entropy=entropy)
    n_checked = n_real = n_paper_criterion_wrong = n_paper_formula_wrong = 0
    for lam, I1, xi, pts in _random_cases(rng, 25, 8, signs):
        system = base.with_parameters(lam=lam, I1=I1, I3=2 * I1, xi=xi)
        for L, G in pts:
            zs = equilibrium(L, G)
            assert np.all(system.vector_field(zs) == 0.0)
            lin = system.linearize(zs)
            scale = max(1.0, float(np.abs(lin.eigenvalues).max()))
            nz, n_zero = nonzero_eigenvalues(lin, scale)
            assert n_zero == 2 and lin.expected_zeros == 2
            disc = discriminant(entropy, L, G, lam, I1, xi)
            if abs(disc) < 1e-6 * (16 * I1**4) * scale**2:
                continue  # A = B: a defective block, eigenvalues only to √eps
            a, b = corrected_ab(entropy, L, G, lam, I1, xi)
            assert match_multiset(nz, [a, a, b, b], 0) < 1e-9 * scale
            paper = (paper_ab_linear if entropy == "linear" else paper_ab_log)(L, G, lam, I1, xi)
            paper_err = match_multiset(nz, [paper[0], paper[0], paper[1], paper[1]], 0)
            if entropy == "linear":
                assert paper_err < 1e-9 * scale
            elif paper_err > 1e-6 * scale:
                n_paper_formula_wrong += 1
            want = STABLE if corrected_stable(entropy, L, G, lam, I1, xi) else UNSTABLE
            assert lin.classification == want, (L, G, lam, I1, xi, lin.eigenvalues)
            n_checked += 1
            # the paper's criteria, in the paper's setting L*, Γ*, λ > 0
            if L > 0 and G > 0:
                if entropy == "linear":
                    if disc >= 0:  # "when the root is real"
                        n_real += 1
                        assert paper_criterion_linear(L, G, I1, xi) == (want == STABLE)
                    else:  # "when the root is complex, always stable"
                        assert want == STABLE
                else:
                    if paper_criterion_log(L, G, I1, xi) != (want == STABLE):
                        n_paper_criterion_wrong += 1
    assert n_checked >= 190
    if entropy == "linear":
        assert n_real >= 20
    else:
        # the printed log formula and criterion are wrong on a large share of the samples
        assert n_paper_formula_wrong >= 0.8 * n_checked
        assert n_paper_criterion_wrong >= 20


def test_log_criterion_counterexample():
    """I1 = ξ = 1, I3 = 2, λ = 0.1, L* = 2, Γ* = 2: the paper's Γ*(L*)² = 8 > 4I1ξ = 4 says
    stable; but (L*)² = 4 < 4Γ*I1ξ = 8, and B = (−λ + √(λ² + 16))/4 ≈ +0.975 > 0."""
    system = cached_system("heavy_top", entropy="log", lam=0.1, I1=1.0, I3=2.0, xi=1.0)
    L, G = 2.0, 2.0
    assert paper_criterion_log(L, G, 1.0, 1.0)
    lin = system.linearize(equilibrium(L, G))
    assert lin.classification == UNSTABLE
    b = (-0.1 + np.sqrt(0.01 + 16)) / 4
    assert np.max(lin.eigenvalues.real) == pytest.approx(b, rel=1e-9)
    # printed formula: B = (−λ + √(λ² − 4L² + 16/Γ))/4 = (−0.1 + √(−7.99))/4, complex, Re < 0
    assert paper_ab_log(L, G, 0.1, 1.0, 1.0)[1].real < 0


def test_linear_criterion_equality_is_marginal():
    """The printed '≥' in (L*)² ≥ 4Γ*I1ξ: at equality B = 0 (a double zero), so the
    equilibrium is not asymptotically stable; rpgeom classifies it as marginal."""
    system = cached_system("heavy_top", entropy="linear", lam=0.1, I1=1.0, I3=2.0, xi=1.0)
    L, G = 2.0, 1.0  # L² = 4 = 4ΓI1ξ
    assert paper_criterion_linear(L, G, 1.0, 1.0)
    lin = system.linearize(equilibrium(L, G))
    assert lin.classification == MARGINAL
    assert sum(abs(e) < 1e-12 for e in lin.eigenvalues) == 4
    a, b = paper_ab_linear(L, G, 0.1, 1.0, 1.0)
    assert abs(b) < 1e-12 and a.real < 0


def test_general_inertia_eigenvalues_are_two_conjugate_pairs():
    """For I3 ≠ 2I1 the spectrum is (0, 0, A, A*, B, B*) with A ≠ B (the block is a complex
    2×2 system and its conjugate), and Re A + Re B = −κL*Γ*/(I1I3) < 0 for κL*Γ* > 0."""
    rng = np.random.default_rng(9)
    base = cached_system("heavy_top", entropy="linear")
    for _ in range(5):
        I1, I3, lam, xi = rng.uniform(0.5, 2), rng.uniform(0.5, 4), rng.uniform(0.05, 1), 1.0
        if abs(I3 - 2 * I1) < 0.2:
            continue
        system = base.with_parameters(I1=I1, I3=I3, lam=lam, xi=xi)
        for _ in range(4):
            L, G = rng.uniform(0.5, 6), rng.uniform(0.2, 4)
            lin = system.linearize(equilibrium(L, G))
            scale = max(1.0, float(np.abs(lin.eigenvalues).max()))
            nz, _ = nonzero_eigenvalues(lin, scale)
            assert len(nz) == 4
            assert all(abs(e.imag) > 1e-9 for e in nz)  # no real ones: two conjugate pairs
            assert match_multiset(nz, [np.conj(e) for e in nz], 0) < 1e-9 * scale
            upper = sorted((e for e in nz if e.imag > 0), key=lambda e: e.real)
            assert len(upper) == 2 and abs(upper[0] - upper[1]) > 1e-6
            assert sum(e.real for e in upper) == pytest.approx(-lam * L * G / (I1 * I3),
                                                               rel=1e-8)


# -- the paper's printed eigenvalues ---------------------------------------------------------
#: (entropy, λ, L(0), Γ(0), the paper's nominal (L*, Γ*) or None, printed eigenvalues, note)
PAPER_CLAIMS = [
    ("linear", 0.1, (1, 0, 4.2), (1, 0, 2.8), (5.0, 3.0), [-.38 + 1.76j, -.38 - 1.76j]),
    ("linear", 1.0, (.5, 0, 5.2), (.3, 0, 3), (5.0, 3.0), [-7.03, -.46]),
    ("log", 1.0, (.5, 0, 5.2), (.3, 0, 3), (5.2, 3.0), [-0.25 + 2j, -0.25 - 2j]),
    ("log", 0.1, (1, 0, 4.2), (1, 0, 2.8), None, [-0.025 + 1.67j, -0.025 - 1.67j]),
    ("quadratic", 0.1, (1, 0, 4.2), (1, 0, 2.8), None, [-8.31, -0.21]),
    ("quadratic", 1.0, (.5, 0, 5.2), (.3, 0, 3), None, [-11.85, -0.317]),
]


def _paper_claim_rows():
    """The rows of the table in docs/errata.rst (computed, not typed)."""
    rows = []
    for entropy, lam, L0, G0, nominal, printed in PAPER_CLAIMS:
        system = cached_system("heavy_top", entropy=entropy, lam=lam, I1=1.0, I3=2.0, xi=1.0)
        eq = system.relax([*L0, *G0])
        assert eq.converged, eq.message
        lin = system.linearize(eq.z)
        reached = sorted({complex(round(e.real, 6), round(e.imag, 6)) for e in lin.eigenvalues
                          if abs(e) > 1e-9}, key=lambda e: (e.real, e.imag))
        nom = corrected_ab(entropy, *nominal, lam, 1.0, 1.0) if nominal else None
        rows.append((entropy, lam, L0, G0, eq.z, nominal, nom, reached, printed))
    return rows


def rel_dev(got, want):
    return match_multiset(list(got), list(want), 0) / max(abs(w) for w in want)


def test_paper_eigenvalue_claims():
    """The linear λ = 0.1 and λ = 1 and the log λ = 1 claims are the eigenvalues at the paper's
    nominal equilibrium (to the printed digits), not at the one the stated initial state
    reaches; the quadratic λ = 1 claim matches λ = 0.1 (not 1) at (5.2, 3.0)."""
    rows = {(r[0], r[1]): r for r in _paper_claim_rows()}
    # nominal points reproduce the printed values to their rounding
    for key, tol in [(("linear", 0.1), 0.01), (("linear", 1.0), 0.01), (("log", 1.0), 0.05)]:
        _, _, _, _, _, _, nom, reached, printed = rows[key]
        assert rel_dev(nom, printed) < tol, key
    # ... while the reached equilibria are clearly elsewhere
    assert rel_dev(rows[("linear", 0.1)][7], [-.38 + 1.76j, -.38 - 1.76j]) > 0.2
    assert rel_dev(rows[("linear", 1.0)][7], [-7.03, -.46]) > 0.04
    # log λ = 0.1: the printed imaginary part 1.67 is neither at the reached point nor at (5, 3)
    reached = rows[("log", 0.1)][7]
    assert all(abs(abs(e.imag) - 1.67) > 0.2 for e in reached)
    assert abs(corrected_ab("log", 5.0, 3.0, 0.1, 1.0, 1.0)[1].imag - 1.67) > 0.1
    # quadratic λ = 1: printed (−11.85, −0.317) = λ = 0.1 at (5.2, 3.0); reached: (−124.9, −0.031)
    ab = corrected_ab("quadratic", 5.2, 3.0, 0.1, 1.0, 1.0)
    assert rel_dev(ab, [-11.85, -0.317]) < 0.002
    assert rel_dev(rows[("quadratic", 1.0)][7], [-11.85, -0.317]) > 5
    # quadratic λ = 0.1: close to the reached point (within 3 %)
    assert rel_dev(rows[("quadratic", 0.1)][7], [-8.31, -0.21]) < 0.03
