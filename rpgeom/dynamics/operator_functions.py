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
    """The MX expressions of the matrix products, in the symbol ``z`` alone."""

    z: Any
    fields: list[Any]  # f_H, and f_D (unscaled) with dissipation
    traces: list[Any]  # c_k for the orders k != 2, in the order of casimir_orders
    energy: Any  # H = 1/2 z^T A z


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
    high = tuple(k for k in system.casimir_orders or () if k != 2)
    return _Expressions(z, f, ops.power_traces(m, high), 0.5 * ca.dot(z, hz))


@final
@dataclass(frozen=True, eq=False)
class OperatorFunctions:
    r"""The CasADi functions of an :class:`~rpgeom.dynamics.operator_system.OperatorSystem`.

    Each is built on first use. The MX functions of ``z`` alone (``never_inline``) carry the
    matrix products: ``fields`` (:math:`f_H`, and :math:`f_D = -\sharp R(DH, M)DH`),
    ``field_jacobians`` (theirs, by CasADi's AD), ``traces`` (the :math:`c_k`, :math:`k \ne 2`).
    The functions of ``(z, p)`` call them and add what costs :math:`O(\dim)`:
    :math:`C = \tfrac12\sum_kz_k^2/g_k` (:math:`c_2 = 2C`), :math:`H` (a call for a dense
    ``A``), :math:`S = \varphi(C)`, :math:`\dot z = f_H + \sigma f_D` with
    :math:`\sigma = s\,\varphi'(C)`, the Jacobian :math:`J_H + \sigma J_D +
    s\,\varphi''(C)\,f_D\,(z/g)^T`. ``rhs``, ``invariants`` and ``conserved`` are SX (the doors
    ask for ``sx_in()``); ``jac``, ``conserved_jacobian`` and ``rates``
    (:math:`\nabla I\cdot\dot z` of every invariant, one forward sweep) are MX: a dense
    :math:`\dim^2` combination is three matrix operations there, not :math:`\dim^2` nodes.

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
    def _gram(self) -> ca.DM:
        return ca.DM(np.asarray(self.system.representation.gram, dtype=float))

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
    def traces(self) -> ca.Function:
        names = [f"c{k}" for k in self.system.casimir_orders or () if k != 2]
        return _never_inline("operator_traces", self._expr.z, self._expr.traces, names)

    @cached_property
    def _dense_energy(self) -> ca.Function:
        return _never_inline("operator_energy", self._expr.z, [self._expr.energy], ["H"])

    def _symbols(self, kind: Any) -> tuple[Any, Any]:
        return kind.sym("z", self.system.dim), kind.sym("p", len(self.system.parameters))

    def _scalar_terms(self, z: Any, p: Any) -> tuple[Any, Any, Any, Any]:
        """``(C, S, sigma, sigma')`` at the symbols ``z``, ``p`` (SX or MX)."""
        c = 0.5 * ca.dot(z, z / self._gram)
        return (c, *self._scalars.call([c, p]))

    def _field(self, z: Any, p: Any) -> Any:
        f = self.fields.call([z])
        return f[0] + self._scalar_terms(z, p)[2] * f[1] if self.system.dissipative else f[0]

    def _invariants(self, z: Any, p: Any) -> list[Any]:
        """``[H, S, c_k ...]`` at the symbols ``z``, ``p``."""
        c, entropy, _, _ = self._scalar_terms(z, p)
        a = self.system.hamiltonian
        energy = 0.5 * ca.dot(z, ca.DM(a) * z) if a.ndim == 1 else \
            self._dense_energy.call([z])[0]
        orders = self.system.casimir_orders or ()
        high = iter(self.traces.call([z]) if any(k != 2 for k in orders) else [])
        return [energy, entropy, *(2 * c if k == 2 else next(high) for k in orders)]

    def _conserved(self, z: Any, p: Any) -> Any:
        names, inv = self.system.invariant_names, self._invariants(z, p)
        return ca.vertcat(*[inv[names.index(k)] for k in self.system.conserved])

    @cached_property
    def rhs(self) -> ca.Function:
        z, p = self._symbols(ca.SX)
        return ca.Function("rhs", [z, p], [self._field(z, p)], ["z", "p"], ["zdot"])

    @cached_property
    def rhs_graph(self) -> ca.Function:
        """The same field as one MX function of ``(z, p)``."""
        z, p = self._symbols(ca.MX)
        return ca.Function("rhs_graph", [z, p], [self._field(z, p)], ["z", "p"], ["zdot"])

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
            _, _, sigma, dsigma = self._scalar_terms(z, p)
            jac = j[0] + sigma * j[1] + ca.mtimes(dsigma * j[2], (z / self._gram).T)
        else:
            jac = j[0]
        return ca.Function("rhs_jacobian", [z, p], [jac], ["z", "p"], ["dzdot_dz"])

    @cached_property
    def conserved(self) -> ca.Function:
        z, p = self._symbols(ca.SX)
        return ca.Function("conserved", [z, p], [self._conserved(z, p)], ["z", "p"], ["I"])

    @cached_property
    def conserved_jacobian(self) -> ca.Function:
        z, p = self._symbols(ca.MX)
        jac = ca.densify(ca.jacobian(self._conserved(z, p), z))
        return ca.Function("conserved_jacobian", [z, p], [jac], ["z", "p"], ["dI_dz"])

    @cached_property
    def rates(self) -> ca.Function:
        z, p = self._symbols(ca.MX)
        rates = ca.jtimes(ca.vertcat(*self._invariants(z, p)), z, self._field(z, p))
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
