r"""The energy–Casimir set-up shared by certificates, criteria and basins.

For a metriplectic system with entropy :math:`S` and conserved invariants
:math:`G_0 = H, G_1 = C_1, \dots, G_m = C_m` (:attr:`MetriplecticSystem.conserved
<rpgeom.dynamics.system.MetriplecticSystem.conserved>`), the level set through a state
:math:`z^*` is :math:`\Sigma = \{G_a(z) = G_a(z^*)\}`. :math:`z^*` is a critical point of
:math:`S|_\Sigma` when the Lagrange condition

.. math:: \nabla S(z^*) = \sum_a \mu_a \nabla G_a(z^*)

holds (:math:`\mu_0 = \mu` multiplies :math:`H`, :math:`\mu_a = \nu_a` the Casimirs). The free
energy :math:`F = -S + \sum_a \mu_a G_a` then has :math:`\nabla F(z^*) = 0`, and its Hessian
restricted to :math:`T_{z^*}\Sigma = \ker[\nabla G_a(z^*)^T]` decides the constrained extremum:
with :math:`B` a basis of that kernel (columns), the *projected Hessian* is
:math:`P = B^T\,\nabla^2 F(z^*)\,B`.

Everything here is exact sympy; the parameters stay symbols until :func:`parameter_values`
substitutes their values (floats read as exact decimals, like :mod:`.admissibility`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import TYPE_CHECKING, Any, final

import sympy

from rpgeom.core.exact import is_zero

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["Derivatives", "derivatives", "jacobian", "parameter_values", "exact_state",
           "multipliers", "tangent_basis", "projected_hessian"]

_CACHE: dict[tuple[str, tuple[str, ...]], Derivatives] = {}
_JACOBIANS: dict[tuple[str, tuple[str, ...]], sympy.Matrix] = {}


@final
@dataclass(frozen=True)
class Derivatives:
    """Symbolic gradients and Hessians of S and of the conserved invariants (symbolic
    parameters). ``names[a]`` is the invariant :math:`G_a` (``"H"`` first)."""

    coords: tuple[sympy.Symbol, ...]
    entropy: sympy.Expr
    names: tuple[str, ...]
    invariants: tuple[sympy.Expr, ...]
    grad_entropy: sympy.Matrix
    hess_entropy: sympy.Matrix
    grads: tuple[sympy.Matrix, ...]
    hessians: tuple[sympy.Matrix, ...]


def derivatives(system: MetriplecticSystem) -> Derivatives:
    """The :class:`Derivatives` of ``system`` (cached by its source hash)."""
    if system.entropy is None:
        raise ValueError(f"system {system.name!r} has no entropy: the energy–Casimir test needs "
                         "the entropy S of a metriplectic system")
    names = tuple(system.conserved)
    key = (system.source_hash, names)
    if key not in _CACHE:
        z = list(system.coords)
        s = sympy.sympify(system.entropy)
        inv = tuple(sympy.sympify(system.conserved[n]) for n in names)
        _CACHE[key] = Derivatives(
            coords=tuple(z), entropy=s, names=names, invariants=inv,
            grad_entropy=sympy.Matrix([s]).jacobian(z).T, hess_entropy=sympy.hessian(s, z),
            grads=tuple(sympy.Matrix([g]).jacobian(z).T for g in inv),
            hessians=tuple(sympy.hessian(g, z) for g in inv))
    return _CACHE[key]


def jacobian(system: MetriplecticSystem) -> sympy.Matrix:
    """The exact Jacobian :math:`Df` of the equations of motion (cached by source hash)."""
    key = (system.source_hash, ("jacobian",))
    if key not in _JACOBIANS:
        _JACOBIANS[key] = sympy.Matrix(system.equations).jacobian(list(system.coords))
    return _JACOBIANS[key]


def parameter_values(system: MetriplecticSystem) -> dict[sympy.Symbol, sympy.Rational]:
    """``{parameter symbol: exact value}``, floats read as exact decimals (``0.1 -> 1/10``)."""
    return {sym: sympy.Rational(repr(float(system.parameters[n])))
            for sym, n in zip(system.parameter_symbols, system.parameter_names, strict=True)}


def exact_state(system: MetriplecticSystem, z: Sequence[Any]) -> tuple[sympy.Expr, ...]:
    """A state as exact sympy numbers: ints, Fractions, strings and sympy numbers as they are,
    floats as the exact decimal they print as (``5.2 -> 26/5``). Non-finite values are refused."""
    if len(z) != system.dim:
        raise ValueError(f"state has {len(z)} components, system {system.name!r} has "
                         f"{system.dim} ({', '.join(system.state_names)})")
    out = []
    for name, v in zip(system.state_names, z, strict=True):
        if isinstance(v, sympy.Basic):
            e = v
        elif isinstance(v, str):
            e = sympy.Rational(v)
        else:
            x = float(v)
            if x != x or x in (float("inf"), float("-inf")):
                raise ValueError(f"state component {name} is not finite: {v!r}")
            e = sympy.Rational(repr(x)) if isinstance(v, float) else sympy.Rational(str(v))
        out.append(sympy.nsimplify(e) if e.atoms(sympy.Float) else e)
    return tuple(out)


def multipliers(grad_s: sympy.Matrix, grads: Sequence[sympy.Matrix]
                ) -> tuple[sympy.Matrix, sympy.Matrix] | None:
    r"""Solve :math:`\nabla S = \sum_a \mu_a \nabla G_a` exactly.

    The multipliers solve the first square subsystem (rows of :math:`A = [\nabla G_a]`) with
    a nonzero determinant; ``residual`` :math:`= \nabla S - A\mu` is zero exactly when
    :math:`\nabla S \in \mathrm{span}\,\nabla G_a`. Returns ``(mu, residual)``, or None when
    the gradients are linearly dependent (the level set is not a manifold there).
    """
    a = sympy.Matrix.hstack(*grads)
    n, m = a.shape
    subs = [(rows, a.extract(list(rows), list(range(m)))) for rows in combinations(range(n), m)]
    dets = [(rows, sub, sympy.cancel(sub.det())) for rows, sub in subs]
    dets = [x for x in dets if not is_zero(x[2])]
    if not dets:
        return None
    if all(x[2].is_number for x in dets):
        # numbers (a state solved only approximately): the best-conditioned subsystem
        dets.sort(key=lambda x: -abs(float(x[2])))
    rows, sub, _ = dets[0]
    mu = sub.LUsolve(grad_s.extract(list(rows), [0])).applyfunc(sympy.cancel)
    return mu, (grad_s - a * mu).applyfunc(sympy.cancel)


def tangent_basis(grads: Sequence[sympy.Matrix]) -> sympy.Matrix:
    """Columns spanning :math:`\\ker[\\nabla G_a^T]` (exact; generic pivots if symbolic)."""
    rows = sympy.Matrix.hstack(*grads).T
    basis = rows.nullspace(iszerofunc=is_zero)
    if not basis:
        return sympy.zeros(rows.shape[1], 0)
    return sympy.Matrix.hstack(*basis).applyfunc(sympy.cancel)


def projected_hessian(d: Derivatives, mu: sympy.Matrix, basis: sympy.Matrix,
                      subs: dict[Any, Any]) -> sympy.Matrix:
    r""":math:`P = B^T(-\nabla^2S + \sum_a\mu_a\nabla^2G_a)B` at the substitution ``subs``."""
    hess = -d.hess_entropy.subs(subs)
    for m, h in zip(mu, d.hessians, strict=True):
        hess += m * h.subs(subs)
    return (basis.T * hess * basis).applyfunc(sympy.cancel)
