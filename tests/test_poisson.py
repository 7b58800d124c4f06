"""Poisson structures: Lie–Poisson tensors, brackets, anchors, Jacobi, Casimirs.

Expected values: the paper's rigid-body and heavy-top brackets (compared for
generic functions F, G), L̇ = L × ω, hand-derived Jacobiators, and Casimirs known
from the literature (|L|², |Γ|², Γ·L, the Killing-inverse quadratic of sl2, the
two quadratic Casimirs of so(4)).
"""

from __future__ import annotations

import itertools

import pytest
import sympy
from helpers import algebra, algebra_params, eps, polynomial_span_equal

from rpgeom import LiePoisson, PoissonTensor
from rpgeom.algebras import get
from rpgeom.testing import assert_poisson


def _generic(name, coords):
    return sympy.Function(name)(*coords)


# -- Lie–Poisson tensors and brackets -----------------------------------------------------------
def test_so3_lie_poisson_tensor():
    """{L^i, L^j} = −ε^{ijk} L^k (rigid-body convention, sign = −1)."""
    lp = LiePoisson(get("so3"))
    l = lp.coords
    expected = sympy.Matrix(3, 3, lambda i, j: -sum(eps(i, j, k) * l[k] for k in range(3)))
    assert lp.matrix() == expected
    for i, j in itertools.product(range(3), repeat=2):
        assert lp.bracket(l[i], l[j]) == expected[i, j]
    assert [str(z) for z in l] == ["L1", "L2", "L3"]


def test_sign_plus_one_flips_the_tensor():
    a = get("heavy_top")
    assert LiePoisson(a, sign=1).matrix() == -LiePoisson(a).matrix()
    assert LiePoisson(a, sign=1).coefficients() == {k: v for k, v in a.constants.items()}
    with pytest.raises(ValueError, match="sign"):
        LiePoisson(a, sign=2)


def test_custom_coordinate_names():
    lp = LiePoisson(get("so3"), coord_names=("x", "y", "z"))
    assert [str(c) for c in lp.coords] == ["x", "y", "z"]
    with pytest.raises(ValueError, match="coordinate names"):
        LiePoisson(get("so3"), coord_names=("x", "y"))


def test_rigid_body_bracket_generic_functions():
    lp = LiePoisson(get("so3"))
    l = lp.coords
    f, g = _generic("F", l), _generic("G", l)
    df = [sympy.diff(f, x) for x in l]
    dg = [sympy.diff(g, x) for x in l]
    paper = -sum(
        eps(i, j, k) * l[i] * df[j] * dg[k] for i, j, k in itertools.product(range(3), repeat=3)
    )
    assert sympy.expand(lp.bracket(f, g) - paper) == 0


def test_heavy_top_bracket_is_the_papers():
    """{F,G} = −ε_ijk L^i F_{L^j} G_{L^k} − ε_ijk Γ^i (F_{L^j} G_{Γ^k} − G_{L^j} F_{Γ^k})."""
    lp = LiePoisson(get("heavy_top"))
    z = lp.coords
    big_l, gam = z[:3], z[3:]
    f, g = _generic("F", z), _generic("G", z)
    fl = [sympy.diff(f, x) for x in big_l]
    gl = [sympy.diff(g, x) for x in big_l]
    fg = [sympy.diff(f, x) for x in gam]
    gg = [sympy.diff(g, x) for x in gam]
    paper = sympy.Integer(0)
    for i, j, k in itertools.product(range(3), repeat=3):
        e = eps(i, j, k)
        if e:
            paper += -e * big_l[i] * fl[j] * gl[k] - e * gam[i] * (fl[j] * gg[k] - gl[j] * fg[k])
    assert sympy.expand(lp.bracket(f, g) - paper) == 0


