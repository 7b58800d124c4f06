"""The CasADi (SX) functions of a system: one set of symbols ``(z, p)``, sympy -> SX in one place.

Every function takes ``(z, p)``: the state (order ``system.state_names``) and the parameter
vector (order of ``system.parameters``). :class:`~rpgeom.dynamics.system.MetriplecticSystem`
caches them as properties (``rhs``, ``jac``, ``invariants``, ...).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import casadi as ca
import sympy

from rpgeom.compile.casadi_bridge import to_casadi
from rpgeom.compile.reciprocals import parametric_reciprocals
from rpgeom.dynamics.structured import structured_fields

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["symbols", "from_expressions", "field", "jacobian", "invariants", "conserved",
           "with_reciprocals"]


def symbols(system: MetriplecticSystem) -> tuple[ca.SX, ca.SX, dict[sympy.Symbol, ca.SX]]:
    """``(z, p, table)``: the SX symbols and the table mapping the sympy symbols to them."""
    z = ca.SX.sym("z", system.dim)
    p = ca.SX.sym("p", len(system.parameters))
    table = {s: z[i] for i, s in enumerate(system.coords)}
    table.update({s: p[i] for i, s in enumerate(system.parameter_symbols)})
    return z, p, table


def from_expressions(system: MetriplecticSystem, name: str, exprs: Sequence[Any],
                     out_name: str) -> ca.Function:
    """``name(z, p) -> out_name``: the column of the sympy expressions ``exprs``."""
    z, p, table = system.sx_symbols
    out = ca.vertcat(*[to_casadi(sympy.sympify(e), table) for e in exprs])
    return with_reciprocals(ca.Function(name, [z, p], [out], ["z", "p"], [out_name]))


def field(system: MetriplecticSystem, name: str, parts: str, out_name: str) -> ca.Function:
    """``name(z, p) -> out_name``: the vector field built with the bracket's structure kept
    (:func:`rpgeom.dynamics.structured.structured_fields`), ``parts`` one of ``"H"`` (the
    Hamiltonian part), ``"D"`` (the dissipative part) or ``"HD"`` (their sum, ``rhs``)."""
    z, p, _ = system.sx_symbols
    ham, dis = structured_fields(system)
    out = {"H": ham, "D": dis, "HD": ham + dis}[parts]
    return with_reciprocals(ca.Function(name, [z, p], [out], ["z", "p"], [out_name]),
                            cse=True)


def with_reciprocals(fun: ca.Function, cse: bool = False) -> ca.Function:
    """``fun(z, p)`` with every division ``a / b(p)`` by a parametric ``b`` computed as
    ``a * r``, ``r = 1 / b(p)`` evaluated once per call and shared (CSE), see
    :func:`rpgeom.compile.reciprocals.parametric_reciprocals`.

    ``r`` is written ``2 / (2 b)``: the same number as ``1 / b`` in IEEE arithmetic (a
    factor 2 is exact short of overflow), in a form CasADi does not fold back into
    ``a / b``. Each rewritten division may change the result by an ulp. With ``cse`` the
    common subexpressions are merged also when there is no division to rewrite.
    """
    expr, r, r_values = parametric_reciprocals(fun)
    if r.numel() == 0:
        if not cse:
            return fun
        z, p = fun.sx_in()
        return ca.Function(fun.name(), [z, p], [expr], fun.name_in(), fun.name_out(),
                           {"cse": True})
    z, p = fun.sx_in()
    denominators = 1 / r_values  # r_values are 1 / b: CasADi simplifies this back to b
    kept = ca.substitute(expr, r, 2 / (2 * denominators))
    # cse: the same subexpression (e.g. lam / I1**2 in several components) computed once
    return ca.Function(fun.name(), [z, p], [kept], fun.name_in(), fun.name_out(), {"cse": True})


def jacobian(system: MetriplecticSystem, f: ca.Function, name: str, out_name: str
             ) -> ca.Function:
    """``name(z, p) -> d f(z, p) / dz`` (dense)."""
    z, p, _ = system.sx_symbols
    return ca.Function(name, [z, p], [ca.densify(ca.jacobian(f(z, p), z))], ["z", "p"],
                       [out_name])


def invariants(system: MetriplecticSystem) -> ca.Function:
    """``invariants(z, p) -> (H, S, C_1, ...)``, one output each (S = 0 without an entropy)."""
    z, p, table = system.sx_symbols
    exprs = [system.hamiltonian, system.entropy if system.entropy is not None else 0,
             *(system.casimirs or {}).values()]
    outs = [to_casadi(sympy.sympify(e), table) for e in exprs]
    return ca.Function("invariants", [z, p], outs, ["z", "p"], system.invariant_names)


def conserved(system: MetriplecticSystem) -> ca.Function:
    """``conserved(z, p) -> I``: the conserved invariants stacked (order of ``conserved``)."""
    z, p, _ = system.sx_symbols
    inv = system.invariants(z, p)
    names = system.invariant_names
    vals = ca.vertcat(*[inv[names.index(k)] for k in system.conserved])
    return ca.Function("conserved", [z, p], [vals], ["z", "p"], ["I"])
