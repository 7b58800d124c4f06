"""Tests of the plug-in systems: derived equations, brackets, invariants, input checks.

Expected values come from outside the library:

* the heavy-top equations of motion are typed from the source paper
  (``paper/metriplectic-heavy-top.tex``, "Heavy Top Bracket" and "Dynamics of The Heavy
  Top"), with the Hamiltonians read with squares (DESIGN.md);
* the curvature bracket is recomputed here from the Poisson tensor by hand-written
  formulas (Γ = ½(c − c + c), R = ΓΓ − ΓΓ − cΓ; DESIGN.md), with J built independently
  (from the paper's heavy-top bracket, from so(4) matrix commutators);
* the CasADi functions are compared with sympy ``lambdify`` of the exact equations and
  with finite differences.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import sympy
from helpers import cached_system

import rpgeom.systems as rs
from rpgeom import EuclideanMetric, LiePoisson, algebras
from rpgeom.dynamics.system import MetriplecticSystem

ENTROPIES = ("linear", "log", "quadratic")
#: Every registered plug-in (a new one is tested by the registry-wide laws here and in
#: tests/test_laws.py); the heavy top also runs with each entropy kind.
SYSTEMS = tuple(rs.names())
OTHER_SYSTEMS = tuple(n for n in SYSTEMS if n != "heavy_top")


def _eps(i: int, j: int, k: int) -> int:
    return (i - j) * (j - k) * (k - i) // 2


def vanishes(e) -> bool:
    """Whether a rational function of the symbols (or every entry of a matrix of them) is
    identically 0: ``cancel`` writes it as p/q with p and q coprime expanded polynomials,
    a normal form, so it is 0 exactly when the function is (a decision, where ``simplify``
    is a search for a short form, and slower)."""
    entries = list(e) if isinstance(e, sympy.MatrixBase) else [e]
    return all(sympy.cancel(x) == 0 for x in entries)


@pytest.fixture(scope="module")
def heavy():
    """heavy_top systems by entropy kind (default parameters)."""
    return {e: cached_system("heavy_top", entropy=e) for e in ENTROPIES}


@pytest.fixture(scope="module")
def systems(heavy):
    return {"heavy_top": heavy["linear"], **{n: cached_system(n) for n in OTHER_SYSTEMS}}


# -- the paper's printed equations of motion -------------------------------------------------
def paper_heavy_top_rhs(sym: dict, cprime):
    """The six ODEs printed in the paper for C'(Γ·L) = ``cprime(x)`` (typed from the tex)."""
    L1, L2, L3, G1, G2, G3 = sym["L1"], sym["L2"], sym["L3"], sym["G1"], sym["G2"], sym["G3"]
    I1, I3, xi = sym["I1"], sym["I3"], sym["xi"]
    cp = cprime(G1 * L1 + G2 * L2 + G3 * L3)
    return [
        -L2 * L3 * (1 / I1 - 1 / I3) + xi * G2
        + cp * ((L2**2 / I1**2 + L3**2 / I3**2) * G1 - L1 * L2 / I1**2 * G2
                - L1 * L3 / (I1 * I3) * G3),
        L1 * L3 * (1 / I1 - 1 / I3) - xi * G1
        + cp * (-L1 * L2 / I1**2 * G1 + (L1**2 / I1**2 + L3**2 / I3**2) * G2
                - L2 * L3 / (I1 * I3) * G3),
        cp * (-L1 * L3 / (I1 * I3) * G1 - L2 * L3 / (I1 * I3) * G2
              + (L2**2 / I1**2 + L1**2 / I1**2) * G3),
        G2 * L3 / I3 - G3 * L2 / I1,
        G3 * L1 / I1 - G1 * L3 / I3,
        G1 * L2 / I1 - G2 * L1 / I1,
    ]


def _heavy_symbols(system):
    z = system.coords
    p = dict(zip(system.parameter_names, system.parameter_symbols, strict=True))
    return {"L1": z[0], "L2": z[1], "L3": z[2], "G1": z[3], "G2": z[4], "G3": z[5], **p}


CPRIME = {"linear": lambda lam: (lambda x: lam),
          "log": lambda lam: (lambda x: lam / x),
          "quadratic": lambda lam: (lambda x: lam * x)}


