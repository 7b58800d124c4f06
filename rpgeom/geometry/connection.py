r"""Contravariant connections :math:`D_{dz^i} dz^j = \Gamma^{ij}_k\, dz^k`.

The contravariant Levi-Civita connection of a Poisson tensor :math:`J` and a
cometric :math:`g` is the unique torsion-free, metric-compatible one. From the
Koszul formula, with :math:`[dz^i, dz^j] = dJ^{ij}`:

.. math::
   2\,\Gamma^{ij}_b g^{bm} = J^{ia}\partial_a g^{jm} - J^{ma}\partial_a g^{ij}
   + J^{ja}\partial_a g^{mi} + g^{am}\partial_a J^{ij} - g^{ai}\partial_a J^{jm}
   + g^{aj}\partial_a J^{mi}.

Torsion-free: :math:`\Gamma^{ij}_k - \Gamma^{ji}_k = \partial_k J^{ij}`. Metric compatible:
:math:`J^{ia}\partial_a g^{jk} = g^{ka}\Gamma^{ij}_a + g^{ja}\Gamma^{ik}_a` (the source paper
misprints :math:`\partial/\partial z^j` here). For a Lie–Poisson :math:`J^{ij} = c^{ij}_a z^a` and
a constant metric :math:`\Gamma` is constant,
:math:`\Gamma^{ij}_l = \tfrac12(c^{ij}_l - g^{ai}c^{jm}_a g_{ml} + g^{aj}c^{mi}_a g_{ml})`,
which for :math:`g=\delta` is :math:`\tfrac12(c^{ij}_l - c^{jl}_i + c^{li}_j)`;
it is computed exactly on sparse integer arrays (:mod:`rpgeom.core.sparse_rational`).

Which exact backend evaluates the formulas is decided once per connection
(:func:`rpgeom.geometry.backend.select_backend`); the formulas themselves are written once,
in :mod:`rpgeom.geometry.tensor_formulas`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Literal, final, overload

import numpy as np
import sympy

from rpgeom.core import display
from rpgeom.core.checks import CheckResult
from rpgeom.core.sparse_rational import SparseRational
from rpgeom.geometry import tensor_formulas as tf
from rpgeom.geometry.backend import TensorBackend, select_backend
from rpgeom.geometry.exact_cost import check_exact_work, christoffel_work, curvature_work
from rpgeom.geometry.metric import Metric
from rpgeom.geometry.operator_curvature import OperatorCurvature
from rpgeom.geometry.poisson import PoissonStructure
from rpgeom.geometry.tensor_curvature import TensorCurvature

__all__ = ["ContravariantConnection", "ContravariantLeviCivita"]


class ContravariantConnection(ABC):
    """A contravariant connection on a Poisson manifold, by its symbols :math:`\\Gamma^{ij}_k`.

    Subclasses provide ``poisson``, ``metric`` (may be ``None`` for a connection
    without a metric) and the one abstract method :meth:`christoffel_array`; everything
    else (the covariant derivative, the identity checks, the curvature) is derived.

    Optional hooks: :meth:`allows_sparse_backend` (return ``True`` if the symbols are
    constant rationals, so that the exact sparse backend may be used when the Poisson
    structure and the metric allow it) and :meth:`christoffel_in` (compute Γ directly in a
    backend instead of converting :meth:`christoffel_array`).
    """

    poisson: PoissonStructure
    metric: Metric | None

    @abstractmethod
    def christoffel_array(self) -> np.ndarray:
        """Object array ``G[i, j, k]`` :math:`= \\Gamma^{ij}_k` of canonical sympy expressions."""

    def allows_sparse_backend(self) -> bool:
        """Whether Γ may be held as an exact sparse constant tensor (default: no)."""
        return False

    def christoffel_in(self, backend: TensorBackend) -> Any:
        """:math:`\\Gamma` in ``backend`` (default: converts :meth:`christoffel_array`)."""
        return backend.from_array(self.christoffel_array())

    # -- the exact backend, chosen once ---------------------------------------------------
    @cached_property
    def _tensors(self) -> tf.ExactTensors:
        backend = select_backend(self.poisson, self.metric, sparse=self.allows_sparse_backend())
        return tf.ExactTensors(backend, self.christoffel_in)

    @property
    def backend(self) -> TensorBackend:
        """The exact backend evaluating this connection's formulas (sparse or symbolic)."""
        return self._tensors.backend

    def exact(self, quantity: str) -> Any:
        """An exact tensor (``"christoffel"``, ``"endomorphism"``, ``"lowered"``,
        ``"derivative"``) in :attr:`backend`.

        On the sparse backend the estimated work is checked first (:meth:`check_exact_work`).
        Its numbers never overflow (int64, then arbitrary-precision integers); only a flat
        index range that int64 cannot hold would raise :class:`OverflowError`, and then
        every quantity is recomputed in the symbolic backend (decided here, once).

        Raises
        ------
        rpgeom.core.limits.ExactWorkBudgetError
            If the estimate is above ``max_exact_work`` (``RPGEOM_MAX_EXACT_WORK``).
        """
        self.check_exact_work(quantity)
        try:
            t = getattr(self._tensors, quantity)
            # a sparse tensor's sums are lazy: add them up here, where an overflow can still
            # switch the backend (the reduction is cached on the tensor)
            return t.reduced if isinstance(t, SparseRational) else t
        except OverflowError:
            if not self._tensors.backend.sparse:
                raise
        self._fall_back()
        return getattr(self._tensors, quantity)

    def check_exact_work(self, quantity: str, per_component: int = 0) -> int:
        """Refuse the exact ``quantity`` (and what it needs) before starting it if its
        estimated cost (:mod:`rpgeom.geometry.exact_cost`) is above ``max_exact_work``.

        Γ is built first when a curvature is asked for (its own cost checked): the
        curvature's estimate is read from Γ's pattern. Nothing is checked on the
        symbolic backend or for a quantity already computed. ``per_component``: operations
        a caller will spend on each curvature component (printing, serialising), added to
        the estimate over the bound on their number. Returns the estimate checked (0 when
        nothing was).
        """
        tensors = self._tensors
        b = tensors.backend
        if not b.sparse or quantity in vars(tensors) or self.metric is None:
            return 0
        dj = b.poisson_derivative()
        if "christoffel" not in vars(tensors):
            work = christoffel_work(dj, b.metric(), b.inverse_metric())
            check_exact_work("christoffel", work, self.dim)
            if quantity == "christoffel":
                return work
        gam = tensors.christoffel
        work = curvature_work(quantity, gam, dj, b.metric(), per_component)
        check_exact_work(quantity, work, self.dim)
        return work

    def evaluate(self, quantity: str, fn: Callable[[Any, TensorBackend], Any]) -> Any:
        """``fn(tensor, backend)`` of the exact ``quantity``, with the same overflow rule as
        :meth:`exact` for whatever ``fn`` computes from the tensor (a residual, a sum): an
        integer overflow there also switches every quantity to the symbolic backend, and
        ``fn`` is evaluated again in it."""
        t = self.exact(quantity)
        try:
            return fn(t, self.backend)
        except OverflowError:
            if not self.backend.sparse:
                raise
        self._fall_back()
        return fn(self.exact(quantity), self.backend)

    def _fall_back(self) -> None:
        fallback = select_backend(self.poisson, self.metric, sparse=False)
        self.__dict__["_tensors"] = tf.ExactTensors(fallback, self.christoffel_in)

    def _check(self, name: str, formula: str, residual: Any) -> CheckResult:
        return CheckResult(name, self.backend.components(residual), formula)

    # -- derived -----------------------------------------------------------------------
    @property
    def dim(self) -> int:
        return self.poisson.dim

    def christoffel(self) -> sympy.Array:
        """:math:`\\Gamma^{ij}_k` as a rank-3 sympy Array, index order ``[i, j, k]``."""
        return sympy.Array(self.christoffel_array().tolist())

    def covariant_derivative(self, alpha: Any, beta: Any) -> list[sympy.Expr]:
        r"""The covariant derivative of ``beta`` along ``alpha``.

        :math:`D_\alpha\beta = \alpha_i (J^{ib}\partial_b\beta_k + \beta_j\Gamma^{ij}_k)\,dz^k`.
        """
        n = self.dim
        j = self.poisson.matrix()
        g = self.christoffel_array()
        z = self.poisson.coords
        out = []
        for k in range(n):
            e = sympy.Integer(0)
            for i in range(n):
                if alpha[i] == 0:
                    continue
                e += alpha[i] * sum((j[i, b] * sympy.diff(beta[k], z[b]) for b in range(n)),
                                    sympy.Integer(0))
                e += alpha[i] * sum((beta[jj] * g[i, jj, k] for jj in range(n)), sympy.Integer(0))
            out.append(sympy.cancel(sympy.expand(e)))
        return out

    def check_torsion_free(self) -> CheckResult:
        """Residual :math:`T^{ij}_k = \\Gamma^{ij}_k - \\Gamma^{ji}_k - \\partial_k J^{ij}`."""
        return self.evaluate("christoffel", lambda gam, b: self._check(
            "torsion-free", "Gamma^{ij}_k - Gamma^{ji}_k - d_k J^{ij}", tf.torsion(b, gam)))

    def check_metric_compatibility(self) -> CheckResult:
        r"""Residual :math:`J^{ia}\partial_a g^{jk} - g^{ka}\Gamma^{ij}_a - g^{ja}\Gamma^{ik}_a`."""
        if self.metric is None:
            raise ValueError("this connection has no metric to be compatible with")
        return self.evaluate("christoffel", lambda gam, b: self._check(
            "metric compatibility", "J^{ia} d_a g^{jk} - g^{ka} Gamma^{ij}_a - g^{ja} Gamma^{ik}_a",
            tf.metric_incompatibility(b, gam)))

    @property
    def is_levi_civita(self) -> bool:
        """Whether this is the contravariant Levi-Civita connection of its poisson and metric."""
        return False

    @overload
    def curvature(self, kind: Literal["tensor"] = "tensor") -> TensorCurvature: ...

    @overload
    def curvature(self, kind: Literal["operator"]) -> OperatorCurvature: ...

    def curvature(self, kind: str = "tensor") -> TensorCurvature | OperatorCurvature:
        r"""The curvature of this connection: the one entry point.

        Parameters
        ----------
        kind : {"tensor", "operator"}
            ``"tensor"`` (default): the exact curvature tensors (:class:`TensorCurvature`:
            sympy/rational components, identity checks). ``"operator"``: the matrix-free
            :class:`OperatorCurvature` (floats, :math:`O(\mathrm{nnz}\,C)` per evaluation,
            no Γ or R arrays); it needs the Levi-Civita connection of a Lie–Poisson structure
            with rational structure constants and a constant metric.
        """
        if kind == "tensor":
            return TensorCurvature(self)
        if kind == "operator":
            return OperatorCurvature.from_connection(self)
        raise ValueError(f"unknown curvature kind {kind!r} (kinds: 'tensor', 'operator')")

    def _repr_latex_(self) -> str:
        r"""The nonzero Christoffel symbols :math:`\Gamma^{ij}_k` (1-based indices)."""
        gamma = self.christoffel()
        n = self.dim
        nonzero = {(i, j, k): gamma[i, j, k] for i in range(n) for j in range(n)
                   for k in range(n) if gamma[i, j, k] != 0}
        return display.latex_components(r"\Gamma", nonzero, upper=2,
                                        title=f"{type(self).__name__}, dimension {n}")


