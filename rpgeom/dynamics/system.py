r"""Metriplectic systems: :math:`\dot z^i = \{z^i, H\} + s\,(z^i, S)`, :math:`(F,G) = (F,H;G,H)`.

A :class:`MetriplecticSystem` composes a Poisson structure, a metric, a Hamiltonian
:math:`H`, an entropy :math:`S` (a Casimir or a function of one), named parameters
and a dissipation scale :math:`s`. From these it derives, exactly (sympy):

* the Hamiltonian part :math:`J^{ij}\partial_j H` and the dissipative part
  :math:`s\,M^{ik}\partial_k S` with :math:`M^{ik} = R^{ijkl}\partial_jH\,\partial_lH`;
* the invariants: :math:`H` (since :math:`M\nabla H = 0`) and every Casimir :math:`C` with
  :math:`(C, S) = 0` identically (decided exactly, not assumed);
* the entropy production :math:`\dot S = s\,(S,S) \ge 0` where :math:`M` is semi-definite
  (decided at construction, with S a Casimir and :math:`s > 0`: :mod:`.admissibility`);

and, numerically (CasADi SX), ``rhs(z, p)``, ``jac(z, p)``, both fields, the invariants.
Simulation, relaxation, linearization and certified stability are in :mod:`.integrate`,
:mod:`.stability`, :mod:`.certificate`, :mod:`.basin` and :mod:`.criterion`; C export in
:mod:`rpgeom.compile.codegen`; batches in :func:`rpgeom.simulate_batch` (the batch layer
sits above this one).

Names: the exact (sympy) quantity ``X`` is an attribute ``X``, its CasADi function ``(z, p)
-> X`` is ``X_function``, its exported C function ``<system name>_X`` (``hamiltonian_field``,
``dissipative_field``, ``conserved``); ``rhs`` (of ``equations``) and ``jac`` stay short.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from typing import TYPE_CHECKING, Any, final

import casadi as ca
import numpy as np
import sympy

from rpgeom.core.exact import is_zero
from rpgeom.dynamics import admissibility as adm
from rpgeom.dynamics import basin, certificate, criterion, export, integrate, stability
from rpgeom.dynamics import casadi_functions as sxf
from rpgeom.dynamics.declarations import (
    Constraint,
    canonicalizer,
    check_blocks,
    check_controls,
    check_parameter_values,
    check_state_values,
    parameter_number,
    parameter_symbols,
    updated_parameters,
)
from rpgeom.dynamics.recipe import Recipe, rebuild
from rpgeom.geometry.brackets import FourBracket, MetriplecticBracket
from rpgeom.geometry.connection import ContravariantLeviCivita
from rpgeom.geometry.metric import Metric
from rpgeom.geometry.poisson import PoissonStructure

if TYPE_CHECKING:
    from rpgeom.dynamics.basin import Basin
    from rpgeom.dynamics.families import Criteria, Family
    from rpgeom.dynamics.stability import Equilibrium, Linearization
    from rpgeom.dynamics.trajectory import Trajectory

__all__ = ["MetriplecticSystem", "Constraint", "parameter_symbols"]


@final
@dataclass(frozen=True, eq=False)
class MetriplecticSystem:
    """A metriplectic system built from geometry (see the module docstring).

    Parameters
    ----------
    name : str
        Identifier (also the prefix of generated C functions).
    poisson : PoissonStructure
    metric : Metric
    hamiltonian : sympy expression in ``poisson.coords`` and the parameters.
    entropy : sympy expression or None
        :math:`S`; ``None`` gives a purely Hamiltonian system.
    parameters : mapping name -> default value
        The order of this mapping is the order of the CasADi parameter vector ``p``.
    dissipation_scale : number or expression
        :math:`s > 0` multiplying :math:`(z^i, S)` (4 for the heavy top: the paper drops ¼).
    casimirs : mapping name -> expression, optional
        Casimirs to monitor (default: a basis of the polynomial Casimirs up to degree 2);
        those with :math:`(C,S)\\ne 0` are reported as driven, not conserved.
    state_constraints, parameter_constraints : sequences of Constraint
        Domains, e.g. :math:`\\Gamma\\cdot L > 0` for a logarithmic entropy, :math:`I_1 > 0`.
    blocks : mapping name -> state indices, optional
        Named blocks of the state, e.g. ``{"L": (0, 1, 2), "Gamma": (3, 4, 5)}``.
    controls : mapping name -> block name, optional
        Controls exported to C: ``{"torque": "L"}`` exports ``<name>_torque(L, Gamma, p)``, the
        dissipative part of the rate of that block (for the heavy top, the energy-conserving
        torque that aligns the body), one input per block.
    families : mapping name -> Family, optional
        Two-parameter families of initial states for the stability maps
        (:class:`rpgeom.dynamics.families.Family`).
    criteria : callable, optional
        Published stability criteria for the maps (:data:`rpgeom.dynamics.families.Criteria`).
    allow_non_casimir_entropy : bool
        Build it although S is not a Casimir (then not metriplectic); default: refuse.
    four_bracket : FourBracket, optional
        Use this 4-bracket (e.g. Kulkarni–Nomizu) instead of the metric's curvature.
    origin : Recipe, optional
        How it was built (:func:`rpgeom.systems.get`); pickled as it (:mod:`.recipe`).
    """

    name: str
    poisson: PoissonStructure
    metric: Metric
    hamiltonian: Any
    entropy: Any = None
    parameters: Mapping[str, float] = field(default_factory=dict)
    dissipation_scale: Any = 1
    casimirs: Mapping[str, Any] | None = None
    state_constraints: tuple[Constraint, ...] = ()
    parameter_constraints: tuple[Constraint, ...] = ()
    description: str = ""
    blocks: Mapping[str, Sequence[int]] = field(default_factory=dict)
    controls: Mapping[str, str] = field(default_factory=dict)
    families: Mapping[str, Family] = field(default_factory=dict)
    criteria: Criteria | None = None
    allow_non_casimir_entropy: bool = False
    four_bracket: FourBracket | None = None
    origin: Recipe | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        params = {str(k): parameter_number(str(k), v) for k, v in dict(self.parameters).items()}
        object.__setattr__(self, "parameters", params)
        names = {str(z) for z in self.poisson.coords}
        clash = names & set(params)
        if clash:
            raise ValueError(f"parameter names clash with state names: {sorted(clash)}")
        fix = canonicalizer(self.name, self.poisson.coords, list(params))
        object.__setattr__(self, "hamiltonian", fix(self.hamiltonian, "the Hamiltonian"))
        if self.entropy is not None:
            object.__setattr__(self, "entropy", fix(self.entropy, "the entropy"))
        object.__setattr__(self, "dissipation_scale", fix(self.dissipation_scale, "the scale"))
        cas = self.casimirs
        if cas is None:
            cas = {f"C{i + 1}": c for i, c in enumerate(self.poisson.casimirs(2))}
        object.__setattr__(self, "casimirs", {k: fix(v, f"Casimir {k}") for k, v in cas.items()})
        for kind in ("state_constraints", "parameter_constraints"):
            object.__setattr__(self, kind, tuple(Constraint(fix(c.expression, c.description),
                                                            c.description)
                                                 for c in getattr(self, kind)))
        if self.metric.dim != self.poisson.dim:
            raise ValueError(f"metric dimension {self.metric.dim} != state dimension "
                             f"{self.poisson.dim}")
        object.__setattr__(self, "blocks", check_blocks(self.blocks, self.poisson.dim))
        object.__setattr__(self, "controls", check_controls(self.controls, self.blocks, self))
        object.__setattr__(self, "families", dict(self.families))
        self.check_parameters(params)
        adm.admit(self)

    @property
    def admissibility(self) -> adm.Admissibility:
        """The verdict of :func:`rpgeom.dynamics.admissibility.decide` (at construction)."""
        return adm.decide(self)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # Cached sympy/CasADi objects do not pickle: ship the recipe and values, or the fields.
        if self.origin is not None and self.origin.importable:
            return rebuild, (self.origin, dict(self.parameters))
        declared = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "origin"}
        return _from_fields, (declared,)

    def with_origin(self, origin: Recipe | None) -> MetriplecticSystem:
        """A copy that records how it was built (see :mod:`rpgeom.dynamics.recipe`)."""
        return self._copy(origin=origin)

    # -- names and parameters --------------------------------------------------------
    @property
    def coords(self) -> tuple[sympy.Symbol, ...]:
        return self.poisson.coords

    @property
    def dim(self) -> int:
        return self.poisson.dim

    @property
    def state_names(self) -> list[str]:
        return [str(z) for z in self.coords]

    @property
    def parameter_names(self) -> list[str]:
        """Order of the CasADi parameter vector ``p``."""
        return list(self.parameters)

    @property
    def parameter_vector(self) -> np.ndarray:
        return np.array([self.parameters[n] for n in self.parameter_names], dtype=float)

    @cached_property
    def parameter_symbols(self) -> tuple[sympy.Symbol, ...]:
        return parameter_symbols(self.parameter_names)

    def with_parameters(self, **values: float) -> MetriplecticSystem:
        """A copy with other parameter values (unknown names are refused)."""
        return self._copy(parameters=updated_parameters(self.name, self.parameters, values))

    def _copy(self, **changes: Any) -> MetriplecticSystem:
        other = replace(self, casimirs=self.casimirs, **changes)
        # Every cached property (exact equations, CasADi functions) takes the parameters as
        # symbols, never their values, so it is shared rather than derived again.
        for key, value in self.__dict__.items():
            if isinstance(getattr(type(self), key, None), cached_property):
                other.__dict__[key] = value
        return other

    def check_parameters(self, values: Mapping[str, float]) -> None:
        """Refuse non-finite values and values violating the parameter constraints."""
        check_parameter_values(self, values)

    def check_state(self, z: Sequence[float] | np.ndarray) -> np.ndarray:
        """Validate a state: length, finiteness, domain constraints. Returns it as an array."""
        return check_state_values(self, z)

    # -- exact derivation --------------------------------------------------------------
    @cached_property
    def connection(self) -> ContravariantLeviCivita:
        return ContravariantLeviCivita(self.poisson, self.metric)

    @cached_property
    def bracket(self) -> MetriplecticBracket:
        """The metriplectic bracket :math:`(F,G) = (F,H;G,H)` (without the scale)."""
        return MetriplecticBracket(self.four_bracket or self.connection.curvature(),
                                   self.hamiltonian)

    @cached_property
    def dissipation_matrix(self) -> sympy.Matrix:
        """:math:`s\\,M^{ik}` (symmetric), so the dissipative part is :math:`s M \\nabla S`."""
        return (self.dissipation_scale * self.bracket.matrix()).applyfunc(sympy.factor)

    def _grad(self, f: sympy.Expr) -> list[sympy.Expr]:
        return [sympy.diff(f, z) for z in self.coords]

    @cached_property
    def hamiltonian_field(self) -> list[sympy.Expr]:
        """:math:`J^{ij}\\partial_j H`."""
        return self.poisson.hamiltonian_vector_field(self.hamiltonian)

    @cached_property
    def dissipative_field(self) -> list[sympy.Expr]:
        """:math:`s\\,M^{ik}\\partial_k S` (zero without an entropy)."""
        if self.entropy is None:
            return [sympy.Integer(0)] * self.dim
        m = self.dissipation_matrix
        ds = self._grad(self.entropy)
        return [sympy.factor(sympy.cancel(sum((m[i, k] * ds[k] for k in range(self.dim)),
                                              sympy.Integer(0)))) for i in range(self.dim)]

    @cached_property
    def equations(self) -> list[sympy.Expr]:
        """Right-hand sides :math:`\\dot z^i`, exact."""
        return [sympy.expand(a) + b for a, b in
                zip(self.hamiltonian_field, self.dissipative_field, strict=True)]

    @cached_property
    def entropy_production(self) -> sympy.Expr:
        """:math:`\\dot S = s\\,(S, S) = s\\,M^{ik}\\partial_iS\\,\\partial_kS`."""
        return adm.entropy_production(self)

    @cached_property
    def conserved(self) -> dict[str, sympy.Expr]:
        """Invariants the flow keeps: H and every Casimir with :math:`(C, S) = 0` exactly."""
        out = {"H": self.hamiltonian}
        for name, c in (self.casimirs or {}).items():
            dc = self._grad(c)
            rate = sum((dc[i] * f for i, f in enumerate(self.dissipative_field)), sympy.Integer(0))
            if is_zero(rate):
                out[name] = c
        return out

    @cached_property
    def driven(self) -> dict[str, sympy.Expr]:
        """Casimirs the dissipation changes (e.g. the entropy's argument)."""
        return {k: v for k, v in (self.casimirs or {}).items() if k not in self.conserved}

    def latex(self) -> str:
        """The equations of motion, a LaTeX ``align`` environment (a notebook shows it)."""
        eqs = [sympy.latex(sympy.collect(f, self.parameter_symbols)) for f in self.equations]
        rows = [rf"\dot{{{sympy.latex(z)}}} &= {e}" for z, e in zip(self.coords, eqs, strict=True)]
        return "\\begin{align}\n" + " \\\\\n".join(rows) + "\n\\end{align}"

    _repr_latex_ = latex  # Jupyter's hook: the notebook displays the equations of motion

    @cached_property
    def source_hash(self) -> str:
        """sha256 of the exact symbolic system (J, g, H, S, scale, parameter names)."""
        parts = [sympy.srepr(self.poisson.matrix()), sympy.srepr(self.metric.matrix()),
                 sympy.srepr(self.hamiltonian), sympy.srepr(self.entropy),
                 sympy.srepr(self.dissipation_scale), ",".join(self.parameter_names),
                 ",".join(self.state_names), repr(self.four_bracket and sorted(
                     self.four_bracket.components().items()))]
        return hashlib.sha256("\n".join(parts).encode()).hexdigest()

    # -- CasADi ------------------------------------------------------------------------------
    @cached_property
    def sx_symbols(self) -> tuple[ca.SX, ca.SX, dict[sympy.Symbol, ca.SX]]:
        """The CasADi symbols ``(z, p, table)`` of every function, ``table`` mapping sympy -> SX."""
        return sxf.symbols(self)

    @cached_property
    def rhs(self) -> ca.Function:
        """``rhs(z, p) -> zdot``: :attr:`equations`, structured (:mod:`.structured`)."""
        return sxf.field(self, "rhs", "HD", "zdot")

    @cached_property
    def jac(self) -> ca.Function:
        """``rhs_jacobian(z, p) -> d zdot / d z`` (dense)."""
        return sxf.jacobian(self, self.rhs, "rhs_jacobian", "dzdot_dz")

    @cached_property
    def hamiltonian_field_function(self) -> ca.Function:
        """``(z, p) -> zdot_H``: :attr:`hamiltonian_field` as a CasADi function."""
        return sxf.field(self, "hamiltonian_field", "H", "zdot_H")

    @cached_property
    def dissipative_field_function(self) -> ca.Function:
        """``(z, p) -> zdot_D``: :attr:`dissipative_field` as a CasADi function."""
        return sxf.field(self, "dissipative_field", "D", "zdot_D")

    @cached_property
    def invariant_names(self) -> list[str]:
        """Names of the outputs of :attr:`invariants`: H, S, then every monitored Casimir."""
        return ["H", "S", *(k for k in (self.casimirs or {}))]

    @cached_property
    def invariants(self) -> ca.Function:
        """``invariants(z, p) -> (H, S, C_1, ...)`` (S = 0 without an entropy)."""
        return sxf.invariants(self)

    @cached_property
    def conserved_function(self) -> ca.Function:
        """``(z, p) -> (I_1, ..., I_m)``: the conserved invariants (order of :attr:`conserved`)."""
        return sxf.conserved(self)

    @cached_property
    def conserved_jacobian(self) -> ca.Function:
        """``(z, p) -> dI/dz`` (dense, one row per conserved invariant)."""
        return sxf.jacobian(self, self.conserved_function, "conserved_jacobian", "dI_dz")

    @cached_property
    def constraint_functions(self) -> list[ca.Function]:
        """``c(z, p)`` of each state constraint (the state is inside where all are > 0)."""
        return [sxf.from_expressions(self, f"constraint{i}", [c.expression], "value")
                for i, c in enumerate(self.state_constraints)]

    def vector_field(self, z: Sequence[float] | np.ndarray,
                     params: Mapping[str, float] | None = None) -> np.ndarray:
        """Numeric :math:`\\dot z` at the current (or given) parameters."""
        p = self.with_parameters(**params).parameter_vector if params else self.parameter_vector
        return np.asarray(self.rhs(self.check_state(z), p)).reshape(-1)

    def evaluate_invariants(self, z: Sequence[float] | np.ndarray) -> dict[str, float]:
        vals = self.invariants(np.asarray(z, float), self.parameter_vector)
        return {n: float(v) for n, v in zip(self.invariant_names, vals, strict=True)}

    # -- dynamics (delegated) -------------------------------------------------------------
    def simulate(self, z0: Sequence[float] | np.ndarray, t_final: float,
                 solver: Any = None, **options: Any) -> Trajectory:
        """Integrate from ``z0``, monitoring S; see :func:`rpgeom.dynamics.integrate.simulate`."""
        return integrate.simulate(self, z0, t_final, solver, **options)

    def relax(self, z0: Sequence[float] | np.ndarray, **options: Any) -> Equilibrium:
        return stability.relax(self, z0, **options)  # see dynamics.stability.relax

    def linearize(self, z_eq: Sequence[float] | np.ndarray, **options: Any) -> Linearization:
        return stability.linearize(self, z_eq, **options)  # see dynamics.stability.linearize

    def certify(self, z_eq: Sequence[Any], **options: Any) -> certificate.Certificate:
        return certificate.certify(self, z_eq, **options)  # see dynamics.certificate

    def basin(self, z_eq: Sequence[Any]) -> Basin:
        return basin.basin(self, z_eq)  # see dynamics.basin

    def stability_criterion(self, family: Any, **options: Any) -> criterion.Criterion:
        return criterion.stability_criterion(self, family, **options)  # see dynamics.criterion

    def step_functions(self, **options: Any) -> dict[str, ca.Function]:
        return export.step_functions(self, **options)  # see dynamics.export

    def control_function(self, name: str) -> ca.Function:
        return export.control_function(self, name)  # see dynamics.export

    def export_functions(self, **options: Any) -> dict[str, ca.Function]:
        return export.export_functions(self, **options)  # see dynamics.export

    def codegen(self, out_dir: Any, **options: Any) -> list[Any]:
        """Write ``<name>.c``, ``<name>.h``, ``manifest.json``: the options are those of
        :func:`rpgeom.dynamics.export.export_system` (``target``, ``precision``, ``bake``,
        ``force``, ``allow_indefinite``, ...); the C API is in :mod:`rpgeom.compile.c_api`."""
        return export.export_system(self, out_dir, **options)


def _from_fields(declared: dict[str, Any]) -> MetriplecticSystem:
    """Unpickle a system without a recipe: construct it again from its declared fields."""
    return MetriplecticSystem(**declared)
