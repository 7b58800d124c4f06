r"""Stability criteria in parameters: the energy–Casimir test along a family of equilibria.

For a family :math:`z^*(a)` of states (coordinates :math:`a`, symbolic) and symbolic parameters
:math:`p`, the test of :mod:`.certificate` becomes algebra: the multipliers
:math:`\mu_a(a, p)`, the projected Hessian :math:`P(a, p)` on a generic basis of
:math:`T\Sigma`, and, by Sylvester's criterion, the region

.. math:: P \succ 0 \iff D_k(a, p) > 0, \quad k = 1, \dots, \dim T\Sigma

of its leading principal minors. Each :math:`D_k` is a rational function; its numerator and
denominator are factored and the conditions simplified by signs: a factor known positive
(a positive parameter or coordinate, a constraint such as :math:`I_1 > 0`, or an earlier
condition :math:`f > 0`) is dropped, an even power becomes :math:`f \ne 0`, and a single
remaining factor becomes :math:`f > 0` (or :math:`< 0`), which later minors then know. The
result is a :class:`Criterion`: the stable region as sympy relations (and LaTeX); its
complement is unstable (a negative direction) except on the zero set of :math:`\det P`, where
the quadratic test is undecided.

The generic tangent basis divides by pivots of :math:`[\nabla G_a]`; they are listed in
``genericity`` (:math:`\ne 0`) and the criterion holds where they do not vanish.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, final

import numpy as np
import sympy

from rpgeom.core.exact import is_zero
from rpgeom.dynamics import energy_casimir as ec

if TYPE_CHECKING:
    from rpgeom.dynamics.families import Family
    from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["EquilibriumFamily", "Criterion", "stability_criterion", "equilibrium_family",
           "simplify_conditions"]


_CACHE: dict[tuple[Any, ...], Criterion] = {}


@final
@dataclass(frozen=True)
class EquilibriumFamily:
    """States :math:`z^*(a)` given by expressions ``point`` in the symbols ``coordinates``."""

    name: str
    coordinates: tuple[sympy.Symbol, ...]
    point: tuple[sympy.Expr, ...]
    description: str = ""


@final
@dataclass(frozen=True, eq=False)
class Criterion:
    """The stable region of an equilibrium family (see the module docstring).

    ``conditions``: relations that all hold exactly where the projected Hessian is positive
    definite (under ``assumptions`` and ``genericity``); ``minors``: the leading principal
    minors :math:`D_k` as simplified rational functions; ``boundary``: the numerator of
    :math:`\\det P` (its zero set is where the test is undecided).
    """

    system: str
    family: EquilibriumFamily
    conditions: tuple[sympy.Basic, ...]
    minors: tuple[sympy.Expr, ...]
    multipliers: dict[str, sympy.Expr]
    hessian: sympy.Matrix
    boundary: sympy.Expr
    assumptions: tuple[str, ...]
    genericity: tuple[sympy.Expr, ...]

    def as_expr(self) -> sympy.Basic:
        """The conjunction of the conditions (a sympy boolean)."""
        return sympy.And(*self.conditions)

    def latex(self) -> str:
        """The criterion as a LaTeX ``cases``-free conjunction."""
        return r" \;\wedge\; ".join(sympy.latex(c) for c in self.conditions) or r"\text{always}"

    def _repr_latex_(self) -> str:
        return "$" + self.latex() + "$"

    def holds(self, values: Mapping[str, Any]) -> Any:
        """Evaluate the conjunction at ``values`` (names -> numbers or arrays), vectorised."""
        syms = sorted(self.as_expr().free_symbols, key=str)
        missing = [str(s) for s in syms if str(s) not in values]
        if missing:
            raise ValueError(f"criterion needs values for {', '.join(missing)}")
        out: Any = True
        for c in self.conditions:
            fn = sympy.lambdify(syms, c, "numpy")
            out = np.logical_and(out, fn(*(np.asarray(values[str(s)], float) for s in syms)))
        return out


def equilibrium_family(system: MetriplecticSystem, family: Family) -> EquilibriumFamily:
    """The symbolic family of a map :class:`~rpgeom.dynamics.families.Family` whose ``states``
    return equilibria affine in ``(a, b)`` (probed at three points, checked at two more)."""
    probe = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.37, -1.9], [2.5, 0.75]])
    _z0, eq, _ = family.build(probe[:, 0], probe[:, 1])
    if eq is None:
        raise ValueError(f"family {family.name!r} has no equilibria (it is linearized at the "
                         "relaxed states): give an EquilibriumFamily")
    base, da, db = eq[0], eq[1] - eq[0], eq[2] - eq[0]
    affine = base + probe[:, :1] * da + probe[:, 1:] * db
    if not np.allclose(affine, eq, rtol=1e-12, atol=1e-12):
        raise ValueError(f"the equilibria of family {family.name!r} are not affine in (a, b)")
    names = system.state_names
    a_name = next((f"{names[i]}^*" for i in range(system.dim) if da[i]), "a")
    b_name = next((f"{names[i]}^*" for i in range(system.dim) if db[i]), "b")
    a, b = sympy.symbols(f"{a_name} {b_name}", real=True)
    point = tuple(sympy.nsimplify(base[i]) + sympy.nsimplify(da[i]) * a
                  + sympy.nsimplify(db[i]) * b for i in range(system.dim))
    return EquilibriumFamily(family.name, (a, b), point, family.description)


def _resolve(system: MetriplecticSystem, fam: EquilibriumFamily, names: Sequence[Any]
             ) -> list[sympy.Symbol]:
    table = {str(s): s for s in (*system.parameter_symbols, *fam.coordinates)}
    out = []
    for n in names:
        if str(n) not in table:
            raise ValueError(f"unknown symbol {n!r} (parameters and family coordinates: "
                             f"{', '.join(table)})")
        out.append(table[str(n)])
    return out


def stability_criterion(system: MetriplecticSystem, family: Family | EquilibriumFamily, *,
                        positive: Sequence[Any] = (),
                        substitute: Mapping[str, Any] | None = None) -> Criterion:
    """The :class:`Criterion` of ``family`` (see the module docstring).

    ``positive``: names of parameters or family coordinates assumed > 0 (the parameter
    constraints of the form ``p > 0`` are assumed already); ``substitute``: parameter
    relations such as ``{"I3": 2 * I1}`` (values may use the parameter symbols or strings).
    Raises ValueError if the family's states are not critical points of S on their level sets.
    """
    fam = family if isinstance(family, EquilibriumFamily) else equilibrium_family(system, family)
    # symbolic in the parameters: one derivation per system source, family and assumptions
    key = (system.source_hash, fam, tuple(map(str, positive)),
           tuple(sorted((str(k), str(v)) for k, v in (substitute or {}).items())))
    if key not in _CACHE:
        _CACHE[key] = _derive(system, fam, positive, substitute)
    return _CACHE[key]


def _derive(system: MetriplecticSystem, fam: EquilibriumFamily, positive: Sequence[Any],
            substitute: Mapping[str, Any] | None) -> Criterion:
    d = ec.derivatives(system)
    table = {str(s): s for s in system.parameter_symbols}
    subs: dict[Any, Any] = {table[k] if k in table else sympy.Symbol(k):
                            sympy.sympify(v, locals=table) for k, v in (substitute or {}).items()}
    point = dict(zip(d.coords, fam.point, strict=True))
    grad_s = d.grad_entropy.subs(point).subs(subs).applyfunc(sympy.cancel)
    grads = [g.subs(point).subs(subs).applyfunc(sympy.cancel) for g in d.grads]
    solved = ec.multipliers(grad_s, grads)
    if solved is None:
        raise ValueError(f"family {fam.name!r}: the invariants' gradients are dependent")
    mu, res = solved
    if not all(is_zero(r) for r in res):
        raise ValueError(f"family {fam.name!r}: its states are not critical points of S on "
                         f"their level sets (Lagrange residual {list(res)})")
    basis = ec.tangent_basis(grads)
    full = {**point}
    p = ec.projected_hessian(d, mu, basis, full).subs(subs).applyfunc(sympy.factor)
    minors = tuple(sympy.factor(sympy.cancel(p[:k, :k].det())) for k in range(1, p.rows + 1))
    known = [*_positive_constraints(system), *_resolve(system, fam, positive)]
    conds = simplify_conditions(minors, known)
    genericity = _genericity(grads)
    notes = tuple([f"{s} > 0" for s in known] + [f"{k} = {v}" for k, v in subs.items()])
    return Criterion(system.name, fam, conds, minors,
                     {n: sympy.factor(m.subs(subs)) for n, m in zip(d.names, mu, strict=True)},
                     p, sympy.fraction(sympy.cancel(minors[-1]))[0] if minors else sympy.S.One,
                     notes, genericity)


def _positive_constraints(system: MetriplecticSystem) -> list[sympy.Symbol]:
    return [c.expression for c in system.parameter_constraints if c.expression.is_Symbol]


def _genericity(grads: Sequence[sympy.Matrix]) -> tuple[sympy.Expr, ...]:
    """The factors of the Gram determinant of the invariants' gradients: where one vanishes
    the level set is singular and the criterion does not apply."""
    a = sympy.Matrix.hstack(*grads)
    num = sympy.fraction(sympy.cancel((a.T * a).det()))[0]
    return tuple(sorted((f for f, _ in sympy.factor_list(num)[1]), key=str))


def simplify_conditions(minors: Sequence[sympy.Expr], positive: Sequence[sympy.Symbol]
                        ) -> tuple[sympy.Basic, ...]:
    """``D_k > 0`` for all k, simplified by signs as in the module docstring."""
    sign: dict[sympy.Expr, int] = {s: 1 for s in positive}
    products: list[tuple[frozenset[sympy.Expr], int]] = []
    out: list[sympy.Basic] = []
    for dk in minors:
        num, den = sympy.fraction(sympy.cancel(dk))
        c = 1
        odd: list[sympy.Expr] = []
        for part in (num, den):
            coeff, factors = sympy.factor_list(part)
            c *= 1 if coeff > 0 else -1
            for f, e in factors:
                known = sign.get(f) or sign.get(-f) and -1
                if known:
                    c *= known ** e
                elif e % 2 == 0:
                    out.append(sympy.Ne(f, 0))
                else:
                    odd.append(f)
        for group, g_sign in products:
            if group <= set(odd):
                odd = [f for f in odd if f not in group]
                c *= g_sign
        if not odd:
            if c < 0:
                return (sympy.false,)
            continue
        expr = sympy.Mul(*odd)
        rel = expr > 0 if c > 0 else expr < 0
        if len(odd) == 1:
            sign[expr] = c
        else:
            products.append((frozenset(odd), c))
        out.append(rel)
    strict = [r for r in out if isinstance(r, (sympy.StrictGreaterThan, sympy.StrictLessThan))]
    unique: list[sympy.Basic] = []
    for r in out:
        implied = isinstance(r, sympy.Ne) and any(
            sympy.cancel(q.lhs / r.lhs).is_polynomial() for q in strict)
        if r not in unique and r is not sympy.true and not implied:
            unique.append(r)
    return tuple(unique)
