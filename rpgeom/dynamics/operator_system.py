r"""A metriplectic system on a large matrix Lie algebra, through the operator curvature.

:class:`OperatorSystem` is the Lie–Poisson system
:math:`\dot z = J\nabla H + s\,M\nabla S` of :class:`rpgeom.MetriplecticSystem` on
:math:`\mathfrak g^*` of a skew-Hermitian matrix family (so(N), su(N), u(N)) with a constant
metric operator (:mod:`rpgeom.geometry.metric_operator`), a quadratic Hamiltonian
:math:`H(z) = \tfrac12 z^TAz` and an entropy :math:`S = \varphi(C)` of the trace-form Casimir
:math:`C = \tfrac12\langle M, M\rangle_F`, where :math:`M = \sum_k (z_k/g_k)E_k` is the state as
a matrix (dual coordinates :math:`z_k = \langle M, E_k\rangle_F`,
:mod:`rpgeom.algebras.matrix_family`). Nothing is derived with sympy: the field is the formula
of :mod:`rpgeom.geometry.operator_curvature` evaluated as a CasADi MX graph of matrix products
(:mod:`rpgeom.dynamics.operator_graph`), :math:`O(N^3)` per evaluation, so so(30) (dim 435)
and su(N) are in reach. It offers every attribute of
:class:`rpgeom.dynamics.model.NumericModel`, so it enters the same doors.

Conventions
-----------
* State: the dual coordinates ``z`` (``dim``), names the basis names; :meth:`to_matrix`
  gives :math:`M`. Parameters: ``p`` in the order of ``parameters``.
* :math:`\nabla H = Az` (covector coordinates), the element :math:`DH = \sum_k (Az)_kE_k`;
  :math:`DC = M`, so :math:`DS = \varphi'(C)\,M` and the dissipative part is
  :math:`s\,\varphi'(C)\,(-\sharp R(DH, M)DH)`; :math:`J^{ij} = \mathrm{sign}\,C^{ij}_kz^k`.
* CasADi: the matrix products are MX functions of ``z`` alone (``never_inline``,
  :mod:`.operator_functions`); ``rhs`` and ``invariants`` are SX functions calling them (the
  doors ask for ``rhs.sx_in()``; an SX integrator step holds the call, not the :math:`O(N^3)`
  scalar graph, and generated C keeps the products as loops); ``jac`` is MX.
* Invariants: ``H``, ``S``, then ``c<k>`` :math:`= \mathrm{tr}\,W^k`, :math:`W = -iM`, for
  ``k`` in ``casimir_orders`` (default (2, 4, 6) for so, (2, 3, 4) for su and u;
  :math:`c_2 = |M|_F^2 = 2C`).

Conserved or driven
-------------------
The rule (:attr:`OperatorSystem.conserved`): H is conserved always
(:math:`M\nabla H = 0` by the antisymmetry of the 4-bracket in its last pair). Without
dissipation (no entropy, or :math:`\varphi' \equiv 0`) every Casimir is conserved too. With it,
no Casimir is listed: :math:`c_2 = 2C` is S's own argument, :math:`\dot S = \varphi'(C)\dot C
= s\,(S, S)`, so C moves wherever S does; the other :math:`c_k` are driven in general,
:math:`\dot c_k = s\,(c_k, S) = s\,R(dc_k, dH, dS, dH) \ne 0` (already for the trace form,
where it is :math:`\tfrac s4\langle[Dc_k, DH], [DS, DH]\rangle`). :meth:`invariant_rates`
computes the rates at given states (the tests show them nonzero).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from typing import TYPE_CHECKING, Any, ClassVar, cast, final

import casadi as ca
import numpy as np
import sympy

from rpgeom.compile.identifiers import check_system_names
from rpgeom.dynamics import admissibility as adm
from rpgeom.dynamics import integrate
from rpgeom.dynamics.declarations import (
    canonicalizer,
    check_parameter_values,
    check_state_values,
    parameter_symbols,
    updated_parameters,
)
from rpgeom.dynamics.operator_functions import OperatorFunctions, entropy_samples
from rpgeom.dynamics.operator_graph import CASIMIR, SKEW_HERMITIAN_FAMILIES, GraphOperations
from rpgeom.geometry.metric_operator import (
    BasisWeight,
    CoordinateMetric,
    MetricOperator,
    TraceForm,
)
from rpgeom.geometry.operator_curvature import OperatorCurvature

if TYPE_CHECKING:
    from rpgeom.dynamics.families import Criteria, Family
    from rpgeom.dynamics.trajectory import Trajectory

__all__ = ["OperatorSystem", "DEFAULT_CASIMIR_ORDERS"]

#: The Casimirs :math:`c_k = \mathrm{tr}\,W^k` monitored by default, per family (the odd
#: ones vanish identically on so(N)).
DEFAULT_CASIMIR_ORDERS = {"so": (2, 4, 6), "su": (2, 3, 4), "u": (2, 3, 4)}


def _representation(algebra: Any) -> Any:
    rep = algebra if hasattr(algebra, "to_matrix") else getattr(algebra, "representation", None)
    if rep is None or getattr(rep, "family", None) not in SKEW_HERMITIAN_FAMILIES:
        raise ValueError("OperatorSystem needs a matrix family algebra of skew-Hermitian "
                         f"matrices ({', '.join(SKEW_HERMITIAN_FAMILIES)}), e.g. "
                         "rpgeom.algebras.get('so', n=30): there the trace form is "
                         f"ad-invariant and C = 1/2 <M, M>_F is a Casimir; got {algebra!r}")
    return rep


def _quadratic_form(a: Any, dim: int) -> np.ndarray:
    """``A`` of :math:`H = \\tfrac12 z^TAz` as a read-only ``(dim,)`` or ``(dim, dim)`` array."""
    try:
        arr = np.array(a, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"the Hamiltonian must be an array A of H = 1/2 z^T A z: {exc}") \
            from None
    if arr.shape not in ((dim,), (dim, dim)):
        raise ValueError(f"the Hamiltonian A has shape {arr.shape}: expected ({dim},) "
                         f"(weights, H = 1/2 sum a_k z_k^2) or ({dim}, {dim})")
    if not np.all(np.isfinite(arr)):
        raise ValueError("the Hamiltonian A has non-finite entries")
    if arr.ndim == 2 and np.abs(arr - arr.T).max() > 1e-12 * max(np.abs(arr).max(), 1e-300):
        raise ValueError("the Hamiltonian matrix A is not symmetric")
    arr.setflags(write=False)
    return arr


@final
@dataclass(frozen=True, eq=False)
class OperatorSystem:
    r"""A metriplectic Lie–Poisson system on a skew-Hermitian matrix algebra (module docstring).

    Parameters
    ----------
    name : str
    algebra : LieAlgebra or MatrixRepresentation
        A matrix family of skew-Hermitian matrices, e.g. ``rpgeom.algebras.get("so", n=30)``.
    metric : MetricOperator
        Constant metric (:class:`~rpgeom.TraceForm`, :class:`~rpgeom.BasisWeight`, ...).
    hamiltonian : array_like
        :math:`A` of :math:`H = \tfrac12 z^TAz`: ``(dim,)`` weights :math:`a_k`
        (:math:`H = \tfrac12\sum a_kz_k^2`; a Manakov-type rigid body has
        :math:`a_k = 1/I_k`) or a symmetric ``(dim, dim)`` array.
    entropy : str, sympy expression or None
        :math:`S = \varphi(C)` in the symbol ``C`` (:math:`\tfrac12\langle M,M\rangle_F`) and
        the parameters; default ``"-C"``; None: a Hamiltonian system.
    parameters : mapping name -> value
        The order is that of the CasADi parameter vector ``p``.
    dissipation_scale : number, str or sympy expression
        :math:`s > 0`, in the parameters (refused if not positive).
    sign : int
        The Lie–Poisson sign (``LiePoisson``'s default -1).
    casimir_orders : tuple of int, optional
        The :math:`c_k` to monitor (:data:`DEFAULT_CASIMIR_ORDERS`).
    families, criteria : optional
        Hooks of the stability maps (:mod:`rpgeom.dynamics.families`).
    description : str
    """

    name: str
    algebra: Any
    metric: MetricOperator
    hamiltonian: Any
    entropy: Any = "-C"
    parameters: Mapping[str, float] = field(default_factory=dict)
    dissipation_scale: Any = 1
    sign: int = -1
    casimir_orders: tuple[int, ...] | None = None
    families: Mapping[str, Family] = field(default_factory=dict)
    criteria: Criteria | None = None
    description: str = ""
    #: No domain: :math:`\varphi(C)` is taken as defined on the whole state space.
    state_constraints: ClassVar[tuple[Any, ...]] = ()
    parameter_constraints: ClassVar[tuple[Any, ...]] = ()

    def __post_init__(self) -> None:
        rep = _representation(self.algebra)
        if not isinstance(self.metric, MetricOperator):
            raise TypeError(f"metric must be a MetricOperator, got {type(self.metric).__name__}")
        self.metric.check(rep)
        object.__setattr__(self, "hamiltonian", _quadratic_form(self.hamiltonian, rep.dim))
        params = {str(k): float(v) for k, v in dict(self.parameters).items()}
        object.__setattr__(self, "parameters", params)
        fix = canonicalizer(self.name, (CASIMIR,), list(params))
        if self.entropy is not None:
            object.__setattr__(self, "entropy", fix(self.entropy, "the entropy"))
        object.__setattr__(self, "dissipation_scale", fix(self.dissipation_scale, "the scale"))
        if CASIMIR in sympy.sympify(self.dissipation_scale).free_symbols:
            raise ValueError("the dissipation scale may depend on the parameters only, not on C")
        orders = self.casimir_orders or DEFAULT_CASIMIR_ORDERS[rep.family]
        orders = tuple(int(k) for k in orders)
        if any(k < 1 for k in orders) or len(set(orders)) != len(orders):
            raise ValueError(f"casimir_orders must be distinct integers >= 1, got {orders}")
        if rep.family == "so" and any(k % 2 for k in orders):
            raise ValueError(f"casimir_orders {orders}: tr W^k vanishes identically on so(N) "
                             "for odd k; give even orders")
        object.__setattr__(self, "casimir_orders", orders)
        object.__setattr__(self, "families", dict(self.families))
        check_system_names(self.name, list(rep.basis_names), list(params),
                           [f"c{k}" for k in orders], [], [])
        if self.sign not in (1, -1):
            raise ValueError(f"the Lie–Poisson sign must be +1 or -1, got {self.sign!r}")
        self.check_parameters(params)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # the CasADi functions do not pickle: construct the system again from its fields
        return _from_fields, ({f.name: getattr(self, f.name) for f in fields(self)},)

    # -- names and parameters -------------------------------------------------------------
    @property
    def representation(self) -> Any:
        return _representation(self.algebra)

    @property
    def dim(self) -> int:
        return int(self.representation.dim)

    @property
    def state_names(self) -> list[str]:
        return list(self.representation.basis_names)

    @property
    def parameter_names(self) -> list[str]:
        return list(self.parameters)

    @property
    def parameter_vector(self) -> np.ndarray:
        return np.array([self.parameters[n] for n in self.parameter_names], dtype=float)

    @cached_property
    def parameter_symbols(self) -> tuple[sympy.Symbol, ...]:
        return parameter_symbols(self.parameter_names)

    def with_parameters(self, **values: float) -> OperatorSystem:
        """A copy with other parameter values (unknown names are refused); the CasADi
        functions take ``p`` as an input, so they are shared, not built again."""
        other = replace(self, parameters=updated_parameters(self.name, self.parameters,
                                                            values))
        self.functions  # noqa: B018  (built here once, so that every copy shares it)
        for key, value in self.__dict__.items():
            if key != "admissibility" and isinstance(getattr(type(self), key, None),
                                                     cached_property):
                other.__dict__[key] = value
        return other

    def check_parameters(self, values: Mapping[str, float]) -> None:
        """Refuse non-finite values and a dissipation scale that is not positive there."""
        # the declaration helpers (and simulate) are annotated for MetriplecticSystem but read
        # only attributes this class has (names, parameters, constraints, rhs, ...)
        check_parameter_values(cast(Any, self), values)
        subs = dict(zip(self.parameter_symbols, [values[n] for n in self.parameter_names],
                        strict=True))
        s = sympy.sympify(self.dissipation_scale).subs(subs)
        if s.free_symbols or not s.is_positive:
            raise ValueError(f"system {self.name!r}: the dissipation scale must be positive, "
                             f"got {self.dissipation_scale} = {s} (a negative scale makes the "
                             "entropy decrease)")

    def check_state(self, z: Sequence[float] | np.ndarray) -> np.ndarray:
        """Validate a state (length, finiteness); return it as an array."""
        return check_state_values(cast(Any, self), z)

    # -- the geometry ------------------------------------------------------------------------
    @cached_property
    def curvature(self) -> OperatorCurvature:
        """The numeric (numpy) operator curvature of the same algebra, metric and sign."""
        return OperatorCurvature.for_matrices(self.representation, self.metric, self.sign)

    @cached_property
    def graph_curvature(self) -> OperatorCurvature:
        """The same formulas over CasADi MX (:class:`~.operator_graph.GraphOperations`)."""
        return OperatorCurvature(GraphOperations(self.representation, self.metric, self.sign))

    @cached_property
    def dissipative(self) -> bool:
        """Whether there is a dissipative part at all (an entropy with :math:`\\varphi' \\ne 0`)."""
        return self.entropy is not None and sympy.diff(self.entropy, CASIMIR) != 0

    @cached_property
    def functions(self) -> OperatorFunctions:
        """The CasADi functions (:class:`~.operator_functions.OperatorFunctions`)."""
        return OperatorFunctions(self)

    @cached_property
    def source_hash(self) -> str:
        """sha256 of the algebra, sign, metric (kind and numbers), A, S, scale and names."""
        rep, metric = self.representation, self.metric
        h = hashlib.sha256()
        for part in ("OperatorSystem", rep.family, str(rep.n), str(self.sign),
                     type(metric).__name__, metric.describe(),
                     sympy.srepr(self.entropy), sympy.srepr(self.dissipation_scale),
                     ",".join(self.parameter_names), repr(self.casimir_orders)):
            h.update(part.encode() + b"\n")
        if isinstance(metric, BasisWeight):
            h.update(np.ascontiguousarray(metric.weights).tobytes())
        elif isinstance(metric, CoordinateMetric):
            h.update(np.ascontiguousarray(metric.g).tobytes())
        elif not isinstance(metric, TraceForm):  # a user operator: what it does, numerically
            h.update(np.ascontiguousarray(metric.cometric(rep)).tobytes())
        h.update(str(self.hamiltonian.shape).encode() + self.hamiltonian.tobytes())
        return h.hexdigest()

    # -- the numeric model (NumericModel) ------------------------------------------------------
    @property
    def rhs(self) -> ca.Function:
        return self.functions.rhs  # rhs(z, p) -> zdot

    @property
    def jac(self) -> ca.Function:
        return self.functions.jac  # rhs_jacobian(z, p) -> d zdot / dz, dense

    @property
    def rhs_graph(self) -> ca.Function:
        """The field as one MX function of ``(z, p)`` (``rhs`` is the same, in SX)."""
        return self.functions.rhs_graph

    @property
    def sx_symbols(self) -> tuple[ca.SX, ca.SX, dict[Any, ca.SX]]:
        """``(z, p, {})``: the SX inputs of ``rhs`` (no sympy table: nothing is sympy here)."""
        z, p = self.rhs.sx_in()
        return z, p, {}

    @property
    def invariant_names(self) -> list[str]:
        return ["H", "S", *(f"c{k}" for k in self.casimir_orders or ())]

    @property
    def invariants(self) -> ca.Function:
        """``invariants(z, p) -> (H, S, c_k, ...)`` (S = 0 without an entropy)."""
        return self.functions.invariants

    @cached_property
    def conserved(self) -> dict[str, str]:
        """The invariants the flow keeps, by the rule of the module docstring."""
        out = {"H": "1/2 z^T A z"}
        if not self.dissipative:
            out.update({f"c{k}": f"tr W^{k}" for k in self.casimir_orders or ()})
        return out

    @property
    def driven(self) -> dict[str, str]:
        """The monitored Casimirs the dissipation changes."""
        return {f"c{k}": f"tr W^{k}" for k in self.casimir_orders or ()
                if f"c{k}" not in self.conserved}

    @property
    def conserved_function(self) -> ca.Function:
        return self.functions.conserved

    @property
    def conserved_jacobian(self) -> ca.Function:
        return self.functions.conserved_jacobian

    @property
    def constraint_functions(self) -> list[ca.Function]:
        return []

    @cached_property
    def admissibility(self) -> adm.Admissibility:
        """:meth:`OperatorCurvature.dissipation_verdict` as an
        :class:`~rpgeom.dynamics.admissibility.Admissibility`, with the smallest entropy
        production over seeded random states as evidence (a warning if it is negative)."""
        names = tuple(self.state_names)
        if not self.dissipative:
            return adm.Admissibility(adm.CERTIFIED, "no dissipation: a Hamiltonian system",
                                     True, state_names=names)
        verdict = self.curvature.dissipation_verdict()
        rates, scale = entropy_samples(self)
        low = float(rates.min())
        warnings: tuple[str, ...] = ()
        if low < -1e-9 * scale:
            warnings = (f"dS/dt = {low:.3g} < 0 at a sampled state (rate scale {scale:.3g}): "
                        "the metriplectic form is not semi-definite there",)
        return adm.Admissibility(verdict.verdict, verdict.reason, True, warnings=warnings,
                                 evidence={"samples": int(rates.size),
                                           "min_entropy_rate": low}, state_names=names)

    # -- numpy conveniences ---------------------------------------------------------------------
    def to_matrix(self, z: Any) -> np.ndarray:
        """The state as the matrix :math:`M` (``(..., N, N)``)."""
        return np.asarray(self.representation.dual_to_matrix(z))

    def from_matrix(self, m: Any) -> np.ndarray:
        """The dual coordinates of matrices :math:`M` of the algebra."""
        return np.asarray(self.representation.dual_from_matrix(m), dtype=float)

    def vector_field(self, z: Sequence[float] | np.ndarray,
                     params: Mapping[str, float] | None = None) -> np.ndarray:
        """Numeric :math:`\\dot z` at the current (or given) parameters."""
        p = self.with_parameters(**params).parameter_vector if params else self.parameter_vector
        return np.asarray(self.rhs(self.check_state(z), p)).reshape(-1)

    def evaluate_invariants(self, z: Sequence[float] | np.ndarray) -> dict[str, float]:
        vals = self.invariants(self.check_state(z), self.parameter_vector)
        return {n: float(v) for n, v in zip(self.invariant_names, vals, strict=True)}

    def invariant_rates(self, z: Sequence[float] | np.ndarray) -> dict[str, float]:
        """:math:`\\dot I = \\nabla I\\cdot f` of every invariant at ``z`` (one forward sweep)."""
        vals = self.functions.rates(self.check_state(z), self.parameter_vector)
        return {n: float(v) for n, v in zip(self.invariant_names, np.asarray(vals).reshape(-1),
                                            strict=True)}

    def simulate(self, z0: Sequence[float] | np.ndarray, t_final: float,
                 **options: Any) -> Trajectory:
        """Integrate from ``z0``, monitoring S; see :func:`rpgeom.dynamics.integrate.simulate`."""
        return adm.monitor_entropy(integrate.simulate(cast(Any, self), z0, t_final, **options))


def _from_fields(declared: dict[str, Any]) -> OperatorSystem:
    """Unpickle: construct the system again from its declared fields."""
    return OperatorSystem(**declared)
