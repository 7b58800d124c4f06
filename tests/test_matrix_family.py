"""Matrix Lie-algebra families: exact bases, structure constants, coordinates, errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy

from rpgeom.algebras import entries, get, matrix_family, parse_spec
from rpgeom.algebras.lie_algebra import LieAlgebra, LieAlgebraError
from rpgeom.algebras.matrix_family import MatrixRepresentation, representation
from rpgeom.core.limits import scoped_limits

SMALL = ([("so", n) for n in range(3, 7)] + [("su", n) for n in range(2, 6)]
         + [("sl", n) for n in range(2, 5)] + [("sp", n) for n in range(1, 4)]
         + [("u", n) for n in range(1, 5)])


def _dim(family: str, n: int) -> int:
    return {"so": n * (n - 1) // 2, "su": n * n - 1, "sl": n * n - 1, "sp": n * (2 * n + 1),
            "u": n * n}[family]


def _dense_constants(rep: MatrixRepresentation) -> dict[tuple[int, int, int], tuple[int, int]]:
    sc = rep.structure_constants()
    return {(int(i), int(j), int(k)): (int(p), int(q))
            for i, j, k, p, q in zip(*sc, strict=True)}


def _basis(rep: MatrixRepresentation) -> np.ndarray:
    return np.array([rep.basis_matrix(k) for k in range(rep.dim)])


@pytest.mark.parametrize(("family", "n"), SMALL)
def test_dimension_membership_and_gram(family: str, n: int) -> None:
    rep = representation(family, n)
    assert rep.dim == _dim(family, n) == len(rep.basis_names) == rep.gram.shape[0]
    assert rep.n == (2 * n if family == "sp" else n)
    assert rep.dtype is (np.complex128 if family in ("su", "u") else np.float64)
    e = _basis(rep)
    assert e.dtype == rep.dtype
    assert rep.membership_residual(e) == 0.0
    assert all(rep.membership_residual(x) == 0.0 for x in e)
    # Gaussian-integer entries, Frobenius-orthogonal, stated Gram.
    assert np.array_equal(e.real, np.round(e.real)) and np.array_equal(e.imag, np.round(e.imag))
    gram = rep.inner(e[:, None], e[None, :])
    assert np.array_equal(gram, np.diag(rep.gram))
    assert rep.gram.dtype == np.int64 and np.all(rep.gram > 0)


@pytest.mark.parametrize(("family", "n"), SMALL)
def test_structure_constants_match_matrix_bracket(family: str, n: int) -> None:
    rep = representation(family, n)
    sc = rep.structure_constants()
    assert all(x.dtype == np.int64 for x in sc)
    assert np.all(sc.denominator > 0) and np.all(np.gcd(sc.numerator, sc.denominator) == 1)
    assert np.all(sc.numerator != 0)
    keys = list(zip(sc.i.tolist(), sc.j.tolist(), sc.k.tolist(), strict=True))
    assert keys == sorted(set(keys))
    table = _dense_constants(rep)
    for (i, j, k), (p, q) in table.items():  # antisymmetry, exactly
        assert table[(j, i, k)] == (-p, q)
    # Denominators divide the Gram entry, so gram_k * C is an exact integer array.
    c = np.zeros((rep.dim,) * 3, dtype=np.int64)
    c[sc.i, sc.j, sc.k] = sc.numerator * (rep.gram[sc.k] // sc.denominator)
    e = _basis(rep)
    gram_scaled = e / rep.gram[:, None, None]  # E_k / g_k
    rhs = np.einsum("ijk,kab->ijab", c, gram_scaled)
    lhs = e[:, None] @ e[None, :] - e[None, :] @ e[:, None]
    assert np.abs(lhs - rhs).max() < 1e-12  # integers over small Gram values
    # The exact check: <E_k, [E_i, E_j]>_F (integers) equals gram_k C^{ij}_k.
    proj = np.einsum("kab,ijab->ijk", np.conj(e), lhs).real
    assert np.array_equal(proj, c.astype(float))


@pytest.mark.parametrize(("family", "n"), SMALL)
def test_jacobi_exact_via_lie_algebra(family: str, n: int) -> None:
    rep = representation(family, n)
    table = {key: sympy.Rational(p, q) for key, (p, q) in _dense_constants(rep).items()}
    alg = LieAlgebra(table, basis=rep.basis_names, dim=rep.dim)  # validates Jacobi exactly
    assert alg.jacobiator() == {}


@pytest.mark.parametrize(("family", "n"), SMALL)
def test_coordinate_maps_are_inverse(family: str, n: int) -> None:
    rep = representation(family, n)
    rng = np.random.default_rng(7)
    a = rng.integers(-5, 6, size=(3, 2, rep.dim)).astype(float)
    m = rep.to_matrix(a)
    assert m.shape == (3, 2, rep.n, rep.n) and m.dtype == rep.dtype
    assert rep.membership_residual(m) == 0.0
    assert np.array_equal(rep.from_matrix(m), a)
    z = rep.dual_from_matrix(m)
    assert np.array_equal(z, rep.gram * a)
    assert np.array_equal(rep.dual_to_matrix(z), m)
    assert np.array_equal(rep.dual_from_matrix(rep.dual_to_matrix(z)), z)
    # <M, E_k>_F = z_k for the dual matrix.
    e = _basis(rep)
    assert np.array_equal(rep.inner(rep.dual_to_matrix(z)[..., None, :, :], e), z)
    # The matrix bracket agrees with the structure-constant bracket.
    x, y = a[0, 0], a[1, 1]
    sc = rep.structure_constants()
    coef = np.zeros(rep.dim)
    np.add.at(coef, sc.k, x[sc.i] * y[sc.j] * sc.numerator / sc.denominator)
    br = rep.bracket(rep.to_matrix(x), rep.to_matrix(y))
    assert np.allclose(rep.from_matrix(br), coef, atol=1e-12)
    assert np.array_equal(rep.dagger(m), np.conj(np.swapaxes(m, -1, -2)))


def test_membership_residual_sees_non_members() -> None:
    su = representation("su", 3)
    assert su.membership_residual(np.eye(3) * 1j) == 1.0 * 3  # trace 3i
    assert su.membership_residual(np.diag([1.0, -1.0, 0.0])) == 2.0  # Hermitian, not skew
    assert representation("u", 3).membership_residual(np.eye(3) * 1j) == 0.0
    assert representation("so", 3).membership_residual(np.eye(3)) == 2.0
    assert representation("sl", 2).membership_residual(np.eye(2)) == 2.0
    assert representation("sp", 1).membership_residual(np.eye(2)) == 2.0
    with pytest.raises(ValueError, match="3x3"):
        su.membership_residual(np.eye(2))


def _old_so_n(n: int) -> dict[tuple[int, int, int], int]:
    """The previous catalogue.so_n loop, kept as an independent second method."""
    pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
    index = {p: m for m, p in enumerate(pairs)}

    def e(a: int, b: int) -> tuple[int, int] | None:
        if a == b:
            return None
        return (index[(a, b)], 1) if a < b else (index[(b, a)], -1)

    table: dict[tuple[int, int, int], int] = {}
    for p, (a, b) in enumerate(pairs):
        for q, (c, d) in enumerate(pairs):
            acc: dict[int, int] = {}
            for cond, (x, y), s in (((b == c), (a, d), 1), ((a == c), (b, d), -1),
                                    ((b == d), (a, c), -1), ((a == d), (b, c), 1)):
                if cond:
                    r = e(x, y)
                    if r is not None:
                        acc[r[0]] = acc.get(r[0], 0) + s * r[1]
            for k, v in acc.items():
                if v:
                    table[(p, q, k)] = v
    return table


@pytest.mark.parametrize("n", [3, 4, 5, 6])
def test_so_matches_previous_implementation(n: int) -> None:
    rep = representation("so", n)
    table = _dense_constants(rep)
    assert all(q == 1 for _, q in table.values())
    assert {key: p for key, (p, _) in table.items()} == _old_so_n(n)
    assert rep.basis_names[:2] == ("M12", "M13")


def test_su_starts_with_the_so_block() -> None:
    so, su = representation("so", 4), representation("su", 4)
    for k in range(so.dim):
        assert np.array_equal(su.basis_matrix(k).real, so.basis_matrix(k))
    assert su.basis_names[:so.dim] == tuple("X" + s[1:] for s in so.basis_names)


def test_sp_basis_is_the_stated_one() -> None:
    sp = representation("sp", 2)
    assert sp.basis_names == ("A11", "A12", "A21", "A22", "B11", "B12", "B22",
                              "C11", "C12", "C22")
    a12 = np.zeros((4, 4))
    a12[0, 1], a12[3, 2] = 1, -1
    assert np.array_equal(sp.basis_matrix(1), a12)
    b12 = np.zeros((4, 4))
    b12[0, 3] = b12[1, 2] = 1
    assert np.array_equal(sp.basis_matrix(5), b12)


def test_cartan_is_generalised_gell_mann() -> None:
    su = representation("su", 4)
    h3 = su.basis_matrix(su.basis_names.index("H3"))
    assert np.array_equal(h3, 1j * np.diag([1.0, 1, 1, -3]))
    assert su.gram[su.basis_names.index("H3")] == 12
    assert representation("u", 3).basis_names[-1] == "T"


def test_names_use_a_separator_from_size_ten() -> None:
    assert representation("so", 10).basis_names[:2] == ("M1_2", "M1_3")
    assert representation("su", 9).basis_names[0] == "X12"


def test_structure_constants_are_cached_and_read_only() -> None:
    rep = representation("su", 3)
    sc = rep.structure_constants()
    assert rep.structure_constants() is sc
    with pytest.raises(ValueError):
        sc.numerator[0] = 5


def test_chunked_constants_equal_unchunked(monkeypatch: pytest.MonkeyPatch) -> None:
    whole = _dense_constants(representation("su", 5))
    monkeypatch.setattr(matrix_family, "_PAIR_BUDGET", 50)
    rep = representation("su", 5)
    assert len(rep._chunks()) > 5
    assert _dense_constants(rep) == whole


@pytest.mark.parametrize(("family", "n", "match"), [
    ("gl", 3, "unknown matrix family 'gl'; known: so, su, sl, sp, u"),
    ("su", 0, r"su\(n\) needs n >= 2, got 0"),
    ("su", 1, r"needs n >= 2"),
    ("sp", 0, r"needs n >= 1"),
    ("su", True, "needs an integer n, got True"),
    ("su", 3.0, "needs an integer n, got 3.0"),
    ("su", "3", "needs an integer n"),
    ("su", 10**9, "above the limit max_matrix_size = 256 .env RPGEOM_MAX_MATRIX_SIZE"),
    ("su", 10**100, "max_matrix_size"),
    ("sp", 129, "258x258"),
])
def test_bad_input(family: str, n: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        representation(family, n)  # type: ignore[arg-type]


def test_budget_is_read_at_call_time() -> None:
    with scoped_limits(max_matrix_size=4):
        assert representation("su", 4).dim == 15
        with pytest.raises(ValueError, match="max_matrix_size = 4"):
            representation("su", 5)
    assert representation("su", 5).dim == 24


def test_bad_shapes() -> None:
    rep = representation("su", 3)
    with pytest.raises(ValueError, match="last axis 8"):
        rep.to_matrix(np.zeros(7))
    with pytest.raises(ValueError, match="3x3"):
        rep.from_matrix(np.zeros((2, 2)))
    with pytest.raises(IndexError):
        rep.basis_matrix(8)


# -- LieAlgebra from a representation, and the registry ------------------------------------

def test_from_representation_is_lazy_and_exact() -> None:
    rep = representation("su", 3)
    alg = LieAlgebra.from_representation(rep)
    assert (alg.name, alg.dim, alg.basis, alg.representation) == ("su(3)", 8, rep.basis_names, rep)
    assert not alg.constants.materialised()  # type: ignore[attr-defined]
    table = dict(alg.constants)
    assert alg.constants.materialised()  # type: ignore[attr-defined]
    assert all(isinstance(v, sympy.Rational) for v in table.values())
    assert table == {key: sympy.Rational(p, q) for key, (p, q) in _dense_constants(rep).items()}
    assert alg.jacobiator() == {} and alg.is_semisimple()
    with pytest.raises(TypeError):
        alg.constants[(0, 1, 2)] = 1  # type: ignore[index]
    # The same table through the validating constructor gives the same algebra.
    assert LieAlgebra(table, basis=alg.basis, dim=8).constants == alg.constants


def test_replace_keeps_working() -> None:
    alg = LieAlgebra.from_representation(representation("so", 4))
    renamed = dataclasses.replace(alg, name="rigid4")
    assert renamed.name == "rigid4" and renamed.representation is alg.representation
    assert renamed.constants is alg.constants  # still lazy, not re-proved
    plain = dataclasses.replace(alg, representation=None)  # becomes a validated table
    assert plain.representation is None and plain.constants == alg.constants
    assert isinstance(plain.constants, dict)
    other = LieAlgebra.from_representation(representation("so", 3)).constants
    with pytest.raises(LieAlgebraError, match="does not match the representation"):
        dataclasses.replace(alg, constants=dict(other), dim=None)  # type: ignore[arg-type]
    with pytest.raises(LieAlgebraError, match="basis names"):
        dataclasses.replace(alg, basis=("a", "b"))


def test_materialising_above_the_budget_is_refused() -> None:
    with scoped_limits(max_algebra_dim=10):
        alg = get("su", n=4)  # dimension 15: building is fine
        assert alg.dim == 15 and alg.representation is not None
        with pytest.raises(ValueError, match=r"max_algebra_dim = 10 \(env RPGEOM_MAX_ALGEBRA_DIM\)"
                                             ".*representation"):
            alg.constants[(0, 1, 2)]
        assert "matrix algebra" in alg._repr_latex_()
        assert get("su", n=3).constants  # dimension 8 is below


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_registry_so_is_the_previous_table(n: int) -> None:
    alg = get("so", n=n)
    assert alg.name == f"so({n})" and alg.representation is not None
    assert alg.constants == _old_so_n(n)
    assert alg.basis == tuple(f"M{a + 1}{b + 1}" for a in range(n) for b in range(a + 1, n))


@pytest.mark.parametrize(("name", "n", "dim"), [("su", 4, 15), ("sl", 3, 8), ("sp", 2, 10),
                                                ("u", 3, 9), ("so", 5, 10)])
def test_registry_families_and_specs(name: str, n: int, dim: int) -> None:
    alg = parse_spec(f"{name}:n={n}")
    assert alg.dim == dim and alg.representation is not None
    assert alg.representation.family == name
    assert get(name, n=n).constants == alg.constants


def test_registry_defaults_and_errors() -> None:
    assert {e.name: e.parameters for e in entries() if e.name in ("su", "sl", "sp", "u")} == {
        "su": {"n": 2}, "sl": {"n": 2}, "sp": {"n": 1}, "u": {"n": 2}}
    with pytest.raises(ValueError, match="needs n >= 2"):
        parse_spec("su:n=1")
    with pytest.raises(ValueError, match="max_matrix_size"):
        get("so", n=10**6)
    assert get("su2").basis == ("s1", "s2", "s3") and get("sl2").basis == ("H", "E", "F")