@pytest.mark.parametrize("entropy", ENTROPIES)
def test_heavy_top_equations_equal_the_papers_odes(heavy, entropy):
    system = heavy[entropy]
    assert system.state_names == ["L1", "L2", "L3", "Gamma1", "Gamma2", "Gamma3"]
    sym = _heavy_symbols(system)
    # the equations are in the parameter symbols, not numbers
    assert {"I1", "I3", "xi", "lam"} <= {str(s) for e in system.equations for s in e.free_symbols}
    expected = paper_heavy_top_rhs(sym, CPRIME[entropy](sym["lam"]))
    for name, got, want in zip(system.state_names, system.equations, expected, strict=True):
        assert vanishes(got - want), f"d{name}/dt differs from the paper"


@pytest.mark.parametrize("entropy", ENTROPIES)
def test_heavy_top_hamiltonian_and_dissipative_parts_separately(heavy, entropy):
    """Hamiltonian part: L×ω + Γ×(ξ e3), Γ×ω; dissipative: C'(x)(|ω|²Γ − (ω·Γ)ω), 0."""
    system = heavy[entropy]
    s = _heavy_symbols(system)
    L = sympy.Matrix([s["L1"], s["L2"], s["L3"]])
    G = sympy.Matrix([s["G1"], s["G2"], s["G3"]])
    w = sympy.Matrix([L[0] / s["I1"], L[1] / s["I1"], L[2] / s["I3"]])
    ham = list(L.cross(w) + G.cross(sympy.Matrix([0, 0, s["xi"]]))) + list(G.cross(w))
    cp = CPRIME[entropy](s["lam"])(G.dot(L))
    dis = list(cp * (w.dot(w) * G - w.dot(G) * w)) + [0, 0, 0]
    for got, want in zip(system.hamiltonian_field, ham, strict=True):
        assert vanishes(got - want)
    for got, want in zip(system.dissipative_field, dis, strict=True):
        assert vanishes(got - want)


@pytest.mark.parametrize("entropy", ENTROPIES)
def test_heavy_top_equations_equal_the_papers_general_fdot(heavy, entropy):
    """The paper's ḟ = −ε^{ijk}L^i f_{L^j} ω^k − Γ^i(ε^{ij3} f_{L^j} ξ − ε^{ijk} ω^j f_{Γ^k})
    + C'(Γ·L)(ω²δ^{ij} − ω^iω^j) f_{L^j} Γ^i, applied to f = z^m (C' of Γ·L, not Γ·ω)."""
    system = heavy[entropy]
    s = _heavy_symbols(system)
    L = [s["L1"], s["L2"], s["L3"]]
    G = [s["G1"], s["G2"], s["G3"]]
    w = [L[0] / s["I1"], L[1] / s["I1"], L[2] / s["I3"]]
    w2 = sum(x**2 for x in w)
    cp = CPRIME[entropy](s["lam"])(sum(a * b for a, b in zip(G, L, strict=True)))
    for m, (f, got) in enumerate(zip(system.coords, system.equations, strict=True)):
        fl = [sympy.diff(f, x) for x in L]
        fg = [sympy.diff(f, x) for x in G]
        fdot = sympy.Integer(0)
        for i, j, k in itertools.product(range(3), repeat=3):
            fdot += -_eps(i, j, k) * L[i] * fl[j] * w[k] + G[i] * _eps(i, j, k) * w[j] * fg[k]
        for i, j in itertools.product(range(3), repeat=2):
            fdot += -G[i] * _eps(i, j, 2) * fl[j] * s["xi"]
            fdot += cp * (w2 * int(i == j) - w[i] * w[j]) * fl[j] * G[i]
        assert vanishes(got - fdot), system.state_names[m]


def test_asymmetric_heavy_top_with_I2():
    """With I2 given, the Euler terms become L×ω with ω = (L1/I1, L2/I2, L3/I3)."""
    system = rs.get("heavy_top", entropy="linear", I2=1.5)
    assert system.parameter_names == ["I1", "I3", "xi", "lam", "I2"]
    z = system.coords
    p = dict(zip(system.parameter_names, system.parameter_symbols, strict=True))
    L, G = sympy.Matrix(z[:3]), sympy.Matrix(z[3:])
    w = sympy.Matrix([L[0] / p["I1"], L[1] / p["I2"], L[2] / p["I3"]])
    want = list(L.cross(w) + G.cross(sympy.Matrix([0, 0, p["xi"]]))
                + p["lam"] * (w.dot(w) * G - w.dot(G) * w)) + list(G.cross(w))
    for got, exp in zip(system.equations, want, strict=True):
        assert vanishes(got - exp)