@final
@dataclass(frozen=True, eq=False)
class ContravariantLeviCivita(ContravariantConnection):
    """The contravariant Levi-Civita connection of ``poisson`` and ``metric`` (Koszul formula).

    Parameters
    ----------
    poisson : PoissonStructure
    metric : Metric
        A cometric of the same dimension (pseudo-metrics allowed).
    fast : bool
        Use the exact sparse constant-tensor backend where it applies (Lie–Poisson with a
        constant rational metric). ``False`` forces the general symbolic backend
        (used to cross-check the two).
    """

    poisson: PoissonStructure
    metric: Metric
    fast: bool = True

    def __post_init__(self) -> None:
        if self.metric.dim != self.poisson.dim:
            raise ValueError(f"metric has dimension {self.metric.dim}, Poisson structure "
                             f"{self.poisson.dim}")
        coords = tuple(self.poisson.coords)
        own = tuple(getattr(self.metric, "coords", ()) or ())
        if own and own != coords:
            raise ValueError(f"metric field is written in the coordinates {own}, the Poisson "
                             f"structure in {coords}: they must be the same symbols")
        names = {str(z): z for z in coords}
        for sym in self.metric.free_symbols():
            if str(sym) in names and sym != names[str(sym)]:
                # same name, other assumptions: sympy would treat it as a constant
                raise ValueError(f"metric uses a symbol {sym} that is not the Poisson "
                                 f"structure's coordinate {sym} (different sympy assumptions); "
                                 "build the metric from poisson.coords")

    @property
    def uses_fast_path(self) -> bool:
        """True when the sparse exact backend holds the tensors (Lie–Poisson, constant
        rational metric, no integer overflow)."""
        self.exact("christoffel")  # an overflow switches the backend here
        return self.backend.sparse

    @property
    def is_levi_civita(self) -> bool:
        return True

    def allows_sparse_backend(self) -> bool:
        return self.fast


    def christoffel_in(self, backend: TensorBackend) -> Any:
        return tf.koszul_christoffel(backend)

    def christoffel_array(self) -> np.ndarray:
        return self._dense

    @cached_property
    def _dense(self) -> np.ndarray:
        n = self.dim
        gam = self.exact("christoffel")  # before reading the backend: an overflow switches it
        return self.backend.to_array(gam, (n, n, n))
