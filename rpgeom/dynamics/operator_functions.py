r"""The CasADi functions of an :class:`~rpgeom.dynamics.operator_system.OperatorSystem`.

The matrix products live in MX functions of the state ``z`` alone, marked ``never_inline``
(built over :class:`~rpgeom.dynamics.operator_graph.GraphOperations` from the formulas of
:mod:`rpgeom.geometry.operator_curvature`); the functions of ``(z, p)`` that the doors read call
them and put the parameters in with a few operations (:class:`OperatorFunctions`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any, final

import casadi as ca
import numpy as np
import sympy

from rpgeom.compile.casadi_bridge import to_casadi
from rpgeom.dynamics.operator_graph import CASIMIR, GraphOperations

if TYPE_CHECKING:
    from rpgeom.dynamics.operator_system import OperatorSystem

__all__ = ["OperatorFunctions", "entropy_samples"]


def _never_inline(name: str, z: Any, outs: list[Any], out_names: list[str]) -> ca.Function:
    return ca.Function(name, [z], outs, ["z"], out_names, {"never_inline": True})


def _scalars(system: OperatorSystem) -> ca.Function:
    r"""``(C, p) -> (S, σ, σ')``: :math:`S = \varphi(C)`, :math:`\sigma = s\,\varphi'(C)`, the
    factor of the dissipative part, and :math:`\sigma' = s\,\varphi''(C)` (SX, from sympy)."""
    c, p = ca.SX.sym("C"), ca.SX.sym("p", len(system.parameters))
    table = {CASIMIR: c, **{sym: p[i] for i, sym in enumerate(system.parameter_symbols)}}
    phi = sympy.sympify(0 if system.entropy is None else system.entropy)
    scale = sympy.sympify(system.dissipation_scale)
    exprs = (phi, scale * sympy.diff(phi, CASIMIR), scale * sympy.diff(phi, CASIMIR, 2))
    outs = [to_casadi(e, table) for e in exprs]
    return ca.Function("entropy_of_casimir", [c, p], outs, ["C", "p"], ["S", "sigma", "dsigma"])


@final
@dataclass(frozen=True, eq=False)
class _Expressions:
    """The MX expressions in the symbol ``z`` alone (the parameters enter outside them)."""

    z: Any
    fields: list[Any]  # f_H, and f_D (unscaled) with dissipation
    invariants: list[Any]  # H, c_k, ...
    conserved: Any  # the conserved ones, stacked


def _expressions(system: OperatorSystem) -> _Expressions:
    curv = system.graph_curvature
    ops = curv.operations
    assert isinstance(ops, GraphOperations)
    z = ca.MX.sym("z", system.dim)
    a = system.hamiltonian
    hz = ca.DM(a) * z if a.ndim == 1 else ca.mtimes(ca.DM(a), z)  # dH coordinates
    m = ops.dual(z)
    ham, dis = curv.field_elements(m, ops.element(hz), m)  # dS = phi'(C) M: scaled outside
    f = [ops.dual_coordinates(ham)] + ([ops.dual_coordinates(dis)] if system.dissipative else [])
    orders = system.casimir_orders or ()
    high = tuple(k for k in orders if k != 2)  # c_2 = |M|_F^2 = sum z_k^2 / g_k: no product
    traces = dict(zip(high, ops.power_traces(m, high), strict=True))
    gram = ca.DM(np.asarray(system.representation.gram, dtype=float))
    invs = [0.5 * ca.dot(z, hz), *(ca.dot(z, z / gram) if k == 2 else traces[k]
                                   for k in orders)]
    names = [n for n in system.invariant_names if n != "S"]
    kept = ca.vertcat(*[invs[names.index(k)] for k in system.conserved])
    return _Expressions(z, f, invs, kept)


@final
@dataclass(frozen=True, eq=False)
class OperatorFunctions:
    r"""The CasADi functions of an :class:`~rpgeom.dynamics.operator_system.OperatorSystem`.

    Each is built on first use. The MX functions of ``z`` alone (``never_inline``) carry the
    matrix products: ``fields`` (:math:`f_H`, and :math:`f_D = -\sharp R(DH, M)DH`),
    ``field_jacobians`` (theirs, by CasADi's AD), ``casimirs`` (H and the :math:`c_k`). The
    functions of ``(z, p)`` call them and put the parameters in with a few operations:
    :math:`C = \tfrac12\sum_kz_k^2/g_k`, :math:`\dot z = f_H + \sigma f_D` with
    :math:`\sigma = s\,\varphi'(C)`, the Jacobian :math:`J_H + \sigma J_D +
    s\,\varphi''(C)\,f_D\,(z/g)^T`. ``rhs`` and ``invariants`` are SX (the doors ask for
    ``sx_in()``), ``jac``, ``conserved_jacobian`` and ``rates`` (:math:`\nabla I\cdot\dot z`
    of every invariant, one forward sweep) are MX: their dense :math:`\dim^2` combination
    is three matrix operations there, not :math:`\dim^2` scalar nodes.

    Keeping ``p`` out of the calls keeps CasADi's ``extract_parametric`` (the batches) from
    seeing a parameter as the argument of a call: with ``p`` itself an argument of a call
    node, CasADi 3.8 returns parametric values in terms of its own new symbols.
    """

    system: OperatorSystem

    @cached_property
    def _expr(self) -> _Expressions:
        return _expressions(self.system)

    @cached_property
    def _scalars(self) -> ca.Function:
        return _scalars(self.system)

    @cached_property
    def fields(self) -> ca.Function:
        e = self._expr
        return _never_inline("operator_fields", e.z, e.fields, ["f_H", "f_D"][:len(e.fields)])

    def expanded_fields(self) -> ca.Function:
        """``fields`` expanded to one SX scalar graph (:math:`O(N^3)` nodes; for comparison)."""
        e = self._expr
        return ca.Function("operator_fields_sx", [e.z], e.fields).expand()

    @cached_property
    def field_jacobians(self) -> ca.Function:
        e = self._expr
        jac = [ca.densify(ca.jacobian(x, e.z)) for x in e.fields] + e.fields[1:]
        return _never_inline("operator_field_jacobians", e.z, jac,
                             ["J_H", "J_D", "f_D"][:len(jac)])

    @cached_property
    def casimirs(self) -> ca.Function:
        names = [n for n in self.system.invariant_names if n != "S"]
        return _never_inline("operator_casimirs", self._expr.z, self._expr.invariants, names)

    def _field(self, z: Any, p: Any) -> tuple[Any, Any, Any]:
        """``(zdot, S, sigma')`` at the symbols ``z``, ``p`` (SX or MX)."""
        gram = ca.DM(np.asarray(self.system.representation.gram, dtype=float))
        entropy, sigma, dsigma = self._scalars.call([0.5 * ca.dot(z, z / gram), p])
        f = self.fields.call([z])
        return (f[0] + sigma * f[1] if self.system.dissipative else f[0]), entropy, dsigma

    def _symbols(self, kind: Any) -> tuple[Any, Any]:
        return kind.sym("z", self.system.dim), kind.sym("p", len(self.system.parameters))

    @cached_property
    def rhs(self) -> ca.Function:
        z, p = self._symbols(ca.SX)
        return ca.Function("rhs", [z, p], [self._field(z, p)[0]], ["z", "p"], ["zdot"])

    @cached_property
    def rhs_graph(self) -> ca.Function:
        """The same field as one MX function of ``(z, p)``."""
        z, p = self._symbols(ca.MX)
        return ca.Function("rhs_graph", [z, p], [self._field(z, p)[0]], ["z", "p"], ["zdot"])

    def _invariants(self, z: Any, p: Any) -> list[Any]:
        inv = self.casimirs.call([z])
        return [inv[0], self._field(z, p)[1], *inv[1:]]

    @cached_property
    def invariants(self) -> ca.Function:
        z, p = self._symbols(ca.SX)
        return ca.Function("invariants", [z, p], self._invariants(z, p), ["z", "p"],
                           self.system.invariant_names)

    @cached_property
    def jac(self) -> ca.Function:
        z, p = self._symbols(ca.MX)
        j = self.field_jacobians.call([z])
        if self.system.dissipative:
            gram = ca.DM(np.asarray(self.system.representation.gram, dtype=float))
            _, sigma, dsigma = self._scalars.call([0.5 * ca.dot(z, z / gram), p])
            jac = j[0] + sigma * j[1] + ca.mtimes(dsigma * j[2], (z / gram).T)
        else:
            jac = j[0]
        return ca.Function("rhs_jacobian", [z, p], [jac], ["z", "p"], ["dzdot_dz"])

    @cached_property
    def conserved(self) -> ca.Function:
        z, p = self._symbols(ca.SX)
        inner = _never_inline("operator_conserved", self._expr.z, [self._expr.conserved], ["I"])
        return ca.Function("conserved", [z, p], inner.call([z]), ["z", "p"], ["I"])

    @cached_property
    def conserved_jacobian(self) -> ca.Function:
        e = self._expr
        inner = _never_inline("operator_conserved_jacobian", e.z,
                              [ca.densify(ca.jacobian(e.conserved, e.z))], ["dI_dz"])
        z, p = self._symbols(ca.MX)
        return ca.Function("conserved_jacobian", [z, p], inner.call([z]), ["z", "p"],
                           ["dI_dz"])

    @cached_property
    def rates(self) -> ca.Function:
        z, p = self._symbols(ca.MX)
        rates = ca.jtimes(ca.vertcat(*self._invariants(z, p)), z, self._field(z, p)[0])
        return ca.Function("invariant_rates", [z, p], [rates], ["z", "p"], ["rates"])


def entropy_samples(system: OperatorSystem, count: int = 16) -> tuple[np.ndarray, float]:
    r""":math:`\dot S` at ``count`` seeded random states and the scale to judge its sign by:
    the largest :math:`|\nabla S|\,|\dot z|` there (a rate's rounding error is about
    :math:`10^{-16}` of it)."""
    rng = np.random.default_rng(2026)
    p = system.parameter_vector
    k = system.invariant_names.index("S")
    zs, ps = ca.MX.sym("z", system.dim), ca.MX.sym("p", p.size)
    grad = ca.Function("grad_S", [zs, ps], [ca.gradient(system.invariants.call([zs, ps])[k], zs)])
    rates, scale = [], 0.0
    for _ in range(count):
        z = rng.normal(size=system.dim)
        rates.append(float(np.asarray(system.functions.rates(z, p)).reshape(-1)[k]))
        scale = max(scale, float(np.linalg.norm(np.asarray(grad(z, p)))
                                 * np.linalg.norm(np.asarray(system.rhs(z, p)))))
    return np.array(rates), scale