# -- the curvature bracket, recomputed independently -----------------------------------------
def hand_bracket_matrix(J: sympy.Matrix, coords, hamiltonian) -> sympy.Matrix:
    """M^{ik} = R^{ijkl} H_j H_l for a linear J = c^{ij}_k z^k and the Euclidean metric.

    Γ^{ij}_k = ½(c^{ij}_k − c^{jk}_i + c^{ki}_j); R^{ijk}_l = Γ^{jk}_aΓ^{ia}_l − Γ^{ik}_aΓ^{ja}_l
    − c^{ij}_aΓ^{ak}_l; R^{ijkl} = R^{ijl}_k (DESIGN.md's sign, which makes so(3) give +¼).
    The entries of c, Γ, R are small dyadic rationals, so float arithmetic is exact here.
    """
    n = len(coords)
    c = np.array([[[float(sympy.diff(J[i, j], coords[k])) for k in range(n)]
                   for j in range(n)] for i in range(n)])
    g = 0.5 * (c - np.einsum("jki->ijk", c) + np.einsum("kij->ijk", c))
    r_end = (np.einsum("jka,ial->ijkl", g, g) - np.einsum("ika,jal->ijkl", g, g)
             - np.einsum("ija,akl->ijkl", c, g))
    r4 = np.einsum("ijlk->ijkl", r_end)
    dh = [sympy.diff(hamiltonian, z) for z in coords]
    rat = np.vectorize(lambda v: sympy.Rational(v))(r4)
    return sympy.Matrix(n, n, lambda i, k: sum(
        (rat[i, j, k, l] * dh[j] * dh[l] for j in range(n) for l in range(n)
         if r4[i, j, k, l] != 0), sympy.Integer(0)))


def paper_heavy_top_poisson(coords) -> sympy.Matrix:
    """J^{ij} = {z^i, z^j} from the paper's bracket
    {F,G} = −ε_ijk L^i F_{L^j} G_{L^k} − ε_ijk Γ^i (F_{L^j} G_{Γ^k} − G_{L^j} F_{Γ^k})."""
    L, G = coords[:3], coords[3:]

    def bracket(f, g):
        out = sympy.Integer(0)
        for i, j, k in itertools.product(range(3), repeat=3):
            e = _eps(i, j, k)
            if e:
                out += -e * L[i] * sympy.diff(f, L[j]) * sympy.diff(g, L[k])
                out += -e * G[i] * (sympy.diff(f, L[j]) * sympy.diff(g, G[k])
                                    - sympy.diff(g, L[j]) * sympy.diff(f, G[k]))
        return sympy.expand(out)

    return sympy.Matrix(6, 6, lambda i, j: bracket(coords[i], coords[j]))


def so4_poisson(coords) -> sympy.Matrix:
    """Lie–Poisson tensor of so(4) in the basis E_ab = e_a e_b^T − e_b e_a^T (a<b) from matrix
    commutators, J^{ij} = −C^{ij}_k M^k (the sign does not matter for the curvature)."""
    pairs = [(a, b) for a in range(4) for b in range(a + 1, 4)]

    def e(a, b):
        m = sympy.zeros(4, 4)
        m[a, b], m[b, a] = 1, -1
        return m

    basis = [e(a, b) for a, b in pairs]
    J = sympy.zeros(6, 6)
    for i, j in itertools.product(range(6), repeat=2):
        comm = basis[i] * basis[j] - basis[j] * basis[i]
        # coordinates of comm in the basis: entry (a, b) with a<b
        J[i, j] = -sum(comm[a, b] * coords[k] for k, (a, b) in enumerate(pairs))
    return J