def test_heavy_top_bracket_random_polynomials():
    """Same comparison with explicit polynomials (no undefined functions)."""
    lp = LiePoisson(get("heavy_top"))
    z = lp.coords
    f = z[0] ** 2 * z[4] - 3 * z[1] * z[5] + z[2] * z[3] ** 2
    g = z[1] * z[2] * z[3] + 2 * z[0] * z[5] ** 2 - z[4]
    big_l, gam = z[:3], z[3:]
    paper = sympy.Integer(0)
    for i, j, k in itertools.product(range(3), repeat=3):
        e = eps(i, j, k)
        if e:
            paper += -e * big_l[i] * sympy.diff(f, big_l[j]) * sympy.diff(g, big_l[k]) - e * gam[
                i
            ] * (
                sympy.diff(f, big_l[j]) * sympy.diff(g, gam[k])
                - sympy.diff(g, big_l[j]) * sympy.diff(f, gam[k])
            )
    assert sympy.expand(lp.bracket(f, g) - paper) == 0


def test_rigid_body_equations_are_l_cross_omega():
    lp = LiePoisson(get("so3"))
    l = sympy.Matrix(lp.coords)
    inertia = sympy.symbols("I1:4", positive=True)
    h = sum(l[i] ** 2 / inertia[i] for i in range(3)) / 2
    omega = sympy.Matrix([l[i] / inertia[i] for i in range(3)])
    expected = l.cross(omega)
    assert [
        sympy.simplify(a - b) for a, b in zip(lp.hamiltonian_vector_field(h), expected, strict=True)
    ] == [0] * 3


def test_heavy_top_equations():
    """L̇ = L × ω + ξ Γ × e3, Γ̇ = Γ × ω (the paper's six ODEs without dissipation)."""
    lp = LiePoisson(get("heavy_top"))
    z = lp.coords
    i1, i3, xi = sympy.symbols("I1 I3 xi", positive=True)
    h = (z[0] ** 2 / i1 + z[1] ** 2 / i1 + z[2] ** 2 / i3) / 2 + xi * z[5]
    big_l, gam = sympy.Matrix(z[:3]), sympy.Matrix(z[3:])
    omega = sympy.Matrix([z[0] / i1, z[1] / i1, z[2] / i3])
    expected = list(big_l.cross(omega) + xi * gam.cross(sympy.Matrix([0, 0, 1]))) + list(
        gam.cross(omega)
    )
    got = lp.hamiltonian_vector_field(h)
    assert [sympy.simplify(a - b) for a, b in zip(got, expected, strict=True)] == [0] * 6
    # the paper's first equation written out
    l1dot = -z[1] * z[2] * (1 / i1 - 1 / i3) + xi * z[4]
    assert sympy.simplify(got[0] - l1dot) == 0


def test_anchor_convention():
    """⟨β, J♯α⟩ = J(α, β) = α_i J^{ij} β_j, and J♯(dH) = −X_H."""
    lp = LiePoisson(get("heavy_top"))
    n = lp.dim
    jm = lp.matrix()
    alpha = sympy.symbols("a0:6")
    beta = sympy.symbols("b0:6")
    sharp = lp.anchor(alpha)
    pairing = sum(beta[b] * sharp[b] for b in range(n))
    j_ab = sum(alpha[i] * jm[i, j] * beta[j] for i in range(n) for j in range(n))
    assert sympy.expand(pairing - j_ab) == 0
    z = lp.coords
    h = z[0] ** 2 + z[1] * z[5] + z[3] ** 3
    dh = lp.gradient(h)
    assert [
        sympy.expand(a + b)
        for a, b in zip(lp.anchor(dh), lp.hamiltonian_vector_field(h), strict=True)
    ] == [0] * n
    with pytest.raises(ValueError, match="components"):
        lp.anchor([1, 2])


def test_bracket_is_antisymmetric_and_leibniz():
    lp = LiePoisson(get("sl2"))
    z = lp.coords
    f, g, k = z[0] * z[1], z[2] ** 2 + z[0], z[1] - z[2] * z[0]
    assert sympy.expand(lp.bracket(f, g) + lp.bracket(g, f)) == 0
    assert sympy.expand(lp.bracket(f, g * k) - lp.bracket(f, g) * k - g * lp.bracket(f, k)) == 0


