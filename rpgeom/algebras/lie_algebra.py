r"""Finite-dimensional Lie algebras given by exact structure constants.

Convention
----------
For a basis :math:`e_1, \dots, e_n`,

.. math:: [e_i, e_j] = C^{ij}_k \, e_k ,

and ``LieAlgebra.constants[(i, j, k)]`` is :math:`C^{ij}_k` (zero-based indices,
only nonzero entries stored, both orders ``(i, j)`` and ``(j, i)`` present).
Structure constants are exact: integers, rationals or sympy symbols.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, cast, final

import sympy

from rpgeom.core import display
from rpgeom.core.exact import is_rational, to_exact, to_fraction
from rpgeom.core.sparse_rational import SparseRational

__all__ = ["LieAlgebra", "LieAlgebraError"]

Index3 = tuple[int, int, int]


class LieAlgebraError(ValueError):
    """An invalid table of structure constants (antisymmetry or Jacobi fails)."""


def _normalize(table: Any, dim: int | None) -> tuple[int, dict[Index3, sympy.Expr]]:
    """Dense nested ``n x n x n`` table or sparse ``{(i, j, k): value}`` -> sparse dict."""
    out: dict[Index3, sympy.Expr] = {}
    if isinstance(table, Mapping):
        if dim is None:
            idx = [i for key in table for i in key]
            dim = max(idx) + 1 if idx else 0
        for key, value in table.items():
            if len(key) != 3 or not all(isinstance(i, int) and 0 <= i < dim for i in key):
                raise LieAlgebraError(
                    f"structure-constant index {key!r} is not a triple in 0..{dim - 1}")
            v = to_exact(value, f"C{key}")
            if v != 0:
                out[tuple(key)] = v  # type: ignore[index]
        return dim, out
    arr = sympy.Array(table) if not isinstance(table, sympy.NDimArray) else table
    shape = arr.shape
    if len(shape) != 3 or len(set(shape)) != 1:
        raise LieAlgebraError(f"structure constants must have shape (n, n, n), got {shape}")
    n = shape[0]
    if dim is not None and dim != n:
        raise LieAlgebraError(f"structure constants have dimension {n}, basis has {dim}")
    for i in range(n):
        for j in range(n):
            for k in range(n):
                v = to_exact(arr[i, j, k], f"C[{i},{j},{k}]")
                if v != 0:
                    out[(i, j, k)] = v
    return n, out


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

    Raises
    ------
    LieAlgebraError
        If :math:`C^{ij}_k \ne -C^{ji}_k` or the Jacobi identity
        :math:`C^{ij}_a C^{ak}_l + C^{jk}_a C^{ai}_l + C^{ki}_a C^{aj}_l = 0` fails;
        the message names the first failing index triple and the residual.
    """

    constants: dict[Index3, sympy.Expr] = field(repr=False)
    basis: tuple[str, ...]
    name: str
    dim: int

    def __init__(self, constants: Any, basis: Sequence[str] = (), name: str = "",
                 dim: int | None = None) -> None:
        n, c = _normalize(constants, dim if dim is not None else (len(basis) if basis else None))
        names = tuple(basis) if basis else tuple(f"e{i + 1}" for i in range(n))
        if len(names) != n:
            raise LieAlgebraError(f"{len(names)} basis names given for a {n}-dimensional algebra")
        if len(set(names)) != n:
            raise LieAlgebraError(f"basis names must be distinct, got {names}")
        for attr, value in (("constants", c), ("basis", names), ("name", name), ("dim", n)):
            object.__setattr__(self, attr, value)
        self._validate()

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
        basis = _disjoint_names(a.basis, b.basis)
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


def _disjoint_names(a: Iterable[str], b: Iterable[str]) -> tuple[str, ...]:
    a, b = tuple(a), tuple(b)
    if set(a) & set(b):
        return tuple(f"{x}_1" for x in a) + tuple(f"{x}_2" for x in b)
    return a + b
