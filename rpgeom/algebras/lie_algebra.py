r"""Finite-dimensional Lie algebras given by exact structure constants.

Convention
----------
For a basis :math:`e_1, \dots, e_n`,

.. math:: [e_i, e_j] = C^{ij}_k \, e_k ,

and ``LieAlgebra.constants[(i, j, k)]`` is :math:`C^{ij}_k` (zero-based indices,
only nonzero entries stored, both orders ``(i, j)`` and ``(j, i)`` present).
Structure constants are exact: integers, rationals or sympy symbols.

An algebra built by :meth:`LieAlgebra.from_representation` from a matrix family
(:mod:`rpgeom.algebras.matrix_family`) keeps its :attr:`~LieAlgebra.representation`;
its ``constants`` are then a read-only mapping materialised on first access.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, cast, final

import sympy

from rpgeom.algebras.constant_tables import (
    LieAlgebraError,
    RepresentationConstants,
    disjoint_names,
    normalize_table,
)
from rpgeom.algebras.matrix_family import MatrixRepresentation
from rpgeom.core import display
from rpgeom.core.exact import is_rational, to_fraction
from rpgeom.core.sparse_rational import SparseRational

__all__ = ["LieAlgebra", "LieAlgebraError"]

Index3 = tuple[int, int, int]


@final
@dataclass(frozen=True, eq=False, init=False)
class LieAlgebra:
    r"""A Lie algebra from exact structure constants :math:`[e_i, e_j] = C^{ij}_k e_k`.

    Every field is set once, normalized, by the constructor, so :func:`dataclasses.replace`
    works on an algebra (and validates the result again).

    Parameters
    ----------
    constants : mapping or array_like
        Either a sparse mapping ``{(i, j, k): C^{ij}_k}`` (zero-based) or a dense
        ``(n, n, n)`` nested sequence with ``table[i][j][k] = C^{ij}_k``. Entries are exact.
        Stored as the sparse mapping of the nonzero entries (:attr:`constants`).
    basis : sequence of str, optional
        Names of the basis elements (default ``e1..en``); they also name the
        Lie–Poisson coordinates.
    name : str, optional
        A label used in reports.
    dim : int, optional
        Dimension, needed only for a sparse table of an algebra with abelian tail
        (default: from ``basis``, else from the largest index).
    representation : MatrixRepresentation, optional
        The matrix family the algebra comes from (default ``None``). Prefer
        :meth:`from_representation`; given here with a different table, the table must equal
        the representation's.

    Raises
    ------
    LieAlgebraError
        If :math:`C^{ij}_k \ne -C^{ji}_k` or the Jacobi identity
        :math:`C^{ij}_a C^{ak}_l + C^{jk}_a C^{ai}_l + C^{ki}_a C^{aj}_l = 0` fails;
        the message names the first failing index triple and the residual.
    """

    constants: Mapping[Index3, sympy.Expr] = field(repr=False)
    basis: tuple[str, ...]
    name: str
    dim: int
    representation: MatrixRepresentation | None = field(default=None, repr=False)

    def __init__(self, constants: Any, basis: Sequence[str] = (), name: str = "",
                 dim: int | None = None,
                 representation: MatrixRepresentation | None = None) -> None:
        rep = representation
        lazy = (rep is not None and isinstance(constants, RepresentationConstants)
                and constants.representation is rep)
        if lazy:
            assert rep is not None
            if dim is not None and dim != rep.dim:
                raise LieAlgebraError(f"dimension {dim} given for {rep.family}({rep.n}) of "
                                      f"dimension {rep.dim}")
            n, c = rep.dim, constants
        else:
            n, c = normalize_table(constants,
                                   dim if dim is not None else (len(basis) if basis else None))
        names = tuple(basis) if basis else tuple(f"e{i + 1}" for i in range(n))
        if len(names) != n:
            raise LieAlgebraError(f"{len(names)} basis names given for a {n}-dimensional algebra")
        if len(set(names)) != n:
            raise LieAlgebraError(f"basis names must be distinct, got {names}")
        for attr, value in (("constants", c), ("basis", names), ("name", name), ("dim", n),
                            ("representation", rep)):
            object.__setattr__(self, attr, value)
        if lazy:
            return  # a commutator algebra: antisymmetry and Jacobi hold by construction
        if rep is not None and (n != rep.dim or c != dict(RepresentationConstants(rep))):
            raise LieAlgebraError(f"the table does not match the representation "
                                  f"{rep.family}({rep.n}); pass representation=None")
        self._validate()

    @staticmethod
    def from_representation(rep: MatrixRepresentation, name: str = "") -> LieAlgebra:
        r"""The commutator algebra of a matrix family, without re-proving the Jacobi identity.

        Basis :math:`E_k` and names from ``rep``; ``constants`` is a read-only mapping
        materialised (as sympy ``Integer``/``Rational``) from
        :meth:`MatrixRepresentation.structure_constants` on first access, and refused with a
        ``ValueError`` above the exact budget ``max_algebra_dim`` (:mod:`rpgeom.core.limits`).
        ``dim``, ``basis``, ``name`` and ``representation`` are available at once. Default
        name: ``family(N)``.
        """
        return LieAlgebra(RepresentationConstants(rep), basis=rep.basis_names,
                          name=name or f"{rep.family}({rep.n})", dim=rep.dim,
                          representation=rep)

    # -- validation ---------------------------------------------------------------
    def _validate(self) -> None:
        c = self.constants
        rational = self.exact_rational()
        for (i, j, k), v in c.items():
            w = c.get((j, i, k), 0)
            if (v + w != 0) if rational else (sympy.expand(v + w) != 0):
                bad = min(key for key, x in c.items()
                          if sympy.expand(x + c.get((key[1], key[0], key[2]), 0)) != 0)
                i, j, k = bad
                raise LieAlgebraError(
                    f"antisymmetry fails for (i, j, k) = {bad}: "
                    f"C^{{{i}{j}}}_{k} + C^{{{j}{i}}}_{k} = "
                    f"{sympy.expand(c[bad] + c.get((j, i, k), 0))}"
                )
        residual = self.jacobiator()
        if residual:
            (i, j, k, l), r = min(residual.items())
            raise LieAlgebraError(
                f"Jacobi identity fails for the triple (i, j, k) = {(i, j, k)} "
                f"(basis {self.basis[i]}, {self.basis[j]}, {self.basis[k]}): component {l} "
                f"of [[e_i,e_j],e_k] + cyclic is {r}"
            )

    def exact_rational(self) -> bool:
        """Whether every structure constant is a rational number (no symbols)."""
        return all(is_rational(v) for v in self.constants.values())

    def fraction_constants(self) -> dict[Index3, Fraction]:
        """The structure constants as Fractions (rational algebras only)."""
        if not self.exact_rational():
            raise ValueError(f"algebra {self.name or self.basis} has symbolic structure constants")
        return {k: to_fraction(v) for k, v in self.constants.items()}

    def jacobiator(self) -> dict[tuple[int, int, int, int], Any]:
        r"""Nonzero components of :math:`[[e_i,e_j],e_k] + \text{cyclic}` for :math:`i<j<k`.

        Returns ``{(i, j, k, l): value}`` with the coefficient of :math:`e_l`; empty for a
        Lie algebra. Computed sparsely, in
        :math:`O(\text{nnz}(C)\cdot \max_a \text{nnz}(C^{a\cdot}))`.
        """
        n = self.dim
        if self.exact_rational():
            try:
                c = SparseRational.from_dict(self.constants, (n, n, n))
                t = c.tensordot(c, [2], [0])  # T[i,j,k,l] = C^{ij}_a C^{ak}_l
                jac = t + t.reindex((2, 0, 1, 3)) + t.reindex((1, 2, 0, 3))
                rank4 = cast("dict[tuple[int, int, int, int], Any]", jac.to_dict())
                return {key: v for key, v in rank4.items() if key[0] < key[1] < key[2]}
            except OverflowError:
                pass
        by_first: dict[int, list[tuple[int, int, Any]]] = defaultdict(list)
        for (a, k, l), v in self.constants.items():
            by_first[a].append((k, l, v))
        tt: dict[tuple[int, int, int, int], Any] = defaultdict(int)
        for (i, j, a), v in self.constants.items():
            for k, l, w in by_first.get(a, ()):
                tt[(i, j, k, l)] += v * w
        out: dict[tuple[int, int, int, int], Any] = {}
        for i, j, k, l in {(*sorted(key[:3]), key[3]) for key in tt}:
            if not (i < j < k):
                continue
            r = sympy.expand(tt.get((i, j, k, l), 0) + tt.get((j, k, i, l), 0)
                             + tt.get((k, i, j, l), 0))
            if r != 0:
                out[(i, j, k, l)] = r
        return out

    # -- views ----------------------------------------------------------------------
    def structure_tensor(self) -> sympy.Array:
        """Dense rank-3 array ``C[i, j, k]`` = :math:`C^{ij}_k`."""
        n = self.dim
        data = [[[self.constants.get((i, j, k), 0) for k in range(n)] for j in range(n)]
                for i in range(n)]
        return sympy.Array(data)

    def bracket(self, x: Sequence[Any], y: Sequence[Any]) -> list[sympy.Expr]:
        """Components of :math:`[x, y]` for coordinate vectors ``x``, ``y``."""
        out = [sympy.Integer(0)] * self.dim
        for (i, j, k), v in self.constants.items():
            out[k] += v * x[i] * y[j]
        return [sympy.expand(e) for e in out]

    def adjoint(self, i: int) -> sympy.Matrix:
        """Matrix of :math:`\\mathrm{ad}_{e_i}`: column ``j`` holds :math:`[e_i, e_j]`."""
        m = sympy.zeros(self.dim, self.dim)
        for (a, j, k), v in self.constants.items():
            if a == i:
                m[k, j] = v
        return m

    def killing_form(self) -> sympy.Matrix:
        r"""Killing form.

        :math:`K_{ij} = \mathrm{tr}(\mathrm{ad}_i \mathrm{ad}_j) = C^{il}_k C^{jk}_l`.
        """
        n = self.dim
        k = sympy.zeros(n, n)
        by_first: dict[int, list[tuple[int, int, Any]]] = defaultdict(list)
        for (i, l, kk), v in self.constants.items():
            by_first[i].append((l, kk, v))
        for i in range(n):
            for j in range(i, n):
                tj = {(l, kk): v for l, kk, v in by_first.get(j, ())}
                s = sum((v * tj.get((kk, l), 0) for l, kk, v in by_first.get(i, ())),
                        sympy.Integer(0))
                k[i, j] = k[j, i] = sympy.expand(s)
        return k

    def is_semisimple(self) -> bool:
        """Cartan's criterion: the Killing form is nondegenerate."""
        return sympy.simplify(self.killing_form().det()) != 0

    # -- constructions --------------------------------------------------------------
    def change_basis(self, p: Any, basis: Sequence[str] | None = None) -> LieAlgebra:
        r"""The same algebra in the basis :math:`e'_i = P_{ia} e_a` (rows of ``p``).

        :math:`C'^{ij}_k = P_{ia} P_{jb} C^{ab}_c (P^{-1})_{ck}`: structure constants
        transform as a (1,2)-tensor.
        """
        pm = sympy.Matrix(p)
        if pm.shape != (self.dim, self.dim):
            raise ValueError(f"basis change must be {self.dim}x{self.dim}, got {pm.shape}")
        if pm.det() == 0:
            raise ValueError("basis change matrix is singular")
        pinv = pm.inv()
        n = self.dim
        new: dict[Index3, sympy.Expr] = defaultdict(lambda: sympy.Integer(0))
        for (a, b, c), v in self.constants.items():
            for i in range(n):
                if pm[i, a] == 0:
                    continue
                for j in range(n):
                    if pm[j, b] == 0:
                        continue
                    f = pm[i, a] * pm[j, b] * v
                    for k in range(n):
                        if pinv[c, k] != 0:
                            new[(i, j, k)] += f * pinv[c, k]
        table = {key: sympy.expand(v) for key, v in new.items()}
        return LieAlgebra(table, basis=tuple(basis) if basis else (), name=f"{self.name}'", dim=n)

    @staticmethod
    def from_matrices(matrices: Sequence[Any], basis: Sequence[str] | None = None,
                      name: str = "") -> LieAlgebra:
        """The Lie algebra spanned by matrices, with the commutator bracket.

        The structure constants are solved exactly from
        :math:`[A_i, A_j] = C^{ij}_k A_k`; the matrices must be linearly independent
        and their span closed under the commutator.
        """
        mats = [sympy.Matrix(m) for m in matrices]
        if not mats:
            raise LieAlgebraError("no matrices given")
        shape = mats[0].shape
        if any(m.shape != shape or m.shape[0] != m.shape[1] for m in mats):
            raise LieAlgebraError("basis matrices must all be square and of the same size")
        n = len(mats)
        b = sympy.Matrix.hstack(*[m.reshape(shape[0] * shape[1], 1) for m in mats])
        _, pivots = b.T.rref()
        if len(pivots) != n:
            raise LieAlgebraError("basis matrices are linearly dependent")
        rows = list(pivots)
        sub_inv = b.extract(rows, list(range(n))).inv()
        table: dict[Index3, sympy.Expr] = {}
        for i in range(n):
            for j in range(i + 1, n):
                comm = mats[i] * mats[j] - mats[j] * mats[i]
                vec = comm.reshape(shape[0] * shape[1], 1)
                coef = sub_inv * vec.extract(rows, [0])
                if (b * coef - vec).applyfunc(sympy.simplify) != sympy.zeros(*vec.shape):
                    raise LieAlgebraError(
                        f"span of the matrices is not closed: [A_{i}, A_{j}] is not in it")
                for k in range(n):
                    v = sympy.nsimplify(sympy.simplify(coef[k]))
                    if v != 0:
                        table[(i, j, k)] = v
                        table[(j, i, k)] = -v
        return LieAlgebra(table, basis=tuple(basis) if basis else (), name=name, dim=n)

    @staticmethod
    def direct_sum(a: LieAlgebra, b: LieAlgebra, name: str = "") -> LieAlgebra:
        """The direct sum :math:`a \\oplus b` (basis of ``a`` then of ``b``)."""
        table = dict(a.constants)
        off = a.dim
        for (i, j, k), v in b.constants.items():
            table[(i + off, j + off, k + off)] = v
        basis = disjoint_names(a.basis, b.basis)
        return LieAlgebra(table, basis=basis, name=name or f"{a.name}+{b.name}",
                          dim=off + b.dim)

    @staticmethod
    def semidirect(g: LieAlgebra, rho: Sequence[Any], basis: Sequence[str] | None = None,
                   name: str = "") -> LieAlgebra:
        r"""The semidirect product :math:`g \ltimes_\rho V` with abelian :math:`V`.

        ``rho[i]`` is the matrix of :math:`\rho(e_i)` on :math:`V`; it must be a
        representation, :math:`[\rho_i, \rho_j] = C^{ij}_k \rho_k`. Brackets:
        :math:`[e_i, e_j] = C^{ij}_k e_k`, :math:`[e_i, f_a] = (\rho_i)_{ba} f_b`,
        :math:`[f_a, f_b] = 0`. Basis order: that of ``g``, then ``f_1..f_m``.
        """
        mats = [sympy.Matrix(r) for r in rho]
        n = g.dim
        if len(mats) != n:
            raise LieAlgebraError(f"representation has {len(mats)} matrices, algebra dimension {n}")
        m = mats[0].shape[0]
        if any(r.shape != (m, m) for r in mats):
            raise LieAlgebraError("representation matrices must be square and of one size")
        for i in range(n):
            for j in range(i + 1, n):
                lhs = mats[i] * mats[j] - mats[j] * mats[i]
                rhs = sympy.zeros(m, m)
                for k in range(n):
                    rhs += g.constants.get((i, j, k), 0) * mats[k]
                if (lhs - rhs).applyfunc(sympy.expand) != sympy.zeros(m, m):
                    raise LieAlgebraError(
                        f"rho is not a representation: [rho_{i}, rho_{j}] != rho([e_{i}, e_{j}])")
        table = dict(g.constants)
        for i in range(n):
            for a in range(m):
                for bb in range(m):
                    v = mats[i][bb, a]
                    if v != 0:
                        table[(i, n + a, n + bb)] = v
                        table[(n + a, i, n + bb)] = -v
        names = tuple(basis) if basis else g.basis + tuple(f"f{a + 1}" for a in range(m))
        return LieAlgebra(table, basis=names, name=name, dim=n + m)

    def _repr_latex_(self) -> str:
        r"""The nonzero brackets :math:`[e_i, e_j] = C^{ij}_k e_k`, :math:`i < j`."""
        if isinstance(self.constants, RepresentationConstants) and not _materialisable(self):
            return "$$" + display.text(f"{self.name}, dimension {self.dim} (matrix algebra)") + "$$"
        names = [display.latex(sympy.Symbol(b)) for b in self.basis]
        terms: dict[tuple[int, int], list[str]] = {}
        for (i, j, k), c in sorted(self.constants.items()):
            if i < j:
                coeff = "" if c == 1 else ("-" if c == -1 else display.latex(c) + r"\,")
                terms.setdefault((i, j), []).append(coeff + names[k])
        rows = [rf"[{names[i]}, {names[j]}] &= " + " + ".join(t).replace("+ -", "- ")
                for (i, j), t in list(terms.items())[:display.MAX_ROWS]]
        title = display.text(f"{self.name or 'Lie algebra'}, dimension {self.dim}")
        body = r"\\".join([title, *rows] if rows else [title, display.text("abelian")])
        return r"$$\begin{aligned}" + body + r"\end{aligned}$$"


def _materialisable(alg: LieAlgebra) -> bool:
    try:
        len(alg.constants)
    except ValueError:
        return False
    return True