# -- Jacobi ------------------------------------------------------------------------------------
@pytest.mark.parametrize("k", algebra_params())
def test_lie_poisson_is_poisson_for_every_algebra(k):
    lp = LiePoisson(algebra(k))
    assert lp.check_jacobi().holds
    assert_poisson(lp)
    # second method: the generic symbolic Jacobiator of the tensor (PoissonTensor path)
    assert PoissonTensor(lp.matrix(), lp.coords).check_jacobi().holds


x, y, z = sympy.symbols("x y z", real=True)


def _eps_tensor(v):
    """J^{ij} = ε^{ijk} v_k."""
    return sympy.Matrix(3, 3, lambda i, j: sum(eps(i, j, k) * v[k] for k in range(3)))


def _hand_jacobiator(jm, coords):
    """Jac^{ijk} = J^{il}∂_l J^{jk} + cyclic, by a direct loop."""
    n = len(coords)
    out = {}
    for i, j, k in itertools.combinations(range(n), 3):
        r = sum(
            jm[a, l] * sympy.diff(jm[b, c], coords[l])
            for a, b, c in ((i, j, k), (j, k, i), (k, i, j))
            for l in range(n)
        )
        r = sympy.simplify(r)
        if r != 0:
            out[(i, j, k)] = r
    return out


@pytest.mark.parametrize("c", [x**2 + y**2 * z, x * y * z + z**3 - x, sympy.exp(x) * y + z**2])
def test_gradient_poisson_tensor_is_poisson(c):
    """J^{ij} = ε^{ijk} ∂_k C is Poisson for every C (Jac ∝ ∇C · curl ∇C = 0), C is a Casimir."""
    p = PoissonTensor(_eps_tensor([sympy.diff(c, v) for v in (x, y, z)]), (x, y, z))
    assert p.check_jacobi().holds
    assert _hand_jacobiator(p.matrix(), (x, y, z)) == {}
    assert p.is_casimir(c)
    assert sympy.expand(p.bracket(x, y) - sympy.diff(c, z)) == 0
    assert not p.is_casimir(x)


def test_almost_poisson_nonconstant_jacobiator():
    """v = (−y, x, z): Jac^{012} = −v·curl v = −2z (hand loop agrees)."""
    p = PoissonTensor(_eps_tensor([-y, x, z]), (x, y, z))
    assert _hand_jacobiator(p.matrix(), (x, y, z)) == {(0, 1, 2): -2 * z}
    res = p.check_jacobi()
    assert not res.holds
    assert res.residuals == {(0, 1, 2): -2 * z}
    with pytest.raises(AssertionError, match=r"Jacobi identity: fails at index \(0, 1, 2\).*-2\*z"):
        assert_poisson(p)


def test_almost_poisson_constant_jacobiator():
    """v = (−y, x, 1): Jac^{012} = −2, a nonzero constant."""
    p = PoissonTensor(_eps_tensor([-y, x, 1]), (x, y, z))
    assert p.check_jacobi().residuals == {(0, 1, 2): -2}
    assert _hand_jacobiator(p.matrix(), (x, y, z)) == {(0, 1, 2): -2}


def test_poisson_tensor_errors():
    with pytest.raises(ValueError, match="square"):
        PoissonTensor(sympy.zeros(2, 3), (x, y))
    with pytest.raises(ValueError, match="coordinates"):
        PoissonTensor(sympy.zeros(3, 3), (x, y))
    with pytest.raises(ValueError, match=r"not antisymmetric at \(0, 1\)"):
        PoissonTensor(sympy.Matrix([[0, x], [x, 0]]), (x, y))
    with pytest.raises(TypeError, match="Symbols"):
        PoissonTensor(sympy.zeros(2, 2), ("x", "y"))


# -- Casimirs ----------------------------------------------------------------------------------
def test_casimirs_so3():
    lp = LiePoisson(get("so3"))
    l = lp.coords
    assert polynomial_span_equal(lp.casimirs(2), [l[0] ** 2 + l[1] ** 2 + l[2] ** 2], l)
    assert lp.casimirs(1) == []


