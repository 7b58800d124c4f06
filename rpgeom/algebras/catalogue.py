r"""The registry of built-in Lie algebras.

``rpgeom.algebras.get(name, **params)`` builds an algebra, ``names()`` lists them,
``register(name, factory)`` adds one. Every table below is validated (antisymmetry
and Jacobi) when built, except the matrix families (``so``, ``su``, ``sl``, ``sp``, ``u``):
they are commutator algebras of a :class:`~rpgeom.algebras.matrix_family.MatrixRepresentation`
(bases in :mod:`rpgeom.algebras.matrix_bases`), Jacobi holds by construction, their size is
limited by ``max_matrix_size`` (``RPGEOM_MAX_MATRIX_SIZE``, default 256) and their exact
sympy table is materialised on first access only up to ``max_algebra_dim``
(:mod:`rpgeom.core.limits`).

=================  =========================================================================
name               brackets (zero-based storage, one-based names)
=================  =========================================================================
``so3``            :math:`[e_i, e_j] = \epsilon_{ijk} e_k`
``su2``            from the matrices :math:`-\tfrac{i}{2}\sigma_k` (isomorphic to so3)
``so`` (``n``)     :math:`M_{ab}=e_{ab} - e_{ba}`, :math:`a<b` lexicographic, :math:`n \ge 2`
``su`` (``n``)     :math:`X_{jk}=e_{jk}-e_{kj}`, :math:`Y_{jk}=i(e_{jk}+e_{kj})` (:math:`j<k`),
                   :math:`H_l=i(\sum_{m\le l}e_{mm}-l\,e_{l+1,l+1})`; :math:`n \ge 2`
``sl`` (``n``)     sl(n, R): :math:`E_{jk}=e_{jk}` (:math:`j\ne k`), the real :math:`H_l`;
                   :math:`n \ge 2`
``sp`` (``n``)     sp(2n, R), :math:`X^TJ+JX=0`: :math:`A_{jk}=\mathrm{diag}(e_{jk},-e_{kj})`,
                   :math:`B_{jk}, C_{jk}` from symmetric :math:`e_{jk}+e_{kj}`, :math:`e_{jj}`;
                   :math:`n \ge 1`
``u`` (``n``)      the su(n) basis and :math:`T=iI`; :math:`n \ge 1`
``sl2``            :math:`[H,E]=2E,\ [H,F]=-2F,\ [E,F]=H`
``heisenberg``     (``m``) :math:`[x_i, y_i] = z`
``e2``             so(2) ⋉ R²: :math:`[J,P_1]=P_2,\ [J,P_2]=-P_1`
``heavy_top``      so(3) ⋉ R³ in the basis (L1, L2, L3, Γ1, Γ2, Γ3):
                   :math:`[L_i,L_j]=\epsilon_{ijk}L_k`,
                   :math:`[L_i,\Gamma_j]=\epsilon_{ijk}\Gamma_k`; ``se3`` is the same algebra
``bianchi_I`` ..   the Bianchi types of 3-dimensional real Lie algebras (below)
=================  =========================================================================

Bianchi types (basis e1, e2, e3; unlisted brackets vanish): I abelian;
II :math:`[e_2,e_3]=e_1`; III :math:`[e_1,e_3]=e_1`;
IV :math:`[e_1,e_3]=e_1,\ [e_2,e_3]=e_1+e_2`; V :math:`[e_1,e_3]=e_1,\ [e_2,e_3]=e_2`;
VI_h :math:`[e_1,e_3]=e_1,\ [e_2,e_3]=h e_2` (:math:`h\ne 0, 1`; :math:`h=-1` is VI_0);
VII_h :math:`[e_1,e_3]=e_2,\ [e_2,e_3]=-e_1+h e_2` (:math:`h \ge 0`; VII_0 is e(2));
VIII :math:`[e_1,e_2]=-e_3,\ [e_2,e_3]=e_1,\ [e_3,e_1]=e_2` (sl(2,R));
IX :math:`[e_i,e_j]=\epsilon_{ijk}e_k` (so(3)).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import sympy

from rpgeom.algebras import matrix_family
from rpgeom.algebras.lie_algebra import LieAlgebra
from rpgeom.core.exact import to_exact
from rpgeom.core.limits import limits
from rpgeom.core.registry import Registry

__all__ = ["get", "names", "register", "entries", "REGISTRY", "parse_spec", "check_number_text"]

REGISTRY: Registry[LieAlgebra] = Registry("algebra", entry_point_group="rpgeom.algebras")


def register(name: str, factory: Callable[..., LieAlgebra], description: str = "") -> None:
    """Register an algebra factory under ``name``."""
    REGISTRY.register(name, factory, description)


def get(name: str, **params: Any) -> LieAlgebra:
    """Build the registered algebra ``name`` (e.g. ``get("so", n=10)``)."""
    return REGISTRY.get(name, **params)


def names() -> list[str]:
    """Names of all registered algebras."""
    return REGISTRY.names()


def entries() -> list[Any]:
    """Registry entries (name, factory, description, parameters)."""
    return REGISTRY.entries()


def parse_spec(spec: str) -> LieAlgebra:
    """Build an algebra from ``"NAME"`` or ``"NAME:key=value,..."`` (e.g. ``"so:n=10"``).

    A key given twice, an empty field and a value longer than ``max_number_text``
    characters (or with a decimal exponent above ``max_decimal_exponent``) are refused
    before any exact number is built.
    """
    name, colon, rest = spec.partition(":")
    params: dict[str, Any] = {}
    for item in (rest.split(",") if colon else []):
        key, eq, value = (s.strip() for s in item.partition("="))
        if not eq or not key:
            raise ValueError(f"algebra parameter {item.strip()[:40]!r} in {spec[:60]!r} is not "
                             "of the form key=value")
        if key in params:
            raise ValueError(f"algebra parameter {key!r} is given twice in {spec[:60]!r}")
        params[key] = _parse_value(value, key)
    return get(name.strip(), **params)


_EXPONENT = re.compile(r"[eE]([+-]?\d+)\s*\Z")


def check_number_text(text: str, what: str, exact: bool = True) -> str:
    """Refuse number text that would be costly to make exact; returns it stripped.

    The limits are ``max_number_text`` and ``max_decimal_exponent`` of
    :func:`rpgeom.core.limits.limits`. ``exact=False`` skips the exponent check (a float
    read as a float, not made exact, may have any exponent a double has).

    Raises
    ------
    ValueError
        If it is empty, longer than ``max_number_text`` characters or (``exact``) has a
        decimal exponent larger than ``max_decimal_exponent`` in size.
    """
    lim = limits()
    t = text.strip()
    if not t:
        raise ValueError(f"{what}: empty value")
    if len(t) > lim.max_number_text:
        raise ValueError(f"{what}: a number of {len(t)} characters (limit "
                         f"{lim.max_number_text}, RPGEOM_MAX_NUMBER_TEXT)")
    m = _EXPONENT.search(t)
    max_exponent = lim.max_decimal_exponent
    if exact and m and abs(int(m.group(1))) > max_exponent:
        raise ValueError(f"{what}: exponent {m.group(1)} of {t[:30]!r} is too large (limit "
                         f"{max_exponent}, RPGEOM_MAX_DECIMAL_EXPONENT)")
    return t


def _check_dim(dim: int, what: str) -> None:
    limit = limits().max_algebra_dim  # checked before the table family is built
    if dim > limit:
        raise ValueError(f"{what} has dimension {dim}, above the limit {limit} "
                         "(RPGEOM_MAX_ALGEBRA_DIM)")


def _parse_value(text: str, key: str) -> Any:
    t = check_number_text(text, f"parameter {key}")
    try:
        return int(t)
    except ValueError:
        return to_exact(t, f"parameter {key}")


def _eps(i: int, j: int, k: int) -> int:
    return int(sympy.LeviCivita(i, j, k))


def _table(pairs: dict[tuple[int, int], dict[int, Any]]) -> dict[tuple[int, int, int], Any]:
    """Antisymmetric sparse table from ``{(i, j): {k: value}}`` for i<j (zero-based)."""
    out: dict[tuple[int, int, int], Any] = {}
    for (i, j), row in pairs.items():
        for k, v in row.items():
            out[(i, j, k)] = v
            out[(j, i, k)] = -v
    return out


def so3() -> LieAlgebra:
    """so(3): [e_i, e_j] = eps_ijk e_k (the rigid body algebra)."""
    t = {(i, j, k): _eps(i, j, k) for i in range(3) for j in range(3) for k in range(3)
         if _eps(i, j, k)}
    return LieAlgebra(t, basis=("L1", "L2", "L3"), name="so3", dim=3)


def su2() -> LieAlgebra:
    """su(2): span of -i sigma_k / 2 (isomorphic to so(3), same structure constants)."""
    i = sympy.I
    sig = [sympy.Matrix([[0, 1], [1, 0]]), sympy.Matrix([[0, -i], [i, 0]]),
           sympy.Matrix([[1, 0], [0, -1]])]
    return LieAlgebra.from_matrices([-i * s / 2 for s in sig], basis=("s1", "s2", "s3"), name="su2")


def _family(family: str, n: int) -> LieAlgebra:
    return LieAlgebra.from_representation(matrix_family.representation(family, n))


def so_n(n: int = 3) -> LieAlgebra:
    """so(n), n >= 2: basis M_ab = e_a e_b^T - e_b e_a^T (a<b, lexicographic), Gram 2."""
    return _family("so", n)


def su_n(n: int = 2) -> LieAlgebra:
    """su(n), n >= 2: X_jk, Y_jk (j<k) then the Cartan H_1..H_{n-1}, dimension n^2 - 1."""
    return _family("su", n)


def sl_n(n: int = 2) -> LieAlgebra:
    """sl(n, R), n >= 2: E_jk (j != k) then H_1..H_{n-1}, dimension n^2 - 1."""
    return _family("sl", n)


def sp_n(n: int = 1) -> LieAlgebra:
    """sp(2n, R), n >= 1: A_jk, B_jk, C_jk (2n x 2n matrices), dimension n(2n + 1)."""
    return _family("sp", n)


def u_n(n: int = 2) -> LieAlgebra:
    """u(n), n >= 1: the su(n) basis then T = iI, dimension n^2."""
    return _family("u", n)


def sl2() -> LieAlgebra:
    """sl(2, R) in the basis (H, E, F): [H,E]=2E, [H,F]=-2F, [E,F]=H."""
    h = [[1, 0], [0, -1]]
    e = [[0, 1], [0, 0]]
    f = [[0, 0], [1, 0]]
    return LieAlgebra.from_matrices([h, e, f], basis=("H", "E", "F"), name="sl2")


def heisenberg(m: int = 1) -> LieAlgebra:
    """Heisenberg algebra of dimension 2m+1: [x_i, y_i] = z."""
    if not isinstance(m, int) or m < 1:
        raise ValueError(f"heisenberg needs an integer m >= 1, got {m!r}")
    _check_dim(2 * m + 1, f"heisenberg(m={m})")
    z = 2 * m
    t = _table({(i, m + i): {z: 1} for i in range(m)})
    basis = (tuple(f"x{i + 1}" for i in range(m)) + tuple(f"y{i + 1}" for i in range(m)) + ("z",))
    if m == 1:
        basis = ("x", "y", "z")
    return LieAlgebra(t, basis=basis, name=f"heisenberg({2 * m + 1})", dim=2 * m + 1)


def _rotation_generators() -> list[sympy.Matrix]:
    # (rho_i)_{jk} = -eps_ijk: the vector representation of so(3), rho_i v = e_i x v.
    return [sympy.Matrix(3, 3, [-_eps(i, j, k) for j in range(3) for k in range(3)])
            for i in range(3)]


def heavy_top() -> LieAlgebra:
    """so(3) ⋉ R³ in the basis (L1, L2, L3, Gamma1, Gamma2, Gamma3) (the heavy top)."""
    return LieAlgebra.semidirect(so3(), _rotation_generators(),
                                 basis=("L1", "L2", "L3", "Gamma1", "Gamma2", "Gamma3"),
                                 name="heavy_top")


def se3() -> LieAlgebra:
    """se(3) = so(3) ⋉ R³ (same table as heavy_top; basis names L1..L3, P1..P3)."""
    return LieAlgebra.semidirect(so3(), _rotation_generators(),
                                 basis=("L1", "L2", "L3", "P1", "P2", "P3"), name="se3")


def e2() -> LieAlgebra:
    """e(2) = so(2) ⋉ R²: [J, P1] = P2, [J, P2] = -P1."""
    so2 = LieAlgebra({}, basis=("J",), name="so2", dim=1)
    return LieAlgebra.semidirect(so2, [[[0, -1], [1, 0]]], basis=("J", "P1", "P2"), name="e2")


def _bianchi(name: str, pairs: dict[tuple[int, int], dict[int, Any]]) -> LieAlgebra:
    return LieAlgebra(_table(pairs), basis=("e1", "e2", "e3"), name=name, dim=3)


def _bianchi_factories() -> dict[str, Callable[..., LieAlgebra]]:
    def b1() -> LieAlgebra:
        """Bianchi I: abelian R³."""
        return _bianchi("bianchi_I", {})

    def b2() -> LieAlgebra:
        """Bianchi II: Heisenberg, [e2, e3] = e1."""
        return _bianchi("bianchi_II", {(1, 2): {0: 1}})

    def b3() -> LieAlgebra:
        """Bianchi III: [e1, e3] = e1."""
        return _bianchi("bianchi_III", {(0, 2): {0: 1}})

    def b4() -> LieAlgebra:
        """Bianchi IV: [e1, e3] = e1, [e2, e3] = e1 + e2."""
        return _bianchi("bianchi_IV", {(0, 2): {0: 1}, (1, 2): {0: 1, 1: 1}})

    def b5() -> LieAlgebra:
        """Bianchi V: [e1, e3] = e1, [e2, e3] = e2."""
        return _bianchi("bianchi_V", {(0, 2): {0: 1}, (1, 2): {1: 1}})

    def b6(h: Any = -1) -> LieAlgebra:
        """Bianchi VI_h: [e1, e3] = e1, [e2, e3] = h e2 (h != 0, 1)."""
        hh = to_exact(h, "h")
        if hh in (0, 1):
            raise ValueError(f"Bianchi VI_h needs h not in {{0, 1}}, got {h}")
        return _bianchi(f"bianchi_VI({hh})", {(0, 2): {0: 1}, (1, 2): {1: hh}})

    def b7(h: Any = 0) -> LieAlgebra:
        """Bianchi VII_h: [e1, e3] = e2, [e2, e3] = -e1 + h e2 (h >= 0)."""
        hh = to_exact(h, "h")
        if hh.is_number and hh < 0:
            raise ValueError(f"Bianchi VII_h needs h >= 0, got {h}")
        return _bianchi(f"bianchi_VII({hh})", {(0, 2): {1: 1}, (1, 2): {0: -1, 1: hh}})

    def b8() -> LieAlgebra:
        """Bianchi VIII: sl(2,R), [e1,e2] = -e3, [e2,e3] = e1, [e3,e1] = e2."""
        return _bianchi("bianchi_VIII", {(0, 1): {2: -1}, (1, 2): {0: 1}, (0, 2): {1: -1}})

    def b9() -> LieAlgebra:
        """Bianchi IX: so(3), [e_i, e_j] = eps_ijk e_k."""
        return _bianchi("bianchi_IX", {(0, 1): {2: 1}, (1, 2): {0: 1}, (0, 2): {1: -1}})

    return {"bianchi_I": b1, "bianchi_II": b2, "bianchi_III": b3, "bianchi_IV": b4,
            "bianchi_V": b5, "bianchi_VI": b6, "bianchi_VII": b7, "bianchi_VIII": b8,
            "bianchi_IX": b9}


for _name, _factory in {"so3": so3, "su2": su2, "so": so_n, "su": su_n, "sl": sl_n, "sp": sp_n,
                        "u": u_n, "sl2": sl2, "heisenberg": heisenberg,
                        "e2": e2, "heavy_top": heavy_top, "se3": se3,
                        **_bianchi_factories()}.items():
    register(_name, _factory)