def test_hand_bracket_reproduces_the_papers_so3_curvature():
    """Sanity of the helper itself: so(3) gives the paper's ¼(|ω|²δ − ωω)."""
    L = sympy.symbols("a b c", real=True)
    J = sympy.Matrix(3, 3, lambda i, j: -sum(_eps(i, j, k) * L[k] for k in range(3)))
    h = sum(x**2 for x in L) / 2  # ω = L
    m = hand_bracket_matrix(J, L, h)
    w = sympy.Matrix(L)
    assert sympy.expand(m - (w.dot(w) * sympy.eye(3) - w * w.T) / 4) == sympy.zeros(3, 3)


def test_rigid_body_bracket_is_matterasi_morrison(systems):
    system = systems["rigid_body"]
    z = system.coords
    p = dict(zip(system.parameter_names, system.parameter_symbols, strict=True))
    w = sympy.Matrix([z[0] / p["I1"], z[1] / p["I2"], z[2] / p["I3"]])
    mm = w.dot(w) * sympy.eye(3) - w * w.T
    assert vanishes(system.bracket.matrix() - mm / 4)
    assert vanishes(system.dissipation_matrix - mm)


def test_heavy_top_poisson_tensor_is_the_papers_bracket(heavy):
    system = heavy["linear"]
    assert sympy.expand(system.poisson.matrix() - paper_heavy_top_poisson(system.coords)) \
        == sympy.zeros(6, 6)


def test_heavy_top_bracket_lives_on_the_L_block(heavy):
    """Independently recomputed curvature bracket: ¼(|ω|²δ − ωω) on L, zero elsewhere."""
    system = heavy["linear"]
    z = system.coords
    p = dict(zip(system.parameter_names, system.parameter_symbols, strict=True))
    m_hand = hand_bracket_matrix(paper_heavy_top_poisson(z), z, system.hamiltonian)
    w = sympy.Matrix([z[0] / p["I1"], z[1] / p["I1"], z[2] / p["I3"]])
    want = sympy.zeros(6, 6)
    want[:3, :3] = (w.dot(w) * sympy.eye(3) - w * w.T) / 4
    assert vanishes(m_hand - want)
    assert vanishes(system.bracket.matrix() - want)
    assert vanishes(system.dissipation_matrix - 4 * want)


def test_so4_bracket_matches_independent_computation(systems):
    system = systems["so4_top"]
    z = system.coords
    J = so4_poisson(z)
    # the library's so(4) is the same algebra up to the overall sign of J
    lib = system.poisson.matrix()
    assert sympy.expand(lib - J) == sympy.zeros(6, 6) or sympy.expand(lib + J) == sympy.zeros(6, 6)
    m_hand = hand_bracket_matrix(J, z, system.hamiltonian)
    rng = np.random.default_rng(4)
    for _ in range(3):
        syms = (*z, *system.parameter_symbols)
        subs = {s: sympy.Rational(int(v), 7)
                for s, v in zip(syms, rng.integers(1, 30, len(syms)), strict=True)}
        diff = (4 * m_hand - system.dissipation_matrix).subs(subs)
        assert vanishes(diff)


# -- invariants -----------------------------------------------------------------------------
EXPECTED_INVARIANTS = {  # (conserved, driven)
    "heavy_top": ({"H", "Gamma^2"}, {"Gamma.L"}),
    "rigid_body": ({"H"}, {"L^2"}),
    "kirchhoff": ({"H", "P^2"}, {"P.L"}),
}


@pytest.mark.parametrize("entropy", ENTROPIES)
def test_heavy_top_conserved_and_driven(heavy, entropy):
    system = heavy[entropy]
    assert set(system.conserved) == {"H", "Gamma^2"}
    assert set(system.driven) == {"Gamma.L"}


@pytest.mark.parametrize("name", ["rigid_body", "kirchhoff"])
def test_conserved_and_driven_sets(systems, name):
    conserved, driven = EXPECTED_INVARIANTS[name]
    assert set(systems[name].conserved) == conserved
    assert set(systems[name].driven) == driven


def _random_rational_subs(system, rng, positive_params=True):
    syms = (*system.coords, *system.parameter_symbols)
    vals = list(rng.integers(-20, 21, len(system.coords))) + \
        list(rng.integers(1, 20, len(system.parameter_symbols)))
    return {s: sympy.Rational(int(v), 3) for s, v in zip(syms, vals, strict=True)}