def test_casimirs_heavy_top():
    lp = LiePoisson(get("heavy_top"))
    z = lp.coords
    gg = z[3] ** 2 + z[4] ** 2 + z[5] ** 2
    gl = z[0] * z[3] + z[1] * z[4] + z[2] * z[5]
    assert polynomial_span_equal(lp.casimirs(2), [gg, gl], z)
    assert lp.is_casimir(gg) and lp.is_casimir(gl)
    assert not lp.is_casimir(
        z[0] ** 2 + z[1] ** 2 + z[2] ** 2
    )  # |L|² is not, unlike the rigid body


def test_casimirs_sl2_is_killing_inverse_quadratic():
    """For semisimple g the quadratic Casimir is K^{-1}_{ij} z^i z^j (here ∝ H² + 4EF)."""
    alg = get("sl2")
    lp = LiePoisson(alg)
    zz = sympy.Matrix(lp.coords)
    cas = sympy.expand((zz.T * alg.killing_form().inv() * zz)[0])
    assert polynomial_span_equal(lp.casimirs(2), [cas], lp.coords)
    h, e, f = lp.coords
    assert polynomial_span_equal([cas], [h**2 + 4 * e * f], lp.coords)


def test_casimirs_heisenberg():
    lp = LiePoisson(get("heisenberg"))
    zc = lp.coords[2]
    assert polynomial_span_equal(lp.casimirs(1), [zc], lp.coords)
    assert polynomial_span_equal(lp.casimirs(2), [zc, zc**2], lp.coords)


def test_casimirs_so4_trace_and_pfaffian():
    lp = LiePoisson(get("so", n=4))
    m12, m13, m14, m23, m24, m34 = lp.coords
    trace = m12**2 + m13**2 + m14**2 + m23**2 + m24**2 + m34**2
    pfaffian = m12 * m34 - m13 * m24 + m14 * m23
    assert polynomial_span_equal(lp.casimirs(2), [trace, pfaffian], lp.coords)


def test_casimirs_e2():
    lp = LiePoisson(get("e2"))
    _, p1, p2 = lp.coords
    assert polynomial_span_equal(lp.casimirs(2), [p1**2 + p2**2], lp.coords)


@pytest.mark.parametrize("k", algebra_params(max_dim=6))
def test_returned_casimirs_commute_with_everything(k):
    lp = LiePoisson(algebra(k))
    for c in lp.casimirs(2):
        assert lp.is_casimir(c)
        assert all(sympy.expand(lp.bracket(zi, c)) == 0 for zi in lp.coords)


def test_lie_poisson_jacobiator_sign_matches_general_formula():
    """LiePoisson's sparse Jacobiator equals the general PoissonTensor formula (sign included).

    A valid LieAlgebra always has zero Jacobiator, so compare on an invalid table by
    bypassing validation: the sparse formula is fed the raw constants.
    """
    from rpgeom.algebras.lie_algebra import LieAlgebra

    alg = object.__new__(LieAlgebra)
    table = {(0, 1, 2): 1, (1, 0, 2): -1, (1, 2, 0): 1, (2, 1, 0): -1, (0, 2, 0): 1,
             (2, 0, 0): -1, (0, 2, 1): 5, (2, 0, 1): -5}
    object.__setattr__(alg, "constants", {k: sympy.Integer(v) for k, v in table.items()})
    object.__setattr__(alg, "basis", ("a", "b", "c"))
    object.__setattr__(alg, "dim", 3)
    object.__setattr__(alg, "name", "invalid")
    for sign in (-1, 1):
        lp = LiePoisson(alg, sign=sign)
        general = PoissonTensor(lp.matrix(), lp.coords).jacobiator()
        sparse = lp.jacobiator()
        assert general  # the table violates Jacobi
        assert {k: sympy.expand(v) for k, v in sparse.items()} == \
            {k: sympy.expand(v) for k, v in general.items()}
