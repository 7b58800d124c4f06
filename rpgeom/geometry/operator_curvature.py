r"""The operator (matrix-free) curvature: Γ, R(α, β)γ and the metriplectic field as brackets.

For a Lie–Poisson structure :math:`J^{ij} = c^{ij}_k z^k` with :math:`c = \mathrm{sign}\,C`
(:math:`[e_i, e_j] = C^{ij}_k e_k`) and a constant metric, Γ and R are constant, and for
constant covectors :math:`a, b \in \mathfrak g` the Koszul formula of
:mod:`rpgeom.geometry.connection` contracted with :math:`a_ib_j` is

.. math::
   \Gamma(a, b) = D_a b = \tfrac{\mathrm{sign}}{2}\Big([a, b]
   - \flat\,\mathrm{coad}(b, \sharp a) - \flat\,\mathrm{coad}(a, \sharp b)\Big),

with :math:`\mathrm{coad}(b, \mu)_m = \mu([b, e_m]) = C^{jm}_p b_j\mu_p`, :math:`\sharp` the
cometric :math:`g^{ij}` and :math:`\flat` its inverse; since
:math:`\flat\,\mathrm{coad}(b, \sharp a) = \mathrm{ad}_b^\dagger a` (the g-adjoint), this is
Arnold's :math:`D_a b = \mathrm{sign}\,(\tfrac12[a,b] - \tfrac12\mathrm{ad}_b^\dagger a
- \tfrac12\mathrm{ad}_a^\dagger b)`, the Levi-Civita connection of the left-invariant metric.
The derivative terms of R vanish, and with the Koszul bracket of constant covectors
:math:`[a, b]_J = \mathrm{sign}\,[a, b]`,

.. math::
   R(a, b)c = \Gamma(a, \Gamma(b, c)) - \Gamma(b, \Gamma(a, c)) - \Gamma(\mathrm{sign}\,[a, b], c).

The metriplectic field needs one action only: with the pair symmetry of the Levi-Civita
curvature (antisymmetries and the first Bianchi identity),

.. math::
   R^{ijkl}u_j w_k u_l = g(R(dz^i, u)u, w) = g(R(w, u)u, dz^i) = -\big(g^\sharp R(u, w)u\big)^i .

These three formulas are written once, here, over the primitives of
:class:`~rpgeom.geometry.lie_operations.LieOperations`; its two backends evaluate them by
bincounts over the structure constants (:math:`O(\mathrm{nnz}\,C)`) or by matrix products
(:math:`O(N^3)`, nothing of size :math:`\dim^2`).

**Bi-invariant metrics.** If :math:`g([x,a],b) + g(a,[x,b]) = 0` then
:math:`\mathrm{ad}_b^\dagger = -\mathrm{ad}_b`, the two coadjoint terms cancel and
:math:`D_a b = \tfrac{\mathrm{sign}}{2}[a, b]`; by the Jacobi identity
:math:`R(a,b)c = \tfrac14[a,[b,c]] - \tfrac14[b,[a,c]] - \tfrac12[[a,b],c] = -\tfrac14[[a,b],c]`,
so the field is the double bracket :math:`\tfrac14 g^\sharp[[dH, dS], dH]`,
:math:`(a, b; a, b) = \tfrac14|[a,b]|^2` and :math:`\dot S = \tfrac{s}{4}|[dH, dS]|^2 \ge 0`.
:meth:`OperatorCurvature.dissipation_verdict` uses it, and for so, su, u with a metric
certified bi-invariant (the trace form; equal basis weights) the numeric field is this double
bracket; otherwise those families take the general formula in one product per commutator
(:mod:`rpgeom.geometry.skew_field`, ten products instead of twenty). ``field_elements`` (and
every other backend) keeps the formulas above, written once; the tests compare the two.

Numbers are floats; the exact tensors
(:class:`~rpgeom.geometry.tensor_curvature.TensorCurvature`) remain the reference and the
tests compare the two.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property
from typing import TYPE_CHECKING, Any, final

import numpy as np
import sympy

from rpgeom.algebras.lie_algebra import LieAlgebra
from rpgeom.core.limits import limits
from rpgeom.core.verdict import CERTIFIED, UNDECIDED, Verdict
from rpgeom.geometry.curvature import Curvature
from rpgeom.geometry.lie_operations import (
    LieOperations,
    MatrixOperations,
    StructureConstantOperations,
)
from rpgeom.geometry.metric import ConstantMetric, EuclideanMetric, Metric
from rpgeom.geometry.metric_operator import MetricOperator, TraceForm
from rpgeom.geometry.poisson import LiePoisson
from rpgeom.geometry.skew_field import SkewField

if TYPE_CHECKING:
    from rpgeom.geometry.connection import ContravariantConnection

__all__ = ["OperatorCurvature", "DissipationVerdict"]


@final
@dataclass(frozen=True)
class DissipationVerdict:
    """Whether the metriplectic form is positive semi-definite for every H.

    ``verdict`` is :data:`~rpgeom.core.verdict.CERTIFIED` or
    :data:`~rpgeom.core.verdict.UNDECIDED` (the one vocabulary, :mod:`rpgeom.core.verdict`);
    ``reason`` says why.
    """

    verdict: Verdict
    reason: str


@final
@dataclass(frozen=True, eq=False)
class OperatorCurvature(Curvature):
    """Matrix-free curvature of the contravariant Levi-Civita connection (Lie–Poisson, constant g).

    Build it from a connection with ``connection.curvature("operator")`` (which calls
    :meth:`from_connection`), or without an exact connection, for algebras too large for
    one, with :meth:`for_algebra` (structure constants) or :meth:`for_matrices` (a matrix
    representation).

    Parameters
    ----------
    operations : LieOperations
        The backend evaluating the algebra primitives.
    connection : ContravariantConnection, optional
        The exact connection this curvature was built from; ``None`` when built by
        :meth:`for_algebra` or :meth:`for_matrices` (``ContravariantLeviCivita(curv.poisson,
        curv.metric)`` then builds the exact one, for dimensions up to the limit
        ``max_exact_curvature_dim`` of :mod:`rpgeom.core.limits`).
    """

    operations: LieOperations
    connection: ContravariantConnection | None = None

    # -- construction --------------------------------------------------------------------
    @classmethod
    def from_connection(cls, connection: ContravariantConnection) -> OperatorCurvature:
        """From a Levi-Civita connection of a rational Lie–Poisson structure and a constant
        numeric metric."""
        poisson = connection.poisson
        if not connection.is_levi_civita:
            raise ValueError("the operator curvature needs the contravariant Levi-Civita "
                             "connection (its Γ is the Koszul formula)")
        if not isinstance(poisson, LiePoisson) or not poisson.algebra.exact_rational():
            raise ValueError("the operator curvature needs a Lie–Poisson structure with "
                             "numeric (rational) structure constants")
        metric = connection.metric
        g = None
        if metric is not None and not isinstance(metric, EuclideanMetric):
            if not metric.is_constant():
                raise ValueError("the operator curvature needs a constant metric")
            g = np.array(metric.matrix().evalf(), dtype=float)
        ops = StructureConstantOperations(poisson.algebra, int(poisson.sign), g)
        return cls(ops, connection)

    @classmethod
    def for_algebra(cls, algebra: LieAlgebra, cometric: Any = None,
                    sign: int = -1) -> OperatorCurvature:
        """Structure-constant backend for ``algebra`` with a float cometric (None: Euclidean)."""
        return cls(StructureConstantOperations(algebra, sign, cometric))

    @classmethod
    def for_matrices(cls, representation: Any, metric: MetricOperator | None = None,
                     sign: int = -1) -> OperatorCurvature:
        """Matrix backend: ``representation`` a ``MatrixRepresentation`` (or an algebra
        carrying one as ``.representation``), ``metric`` a
        :class:`~rpgeom.geometry.metric_operator.MetricOperator` (default the trace form)."""
        if not hasattr(representation, "to_matrix") and hasattr(representation,
                                                                 "representation"):
            representation = representation.representation
        return cls(MatrixOperations(representation, TraceForm() if metric is None else metric,
                                    sign))

    # -- the formulas, written once --------------------------------------------------------
    def _gamma(self, a: Any, b: Any, sa: Any = None, sb: Any = None, ab: Any = None) -> Any:
        """Γ(a, b); ``sa``, ``sb`` are ♯a, ♯b when already known, ``ab`` the bracket term
        (``[a, b]`` unless a caller folds a bracket of its own into it)."""
        ops = self.operations
        sa = ops.sharp(a) if sa is None else sa
        if b is a:  # Γ(a, a) = -sign ♭coad(a, ♯a): [a, a] = 0 and the two adjoint terms agree
            return -ops.sign * ops.flat(ops.coad(a, sa))
        sb = ops.sharp(b) if sb is None else sb
        ab = ops.bracket(a, b) if ab is None else ab
        # flat is linear: one solve for both adjoint terms
        return (0.5 * ops.sign) * (ab - ops.flat(ops.coad(b, sa) + ops.coad(a, sb)))

    def _action(self, a: Any, b: Any, c: Any) -> Any:
        ops, gam = self.operations, self._gamma
        sa, sb, sc = ops.sharp(a), ops.sharp(b), ops.sharp(c)
        return (gam(a, gam(b, c, sb, sc), sa) - gam(b, gam(a, c, sa, sc), sb)
                - gam(ops.sign * ops.bracket(a, b), c, None, sc))

    def _field(self, h: Any, s: Any) -> Any:
        r"""The dual element :math:`-\sharp R(h, s)h`.

        :math:`R(h,s)h = \Gamma(h, x) - \Gamma(s, \Gamma(h, h)) - \Gamma(w, h)` with
        :math:`x = \Gamma(s, h)`, :math:`w = \mathrm{sign}[h, s]`; torsion-freeness,
        :math:`\Gamma(h, w) - \Gamma(w, h) = \mathrm{sign}[h, w]`, merges the first and the
        last term: :math:`\Gamma(h, x) - \Gamma(w, h) = \Gamma(h, x - w) + \mathrm{sign}[h, w]`
        (four Γ instead of five, and [h, s] is formed once). The bracket term of
        :math:`\Gamma(h, x - w)` absorbs :math:`\mathrm{sign}[h, w]`:
        :math:`\tfrac12[h, x - w] + [h, w] = \tfrac12[h, x + w]` (one commutator less).
        """
        ops, gam, sign = self.operations, self._gamma, self.operations.sign
        sh, ss = ops.sharp(h), ops.sharp(s)
        hs = ops.bracket(h, s)
        w = sign * hs
        x = gam(s, h, ss, sh, -hs)
        y = gam(h, h, sh)
        r = gam(h, x - w, sh, None, ops.bracket(h, x + w)) - gam(s, y, ss)
        return -ops.sharp(r)

    @cached_property
    def _skew(self) -> SkewField | None:
        # so, su, u with a metric keeping the algebra: one product per commutator, the
        # double bracket for a certified bi-invariant metric (rpgeom.geometry.skew_field)
        ops = self.operations
        if not isinstance(ops, MatrixOperations):
            return None
        return SkewField.of(ops.representation, ops.metric, ops.sign)

    def _numeric_field(self, h: np.ndarray, s: np.ndarray, checked: bool = False) -> Any:
        """``_field`` for numeric matrices: the skew-Hermitian form where it applies
        (``checked``: the inputs are known elements of the algebra)."""
        fast = self._skew
        if fast is not None and (checked or fast.accepts(h, s)):
            return fast(h, s)
        return self._field(h, s)

    def _hamiltonian(self, z: Any, dh: Any) -> Any:
        # J^{ij} h_j = sign C^{ij}_k z^k h_j = -sign coad(h, z)_i
        return -self.operations.sign * self.operations.coad(dh, z)

    # -- coordinate level (the Curvature ABC) ------------------------------------------------
    @property
    def dim(self) -> int:
        return self.operations.dim

    def _element(self, x: Any, name: str = "covector") -> Any:
        a = np.asarray(x, dtype=float).reshape(-1)
        if a.size != self.dim:
            raise ValueError(f"{name} has {a.size} entries, the algebra dimension is {self.dim}")
        return self.operations.element(a)

    def sharp(self, alpha: Any) -> np.ndarray:
        ops = self.operations
        return ops.dual_coordinates(ops.sharp(self._element(alpha)))

    def koszul(self, a: Any, b: Any) -> np.ndarray:
        """:math:`[a, b]_J = \\mathrm{sign}\\,[a, b]`, i.e. :math:`c^{ij}_k a_i b_j`, shape
        ``(n,)``."""
        ops = self.operations
        return ops.sign * ops.coordinates(ops.bracket(self._element(a), self._element(b)))

    def christoffel(self, a: Any, b: Any) -> np.ndarray:
        """:math:`D_a b = \\Gamma^{ij}_l a_i b_j` (constant covectors), shape ``(n,)``."""
        return self.operations.coordinates(self._gamma(self._element(a), self._element(b)))

    def action(self, alpha: Any, beta: Any, gamma: Any) -> np.ndarray:
        """:math:`R(\\alpha, \\beta)\\gamma` for constant covectors, shape ``(n,)``."""
        a, b, c = (self._element(x) for x in (alpha, beta, gamma))
        return self.operations.coordinates(self._action(a, b, c))

    def metriplectic_field(self, dh: Any, ds: Any) -> np.ndarray:
        """:math:`R^{ijkl}\\partial_jH\\,\\partial_kS\\,\\partial_lH = -(g^\\sharp R(dH, dS)dH)^i`.

        One action instead of ``n`` (pair symmetry; see the module docstring).
        """
        h, s = self._element(dh, "dH"), self._element(ds, "dS")
        # elements built from coordinates are in the algebra: no skewness check
        return self.operations.dual_coordinates(self._numeric_field(h, s, checked=True))

    def hamiltonian_field(self, z: Any, dh: Any) -> np.ndarray:
        """:math:`J^{ij}\\partial_j H = c^{ij}_k z^k\\,\\partial_jH`."""
        ops = self.operations
        zz = np.asarray(z, dtype=float).reshape(-1)
        if zz.size != self.dim:
            raise ValueError(f"z has {zz.size} entries, the algebra dimension is {self.dim}")
        return ops.dual_coordinates(self._hamiltonian(ops.dual(zz), self._element(dh, "dH")))

    def vector_field(self, z: Any, dh: Any, ds: Any, scale: float = 1.0) -> np.ndarray:
        """:math:`\\dot z = J\\nabla H + s\\,M\\nabla S` from the numeric gradients at ``z``."""
        return self.hamiltonian_field(z, dh) + scale * self.metriplectic_field(dh, ds)

    def field_elements(self, z: Any, dh: Any, ds: Any) -> tuple[Any, Any]:
        r"""``(J∇H, -♯R(dH, dS)dH)`` as dual elements of the backend, from its own dual
        element ``z`` and elements ``dh``, ``ds``, nothing converted or checked: a backend
        with symbolic elements (:mod:`rpgeom.dynamics.operator_graph`) gets these formulas
        as a graph."""
        return self._hamiltonian(z, dh), self._field(dh, ds)

    # -- matrix level -----------------------------------------------------------------------
    def _matrices(self, *xs: Any) -> list[np.ndarray]:
        ops = self.operations
        if not isinstance(ops, MatrixOperations):
            raise TypeError("the *_matrix methods need the matrix backend "
                            "(OperatorCurvature.for_matrices)")
        n = int(ops.representation.n)
        out = [np.asarray(x) for x in xs]
        for x in out:
            if x.shape[-2:] != (n, n):
                raise ValueError(f"expected ({n}, {n}) matrices of the algebra (or a batch "
                                 f"(..., {n}, {n})), got shape {x.shape}")
        return out

    def christoffel_matrix(self, a: Any, b: Any) -> np.ndarray:
        """:math:`D_A B` for matrices ``A``, ``B`` of the algebra, an ``(N, N)`` matrix.

        The ``*_matrix`` methods also take batches ``(..., N, N)`` (broadcast like ``@``).
        """
        return np.asarray(self._gamma(*self._matrices(a, b)))

    def action_matrix(self, a: Any, b: Any, c: Any) -> np.ndarray:
        """:math:`R(A, B)C`, an ``(N, N)`` matrix of the algebra."""
        return np.asarray(self._action(*self._matrices(a, b, c)))

    def metriplectic_field_matrix(self, dh: Any, ds: Any, in_algebra: bool = False) -> np.ndarray:
        """The dual matrix M (Frobenius-identified, :math:`z_k = \\langle M, E_k\\rangle_F`)
        of :math:`-g^\\sharp R(DH, DS)DH`.

        For so, su, u the one-product form of :mod:`rpgeom.geometry.skew_field` is used when
        both matrices are skew-Hermitian (checked to 1e-10 relative, O(N^2)); ``in_algebra``
        true: the caller vouches that they are elements of the algebra, the check is skipped.
        """
        h, s = self._matrices(dh, ds)
        return np.asarray(self._numeric_field(h, s, checked=in_algebra))

    def vector_field_matrix(self, z: Any, dh: Any, ds: Any, scale: float = 1.0) -> np.ndarray:
        """The dual matrix of :math:`J\\nabla H + s\\,M\\nabla S` at the dual matrix ``Z``."""
        zz, h, s = self._matrices(z, dh, ds)
        return np.asarray(self._hamiltonian(zz, h) + scale * self._numeric_field(h, s))

    # -- admissibility ----------------------------------------------------------------------
    def dissipation_verdict(self) -> DissipationVerdict:
        r"""Whether :math:`(F, G) = (F, H; G, H)` is positive semi-definite for every H.

        ``"certified"`` when the metric is bi-invariant and positive-definite: then
        :math:`R(a,b)c = -\tfrac14[[a,b],c]` and :math:`K(a, b) = \tfrac14|[a,b]|^2/\mathrm{area}
        \ge 0` (module docstring). Otherwise ``"undecided"``: for a small algebra the exact
        :math:`LDL^T` certificate of :mod:`rpgeom.dynamics.admissibility` decides it.
        """
        ops = self.operations
        positive = ops.metric_is_positive()
        if ops.metric_is_bi_invariant() and positive:
            return DissipationVerdict(CERTIFIED, (
                f"the metric is bi-invariant ({ops.bi_invariance_reason()}) and positive-"
                "definite: R(a,b)c = -1/4 [[a,b],c], so K(a,b) = 1/4 |[a,b]|^2 / area >= 0 and "
                "the metriplectic form (F,H;F,H) = 1/4 |[dF,dH]|^2 is positive semi-definite"))
        why = ("the metric is not bi-invariant" if positive else
               "the metric is not known to be positive-definite")
        return DissipationVerdict(UNDECIDED, (
            f"{why}; the sign of the sectional curvature is not decided here: for a small "
            "algebra the exact LDL^T certificate of rpgeom.dynamics.admissibility decides it"))

    # -- the exact side (small dimensions) ------------------------------------------------
    def _budget(self, what: str) -> None:
        # the largest dimension for which the exact Lie-Poisson structure and metric are built
        most = limits().max_exact_curvature_dim
        if self.dim > most:
            raise ValueError(f"the exact {what} of a dimension-{self.dim} algebra is not built: "
                             f"above the budget max_exact_curvature_dim = {most} "
                             "(RPGEOM_MAX_EXACT_CURVATURE_DIM)")

    @cached_property
    def poisson(self) -> LiePoisson:
        """The exact Lie–Poisson structure (``source``'s, else built; small dims only)."""
        if self.connection is not None and isinstance(self.connection.poisson, LiePoisson):
            return self.connection.poisson
        self._budget("Lie–Poisson structure")
        ops = self.operations
        if isinstance(ops, StructureConstantOperations):
            return LiePoisson(ops.algebra, sign=ops.sign)
        assert isinstance(ops, MatrixOperations)
        rep = ops.representation
        c = rep.structure_constants()
        table = {(int(i), int(j), int(k)): sympy.Rational(int(p), int(q))
                 for i, j, k, p, q in zip(c.i, c.j, c.k, c.numerator, c.denominator,
                                          strict=True)}
        algebra = LieAlgebra(table, basis=rep.basis_names, name=f"{rep.family}({rep.n})",
                             dim=rep.dim)
        return LiePoisson(algebra, sign=ops.sign)

    @property
    def metric(self) -> Metric:
        if self.connection is not None and self.connection.metric is not None:
            return self.connection.metric
        return self._exact_metric

    @cached_property
    def _exact_metric(self) -> Metric:
        self._budget("metric")
        g = self.operations.cometric()
        # float entries of a rational cometric read back exactly (checked to rounding)
        exact = sympy.Matrix(g.shape[0], g.shape[1], lambda i, j: sympy.Rational(
            Fraction(float(g[i, j])).limit_denominator(10**9)))
        if np.abs(np.array(exact, dtype=float) - g).max() > 1e-12 * max(np.abs(g).max(), 1):
            raise ValueError("the cometric is not rational to rounding: no exact metric")
        return ConstantMetric(exact)

    @property
    def coords(self) -> tuple[sympy.Symbol, ...]:
        return tuple(self.poisson.coords)