def _poisson_matrix(system):
    """J built independently where we can, else the library's (checked above)."""
    if system.name == "heavy_top":
        return paper_heavy_top_poisson(system.coords)
    if system.name == "so4_top":
        return so4_poisson(system.coords)
    return system.poisson.matrix()


@pytest.mark.parametrize("name", SYSTEMS)
def test_casimir_classification_by_independent_bracket(systems, name):
    """(C, S) = ∇C·(s M)∇S with the hand-made M: zero for the conserved, not for the driven.

    The Casimirs are also checked to be Casimirs of J, and H and the conserved Casimirs
    to be exact first integrals of the library's equations.
    """
    system = systems[name]
    z = system.coords
    J = _poisson_matrix(system)
    m_hand = 4 * hand_bracket_matrix(J, z, system.hamiltonian)
    ds = sympy.Matrix([sympy.diff(system.entropy, x) for x in z])
    rng = np.random.default_rng(11)
    points = [_random_rational_subs(system, rng) for _ in range(3)]
    for cname, c in system.casimirs.items():
        dc = sympy.Matrix([sympy.diff(c, x) for x in z])
        assert sympy.expand(J * dc) == sympy.zeros(len(z), 1), f"{cname} is not a Casimir"
        rate = (dc.T * m_hand * ds)[0, 0]
        values = [rate.subs(pt) for pt in points]
        if cname in system.conserved:
            assert sympy.expand(rate) == 0, f"(C, S) != 0 for conserved {cname}"
        else:
            assert cname in system.driven
            assert any(v != 0 for v in values), f"(C, S) == 0 for driven {cname}"
    for cname, c in system.conserved.items():
        rate = sum(sympy.diff(c, x) * f for x, f in zip(z, system.equations, strict=True))
        assert vanishes(rate), f"{cname} is not a first integral"


def test_so4_pfaffian_is_driven(systems):
    """Hand computation of (Pf, S) for S = λ|M|²/2 at an exact point: nonzero, so the
    Pfaffian is not conserved (and neither is |M|²); rpgeom must agree."""
    system = systems["so4_top"]
    z = system.coords
    m12, m13, m14, m23, m24, m34 = z
    pf = m12 * m34 - m13 * m24 + m14 * m23
    lam = system.parameter_symbols[-1]
    s = lam * sum(x**2 for x in z) / 2
    m_hand = 4 * hand_bracket_matrix(so4_poisson(z), z, system.hamiltonian)
    dpf = sympy.Matrix([sympy.diff(pf, x) for x in z])
    ds = sympy.Matrix([sympy.diff(s, x) for x in z])
    rate = sympy.expand((dpf.T * m_hand * ds)[0, 0])
    pt = {**dict(zip(z, [1, 2, -1, 3, 1, 2], strict=True)),
          **dict(zip(system.parameter_symbols, [1, 2, 3, 4, 5, 6, 1], strict=True))}
    assert rate.subs(pt) != 0
    assert "Pf" in system.driven and "Pf" not in system.conserved
    assert set(system.conserved) == {"H"}
    assert set(system.driven) == {"M^2", "Pf"}


# -- entropy production ---------------------------------------------------------------------
@pytest.mark.parametrize("entropy", ENTROPIES)
def test_heavy_top_entropy_production_by_hand(heavy, entropy):
    """Ṡ = ∇S·(4·¼(|ω|²δ − ωω))∇S = C'(x)²(|ω|²|Γ|² − (ω·Γ)²) ≥ 0 (the paper's C'²Γ²ω²sin²θ)."""
    system = heavy[entropy]
    s = _heavy_symbols(system)
    L = sympy.Matrix([s["L1"], s["L2"], s["L3"]])
    G = sympy.Matrix([s["G1"], s["G2"], s["G3"]])
    w = sympy.Matrix([L[0] / s["I1"], L[1] / s["I1"], L[2] / s["I3"]])
    cp = CPRIME[entropy](s["lam"])(G.dot(L))
    want = cp**2 * (w.dot(w) * G.dot(G) - w.dot(G) ** 2)
    assert vanishes(system.entropy_production - want)
    # Lagrange's identity: |ω|²|Γ|² − (ω·Γ)² = |ω × Γ|², a sum of squares
    assert sympy.expand(w.dot(w) * G.dot(G) - w.dot(G) ** 2 - w.cross(G).dot(w.cross(G))) == 0


