r"""Poisson structures: the bivector :math:`J^{ij}(z) = \{z^i, z^j\}`.

Conventions
-----------
* Hamiltonian dynamics: :math:`\dot z^i = \{z^i, H\} = J^{ij}\,\partial_j H`.
* Anchor: :math:`\langle \beta, J^\sharp\alpha\rangle = J(\alpha, \beta)`, so
  :math:`J^\sharp(dz^i) = J^{ib}\partial_b` and :math:`(J^\sharp\alpha)^b = \alpha_i J^{ib}`.
* Lie–Poisson: for :math:`[e_i, e_j] = C^{ij}_k e_k`,
  ``LiePoisson(alg, sign=-1)`` has :math:`J^{ij} = \mathrm{sign}\; C^{ij}_k z^k`. With so3's
  :math:`[e_i,e_j]=\epsilon_{ijk}e_k` the default gives :math:`\{L^i,L^j\}=-\epsilon^{ijk}L^k`,
  the rigid body :math:`\dot L = L\times\omega`.
"""

from __future__ import annotations

import itertools
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, cast, final

import sympy

from rpgeom.algebras.lie_algebra import LieAlgebra
from rpgeom.core.checks import CheckResult
from rpgeom.core.exact import is_zero

__all__ = ["PoissonStructure", "LiePoisson", "PoissonTensor"]


class PoissonStructure(ABC):
    """A (possibly almost-) Poisson bivector on a chart of :math:`\\mathbb{R}^n`.

    Subclasses give the coordinates ``coords`` and the matrix ``J^{ij}(z)``
    (:meth:`matrix`, the one abstract method); brackets, anchors, Hamiltonian vector fields,
    the Jacobi check and the Casimir search are derived from them.
    """

    coords: tuple[sympy.Symbol, ...]

    @abstractmethod
    def matrix(self) -> sympy.Matrix:
        """The antisymmetric matrix :math:`J^{ij}(z)`, entries sympy expressions in ``coords``."""

    # -- derived ---------------------------------------------------------------------
    @property
    def dim(self) -> int:
        return len(self.coords)

    def gradient(self, f: Any) -> list[sympy.Expr]:
        """:math:`\\partial_i f` as a list."""
        f = sympy.sympify(f)
        return [sympy.diff(f, z) for z in self.coords]

    def bracket(self, f: Any, g: Any) -> sympy.Expr:
        """:math:`\\{f, g\\} = \\partial_i f\\, J^{ij}\\, \\partial_j g`."""
        j = self.matrix()
        df, dg = self.gradient(f), self.gradient(g)
        n = self.dim
        return sympy.expand(sum((df[a] * j[a, b] * dg[b] for a in range(n) for b in range(n)
                                 if j[a, b] != 0), sympy.Integer(0)))

    def anchor(self, alpha: Sequence[Any]) -> list[sympy.Expr]:
        """:math:`J^\\sharp\\alpha` with components :math:`\\alpha_i J^{ib}`."""
        j = self.matrix()
        n = self.dim
        if len(alpha) != n:
            raise ValueError(f"1-form has {len(alpha)} components, manifold dimension is {n}")
        return [sympy.expand(sum((alpha[i] * j[i, b] for i in range(n)), sympy.Integer(0)))
                for b in range(n)]

    def hamiltonian_vector_field(self, h: Any) -> list[sympy.Expr]:
        """:math:`X_H^i = \\{z^i, H\\} = J^{ij}\\partial_j H`."""
        j = self.matrix()
        dh = self.gradient(h)
        n = self.dim
        return [sympy.expand(sum((j[i, b] * dh[b] for b in range(n)), sympy.Integer(0)))
                for i in range(n)]

    def jacobiator(self) -> dict[tuple[int, int, int], sympy.Expr]:
        r"""Nonzero :math:`\mathrm{Jac}^{ijk} = J^{il}\partial_l J^{jk} + J^{jl}\partial_l J^{ki}
        + J^{kl}\partial_l J^{ij}` for :math:`i<j<k` (half the Schouten bracket :math:`[J,J]`)."""
        j = self.matrix()
        n = self.dim
        z = self.coords
        dj = [[[sympy.diff(j[a, b], z[l]) for l in range(n)] for b in range(n)] for a in range(n)]
        out = {}
        for i, jj, k in itertools.combinations(range(n), 3):
            r = sympy.Integer(0)
            for a, b, c in ((i, jj, k), (jj, k, i), (k, i, jj)):
                r += sum((j[a, l] * dj[b][c][l] for l in range(n)), sympy.Integer(0))
            if not is_zero(r):
                out[(i, jj, k)] = sympy.factor(r)
        return out

    def check_jacobi(self) -> CheckResult:
        """Whether :math:`J` is Poisson (:math:`[J,J]=0`); residual: the nonzero Jacobiator."""
        # CheckResult takes residuals of any rank (dict keys are invariant, hence the cast)
        residuals = cast("dict[tuple[int, ...], Any]", self.jacobiator())
        return CheckResult("Jacobi identity", residuals,
                           "J^{il} d_l J^{jk} + cyclic(i,j,k)")

    def is_casimir(self, f: Any) -> bool:
        """Whether :math:`\\{z^i, f\\} = 0` for every coordinate (exact)."""
        return all(is_zero(e) for e in self.hamiltonian_vector_field(f))

    def casimirs(self, degree: int = 2) -> list[sympy.Expr]:
        """A basis of the polynomial Casimirs of degree 1..``degree`` (no constants).

        Solves :math:`J^{ij}\\partial_j f = 0` exactly for the coefficients of a
        general polynomial (linear algebra over monomials).
        """
        z = self.coords
        monos = [m for d in range(1, degree + 1)
                 for m in sorted(sympy.itermonomials(z, d, d), key=sympy.default_sort_key)]
        if not monos:
            return []
        coef = sympy.symbols(f"c0:{len(monos)}")
        f = sum((c * m for c, m in zip(coef, monos, strict=True)), sympy.Integer(0))
        eqs = []
        for e in self.hamiltonian_vector_field(f):
            poly = sympy.Poly(sympy.expand(e), *z)
            eqs.extend(poly.coeffs())
        if not eqs:
            return list(monos)
        a, _ = sympy.linear_eq_to_matrix(eqs, coef)
        basis = []
        for vec in a.nullspace():
            vec = vec / next(x for x in vec if x != 0)
            basis.append(sympy.expand(sum((v * m for v, m in zip(vec, monos, strict=True)),
                                          sympy.Integer(0))))
        return basis