@pytest.mark.parametrize("name", SYSTEMS)
def test_entropy_production_nonnegative_at_random_states(systems, name):
    system = systems[name]
    args = (*system.coords, *system.parameter_symbols)
    sdot = sympy.lambdify(args, system.entropy_production, "numpy")
    grad_s = sympy.lambdify(args, [sympy.diff(system.entropy, x) for x in system.coords], "numpy")
    rng = np.random.default_rng(7)
    for _ in range(200):
        zr = rng.normal(0, 2, system.dim)
        pr = rng.uniform(0.3, 3, len(system.parameter_names))
        if "lam" in system.parameter_names:  # the dissipation strength, either sign
            pr[system.parameter_names.index("lam")] *= rng.choice([-1, 1])
        val = float(sdot(*zr, *pr))
        assert val >= -1e-12 * (1 + abs(val))
        # second method: Ṡ = ∇S · (dissipative part of the CasADi field)
        dz = np.asarray(system.dissipative_field_function(zr, pr)).reshape(-1)
        alt = float(np.dot(np.asarray(grad_s(*zr, *pr), float), dz))
        assert alt == pytest.approx(val, rel=1e-9, abs=1e-12)


# -- numerics agree with the exact equations ----------------------------------------------
def _random_point(system, rng):
    z = rng.normal(0, 1.5, system.dim)
    if system.name == "heavy_top" and system.state_constraints:
        # keep Γ·L away from 0 for the log entropy
        if np.dot(z[:3], z[3:]) < 0.3:
            z[3:] = z[:3] + rng.normal(0, 0.1, 3)
    p = rng.uniform(0.5, 3.0, len(system.parameter_names))
    return z, p


@pytest.mark.parametrize("name", [*(f"heavy_top-{e}" for e in ENTROPIES), *OTHER_SYSTEMS])
def test_casadi_rhs_and_jac_match_sympy(heavy, systems, name):
    system = heavy[name.split("-")[1]] if name.startswith("heavy_top") else systems[name]
    args = (*system.coords, *system.parameter_symbols)
    f = sympy.lambdify(args, system.equations, "numpy")
    jac_exact = sympy.lambdify(args, sympy.Matrix(system.equations).jacobian(system.coords),
                               "numpy")
    rng = np.random.default_rng(3)
    for _ in range(25):
        z, p = _random_point(system, rng)
        want = np.asarray(f(*z, *p), float)
        got = np.asarray(system.rhs(z, p)).reshape(-1)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        parts = np.asarray(system.hamiltonian_field_function(z, p)).reshape(-1) + \
            np.asarray(system.dissipative_field_function(z, p)).reshape(-1)
        np.testing.assert_allclose(parts, got, rtol=1e-12, atol=1e-13 * np.abs(got).max())
        jac = np.asarray(system.jac(z, p))
        np.testing.assert_allclose(jac, np.asarray(jac_exact(*z, *p), float), rtol=1e-11,
                                   atol=1e-12 * np.abs(jac).max())
        # central finite differences, error O(h²)
        h = 1e-6
        fd = np.column_stack([
            (np.asarray(system.rhs(z + h * e, p)).reshape(-1)
             - np.asarray(system.rhs(z - h * e, p)).reshape(-1)) / (2 * h)
            for e in np.eye(system.dim)])
        np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-7 * max(1, np.abs(jac).max()))


def test_invariants_function_matches_the_expressions(heavy):
    system = heavy["log"]
    rng = np.random.default_rng(5)
    z, p = _random_point(system, rng)
    vals = system.invariants(z, p)
    L, G = z[:3], z[3:]
    i1, i3, xi, lam = p
    h = (L[0] ** 2 / i1 + L[1] ** 2 / i1 + L[2] ** 2 / i3) / 2 + xi * G[2]
    x = float(np.dot(G, L))
    want = {"H": h, "S": lam * math.log(x), "Gamma^2": float(np.dot(G, G)), "Gamma.L": x}
    assert system.invariant_names == ["H", "S", "Gamma^2", "Gamma.L"]
    for n, v in zip(system.invariant_names, vals, strict=True):
        assert float(v) == pytest.approx(want[n], rel=1e-13)


@pytest.mark.parametrize("name", SYSTEMS)
def test_latex_is_an_align_with_one_line_per_state(systems, name):
    system = systems[name]
    tex = system.latex()
    assert tex.startswith("\\begin{align}") and tex.rstrip().endswith("\\end{align}")
    body = tex.strip()[len("\\begin{align}"):-len("\\end{align}")].strip()
    lines = [ln for ln in body.split("\\\\") if ln.strip()]
    assert len(lines) == system.dim
    for z, line in zip(system.coords, lines, strict=True):
        assert line.strip().startswith(f"\\dot{{{sympy.latex(z)}}}")
        assert line.count("&=") == 1


# -- bad input ---------------------------------------------------------------------------
def test_wrong_state_length(heavy):
    with pytest.raises(ValueError, match=r"6 entries.*got 3"):
        heavy["linear"].simulate([1.0, 2.0, 3.0], 1.0)
    with pytest.raises(ValueError, match=r"6 entries.*got 7"):
        heavy["linear"].vector_field([1.0] * 7)
    with pytest.raises(ValueError, match=r"3 entries.*got 6"):
        rs.get("rigid_body").relax([1.0] * 6)


def test_unknown_parameter_name(heavy):
    with pytest.raises(KeyError, match="no parameter 'foo'"):
        heavy["linear"].with_parameters(foo=1.0)
    with pytest.raises(TypeError, match="foo"):
        rs.get("heavy_top", foo=1.0)


def test_nan_in_initial_state(heavy):
    z0 = [1.0, 0.0, float("nan"), 1.0, 0.0, 2.8]
    with pytest.raises(ValueError, match="L3 is not finite"):
        heavy["linear"].simulate(z0, 1.0)
    with pytest.raises(ValueError, match="L3 is not finite"):
        heavy["linear"].relax(z0)
    with pytest.raises(ValueError, match="Gamma1 is not finite"):
        heavy["linear"].linearize([0, 0, 1, float("inf"), 0, 1])


@pytest.mark.parametrize("name,param", [("heavy_top", "I1"), ("heavy_top", "I3"),
                                        ("rigid_body", "I2"), ("kirchhoff", "m1"),
                                        ("so4_top", "I23")])
def test_negative_moment_of_inertia(name, param):
    with pytest.raises(ValueError, match=rf"{param} > 0"):
        rs.get(name, **{param: -1.0})


def test_negative_inertia_via_with_parameters(heavy):
    with pytest.raises(ValueError, match="I1 > 0"):
        heavy["linear"].with_parameters(I1=-2.0)


def test_nonfinite_parameter():
    with pytest.raises(ValueError, match="lam = nan is not a finite number"):
        rs.get("heavy_top", lam=float("nan"))


@pytest.mark.parametrize("z0", [[1, 0, -1, 0, 0, 1], [1, 0, 0, 0, 1, 0]])
def test_log_entropy_outside_domain(heavy, z0):
    """Γ·L = -1 and Γ·L = 0 are both outside the domain of λ log(Γ·L)."""
    with pytest.raises(ValueError, match=r"Gamma\.L > 0"):
        heavy["log"].simulate(z0, 1.0)
    with pytest.raises(ValueError, match=r"Gamma\.L > 0"):
        heavy["log"].vector_field(z0)


def test_unknown_entropy_kind():
    with pytest.raises(ValueError, match="unknown entropy 'cubic'.*linear, log, quadratic"):
        rs.get("heavy_top", entropy="cubic")


def test_unknown_system_name():
    with pytest.raises(KeyError, match="unknown system 'heavy_tops'.*did you mean 'heavy_top'"):
        rs.get("heavy_tops")


def test_undeclared_symbol_in_user_system():
    poisson = LiePoisson(algebras.get("so3"))
    l1, l2, l3 = poisson.coords
    with pytest.raises(ValueError, match="undeclared symbol.*k"):
        MetriplecticSystem(name="bad", poisson=poisson, metric=EuclideanMetric(3),
                           hamiltonian=sympy.Symbol("k") * l1**2, entropy=None)