def _symbols(names: Sequence[str]) -> tuple[sympy.Symbol, ...]:
    return tuple(sympy.Symbol(n, real=True) for n in names)


@final
@dataclass(frozen=True, eq=False)
class LiePoisson(PoissonStructure):
    r"""The Lie–Poisson structure of a Lie algebra, :math:`J^{ij} = \mathrm{sign}\,C^{ij}_k z^k`.

    Parameters
    ----------
    algebra : LieAlgebra
    sign : {-1, 1}
        ``-1`` (default) is the rigid-body convention :math:`\{L^i, L^j\} = -\epsilon^{ijk}L^k`.
    coords : sequence of str, optional
        Coordinate names; default the algebra's basis names.
    """

    algebra: LieAlgebra
    sign: int = -1
    coord_names: tuple[str, ...] = ()
    coords: tuple[sympy.Symbol, ...] = field(init=False)

    def __post_init__(self) -> None:
        if self.sign not in (-1, 1):
            raise ValueError(f"LiePoisson sign must be -1 or +1, got {self.sign!r}")
        names = tuple(self.coord_names) or self.algebra.basis
        if len(names) != self.algebra.dim:
            raise ValueError(f"{len(names)} coordinate names for a {self.algebra.dim}-dim algebra")
        object.__setattr__(self, "coords", _symbols(names))

    def coefficients(self) -> dict[tuple[int, int, int], sympy.Expr]:
        """:math:`c^{ij}_k` with :math:`J^{ij} = c^{ij}_k z^k` (the sign included)."""
        return {k: self.sign * v for k, v in self.algebra.constants.items()}

    def matrix(self) -> sympy.Matrix:
        return self._matrix

    @cached_property
    def _matrix(self) -> sympy.Matrix:
        n = self.dim
        j = sympy.zeros(n, n)
        for (a, b, k), v in self.coefficients().items():
            j[a, b] += v * self.coords[k]
        return j

    def jacobiator(self) -> dict[tuple[int, int, int], sympy.Expr]:
        # For J = s C z: J^{il} d_l J^{jk} = C^{jk}_l C^{il}_m z^m is the e_m-coefficient of
        # [e_i, [e_j, e_k]] = -[[e_j, e_k], e_i]; so Jac(J) = -(Jacobiator of C) . z (s^2 = 1).
        out: dict[tuple[int, int, int], sympy.Expr] = {}
        for (i, j, k, l), v in self.algebra.jacobiator().items():
            out[(i, j, k)] = out.get((i, j, k), sympy.Integer(0)) - v * self.coords[l]
        return out


@final
@dataclass(frozen=True, eq=False, init=False)
class PoissonTensor(PoissonStructure):
    """A general bivector :math:`J^{ij}(z)` given as an antisymmetric matrix of expressions.

    It need not satisfy the Jacobi identity (an almost-Poisson tensor stays usable;
    :meth:`check_jacobi` reports the failing components).

    Parameters
    ----------
    entries : (n, n) array_like of sympy expressions
        :math:`J^{ij}`; stored as a validated sympy Matrix.
    coords : sequence of sympy.Symbol
        The ``n`` coordinates.
    """

    entries: sympy.Matrix
    coords: tuple[sympy.Symbol, ...]

    def __init__(self, entries: Any, coords: Any = ()) -> None:
        m = sympy.Matrix(entries)
        coords = tuple(coords)
        if m.shape[0] != m.shape[1]:
            raise ValueError(f"Poisson tensor must be square, got shape {m.shape}")
        if len(coords) != m.shape[0]:
            raise ValueError(f"Poisson tensor is {m.shape[0]}x{m.shape[0]} but {len(coords)} "
                             "coordinates were given")
        if not all(isinstance(c, sympy.Symbol) for c in coords):
            raise TypeError("coordinates must be sympy Symbols")
        for i in range(m.shape[0]):
            for j in range(i, m.shape[0]):
                if not is_zero(m[i, j] + m[j, i]):
                    residual = sympy.simplify(m[i, j] + m[j, i])
                    raise ValueError(f"Poisson tensor is not antisymmetric at ({i}, {j}): "
                                     f"J[{i},{j}] + J[{j},{i}] = {residual}")
        object.__setattr__(self, "entries", m)
        object.__setattr__(self, "coords", coords)

    def matrix(self) -> sympy.Matrix:
        return self.entries
