r"""Curvature of a contravariant connection: the abstract concept and its conventions.

Conventions (stated once here and in ``docs/conventions``)
----------------------------------------------------------
Endomorphism (the standard definition):

.. math::
   R(\alpha,\beta)\gamma = D_\alpha D_\beta\gamma - D_\beta D_\alpha\gamma
   - D_{[\alpha,\beta]}\gamma, \qquad R(dz^i, dz^j)\,dz^k = R^{ijk}_l\, dz^l,

.. math::
   R^{ijk}_l = J^{ib}\partial_b\Gamma^{jk}_l - J^{jb}\partial_b\Gamma^{ik}_l
   + \Gamma^{jk}_a\Gamma^{ia}_l - \Gamma^{ik}_a\Gamma^{ja}_l - \partial_a J^{ij}\,\Gamma^{ak}_l .

4-bracket tensor (rpgeom's convention, chosen so that the source paper's stated values hold):

.. math::
   R^{ijkl} := g(R(dz^i,dz^j)dz^l, dz^k) = R^{ijl}_a\, g^{ak}, \qquad
   (F,K;G,N) = R^{ijkl}\,\partial_i F\,\partial_j K\,\partial_k G\,\partial_l N .

This is minus the literal lowering :math:`g(R(dF,dK)dG, dN)`; with it, so3 with the
Euclidean metric has :math:`R^{ijkl} = \tfrac14(\delta^{ik}\delta^{jl}-\delta^{il}\delta^{jk})`
(:math:`R^{1212} = +\tfrac14`) and :math:`(F,K;F,K)` is sectional-curvature-like.

Invariants (the standard Riemannian signs, read on covectors; the round sphere is positive):

.. math::
   K(\alpha,\beta) = \frac{(\alpha,\beta;\alpha,\beta)}{g(\alpha,\alpha)g(\beta,\beta)
   - g(\alpha,\beta)^2}, \qquad
   \mathrm{Ric}^{jk} = R^{ijk}_i = g_{il}R^{ijlk}, \qquad
   \mathrm{scal} = g_{jk}\,\mathrm{Ric}^{jk},

so :math:`\mathrm{Ric}(\beta,\beta) = \sum_a K(\epsilon_a,\beta)\,g(\beta,\beta)` over a
g-orthonormal basis :math:`\epsilon_a` of covectors orthogonal to β. so3 with the Euclidean
metric: :math:`K = \tfrac14`, :math:`\mathrm{Ric} = \tfrac12 g`, :math:`\mathrm{scal} = \tfrac32`.

Implementations: :class:`~rpgeom.geometry.tensor_curvature.TensorCurvature` (the exact
tensors: components, orbits, identities, :math:`DR`) and
:class:`~rpgeom.geometry.operator_curvature.OperatorCurvature` (matrix-free, in floats,
for Lie–Poisson structures with a constant metric).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy

if TYPE_CHECKING:
    from rpgeom.geometry.connection import ContravariantConnection
    from rpgeom.geometry.metric import Metric

__all__ = ["Curvature", "canonical_index", "generic_independent_components"]

Index4 = tuple[int, int, int, int]


def canonical_index(idx: Index4) -> tuple[Index4, int]:
    """Orbit representative of ``(i, j, k, l)`` under the 4-tensor symmetries, and the sign.

    The symmetries are :math:`R^{ijkl} = -R^{jikl} = -R^{ijlk} = R^{klij}`; the
    representative has :math:`i<j`, :math:`k<l` and :math:`(i,j) \\le (k,l)`, and
    ``R[idx] == sign * R[representative]`` whenever the symmetries hold.
    """
    i, j, k, l = idx
    sign = 1
    if i > j:
        i, j, sign = j, i, -sign
    if k > l:
        k, l, sign = l, k, -sign
    if (i, j) > (k, l):
        i, j, k, l = k, l, i, j
    return (i, j, k, l), sign


def generic_independent_components(n: int) -> int:
    """Independent components of an algebraic curvature tensor in dimension n: n²(n²-1)/12."""
    return n * n * (n * n - 1) // 12


def _vector(x: Any) -> np.ndarray:
    a = np.asarray(x)
    return a if a.dtype.kind in "fc" else np.asarray(x, dtype=object)


class Curvature(ABC):
    r"""The curvature of a contravariant connection, known through its action on covectors.

    The one abstract method is :meth:`action`, :math:`(\alpha, \beta, \gamma) \mapsto
    R(\alpha, \beta)\gamma` with the standard definition
    :math:`R(\alpha,\beta)\gamma = D_\alpha D_\beta\gamma - D_\beta D_\alpha\gamma
    - D_{[\alpha,\beta]}\gamma`, i.e. :math:`(R(\alpha,\beta)\gamma)_l =
    R^{ijk}_l\,\alpha_i\beta_j\gamma_k`. The 4-bracket, the metriplectic matrix and field
    and the sectional curvature are derived from it here, in rpgeom's 4-bracket convention
    :math:`R^{ijkl} = R^{ijl}_a g^{ak} = g(R(dz^i, dz^j)dz^l, dz^k)`, so
    :math:`(\alpha,\beta;\gamma,\delta) = g(R(\alpha,\beta)\delta, \gamma)` and so3 with
    the Euclidean metric has :math:`R^{1212} = +\tfrac14`.

    Covectors are sequences of length ``n``: exact sympy entries (results are object
    arrays of sympy expressions) or floats (results are float arrays).

    The derived methods use only :meth:`action`, :attr:`Curvature.dim` and :meth:`sharp` (and,
    for the exact Ricci and scalar curvature, :attr:`metric`). Their defaults read ``connection``,
    the connection the curvature was built from (its ``dim`` and ``metric``), which
    :class:`~rpgeom.geometry.tensor_curvature.TensorCurvature` always holds; an
    implementation that may hold none (``connection = None``: the matrix backend of
    :class:`~rpgeom.geometry.operator_curvature.OperatorCurvature`) overrides ``dim``,
    ``sharp`` and ``metric``. Optional hook: :meth:`metriplectic_field` (one action
    instead of ``n``). Get a curvature from a connection with
    :meth:`ContravariantConnection.curvature
    <rpgeom.geometry.connection.ContravariantConnection.curvature>` (``kind="tensor"`` or
    ``"operator"``).
    """

    #: The connection this curvature was built from, or None (matrix backends).
    connection: ContravariantConnection | None

    @abstractmethod
    def action(self, alpha: Any, beta: Any, gamma: Any) -> np.ndarray:
        r""":math:`R(\alpha,\beta)\gamma`, shape ``(n,)``, for covectors of shape ``(n,)``."""

    # -- derived -----------------------------------------------------------------------
    def _source(self) -> ContravariantConnection:
        if self.connection is None:
            raise ValueError(f"this {type(self).__name__} was built without a connection")
        return self.connection

    @property
    def dim(self) -> int:
        """The dimension n (default: the connection's)."""
        return self._source().dim

    @property
    def coords(self) -> tuple[sympy.Symbol, ...]:
        return self._source().poisson.coords

    @property
    def metric(self) -> Metric:
        """The exact metric (default: the connection's)."""
        metric = self._source().metric
        if metric is None:
            raise ValueError("this curvature's connection has no metric")
        return metric

    @cached_property
    def _cometric(self) -> np.ndarray:
        return np.array(self.metric.matrix().tolist(), dtype=object)

    @cached_property
    def _cometric_float(self) -> np.ndarray:
        return np.array(self._cometric, dtype=float)

    def sharp(self, alpha: Any) -> np.ndarray:
        r""":math:`(g^\sharp\alpha)^i = g^{ij}\alpha_j`, shape ``(n,)`` (default: from
        :attr:`metric`, exact for sympy entries)."""
        a = _vector(alpha)
        if a.dtype.kind in "fc":
            return self._cometric_float @ a
        return np.array([sympy.expand(v) for v in self._cometric.dot(a)], dtype=object)

    def pairing(self, alpha: Any, beta: Any) -> Any:
        r""":math:`g(\alpha, \beta) = g^{ij}\alpha_i\beta_j`."""
        out = _vector(beta) @ self.sharp(alpha)
        return out if isinstance(out, float) else sympy.expand(out)

    def four_bracket(self, alpha: Any, beta: Any, gamma: Any, delta: Any) -> Any:
        r""":math:`(\alpha,\beta;\gamma,\delta) = R^{ijkl}\alpha_i\beta_j\gamma_k\delta_l
        = g(R(\alpha,\beta)\delta, \gamma)`."""
        return self.pairing(self.action(alpha, beta, delta), gamma)

    def sectional_curvature(self, alpha: Any, beta: Any) -> Any:
        r""":math:`K(\alpha,\beta) = (\alpha,\beta;\alpha,\beta) / (g(\alpha,\alpha)g(\beta,\beta)
        - g(\alpha,\beta)^2)`: positive for so3 with the Euclidean metric (:math:`\tfrac14`)."""
        area = (self.pairing(alpha, alpha) * self.pairing(beta, beta)
                - self.pairing(alpha, beta) ** 2)
        if area == 0:
            raise ValueError("the covectors span no plane (or a null plane of the metric)")
        value = self.four_bracket(alpha, beta, alpha, beta)
        return value / area if isinstance(area, float) else sympy.cancel(value / area)

    def ricci(self, beta: Any, gamma: Any) -> Any:
        r""":math:`\mathrm{Ric}(\beta,\gamma) = \mathrm{tr}(\alpha\mapsto R(\alpha,\beta)\gamma)
        = R^{ijk}_i\,\beta_j\gamma_k` (symmetric; :math:`\tfrac12 g` for so3, Euclidean)."""
        b = _vector(beta)
        numeric = b.dtype.kind in "fc"
        total: Any = 0.0 if numeric else sympy.Integer(0)
        for i in range(self.dim):
            e = np.zeros(self.dim, dtype=float if numeric else object)
            if not numeric:
                e[:] = sympy.Integer(0)
            e[i] = 1
            total += self.action(e, b, gamma)[i]
        return total if numeric else sympy.cancel(sympy.expand(total))

    def ricci_matrix(self) -> sympy.Matrix:
        r"""The exact contravariant Ricci tensor :math:`\mathrm{Ric}^{jk} = R^{ijk}_i
        = g_{il}R^{ijlk}`, an ``(n, n)`` sympy Matrix (on covectors: ``Ric(dz^j, dz^k)``).

        Milnor's principal Ricci curvature of a g-orthonormal covector :math:`\epsilon` is
        :math:`\mathrm{Ric}(\epsilon, \epsilon)`. Computed once per curvature object (a
        copy of the cached matrix is returned: sympy matrices are mutable).
        """
        return self._ricci.copy()

    @cached_property
    def _ricci(self) -> sympy.Matrix:
        n = self.dim
        unit = [np.array([sympy.Integer(int(a == b)) for a in range(n)], dtype=object)
                for b in range(n)]
        return sympy.Matrix(n, n, lambda j, k: self.ricci(unit[j], unit[k]))

    def scalar_curvature(self) -> Any:
        r"""The exact scalar curvature :math:`\mathrm{scal} = g_{jk}\,\mathrm{Ric}^{jk}`
        (:math:`g_{jk}` the inverse of the cometric); :math:`\tfrac32` for so3, Euclidean,
        twice the Gaussian curvature in dimension 2. Computed once per curvature object."""
        return self._scalar

    @cached_property
    def _scalar(self) -> Any:
        ric = self.ricci_matrix()
        inv = self.metric.inverse()
        n = self.dim
        return sympy.cancel(sum((inv[j, k] * ric[j, k] for j in range(n) for k in range(n)),
                                sympy.Integer(0)))

    def metriplectic_matrix(self, dh: Any) -> np.ndarray:
        r""":math:`M^{ik} = R^{ijkl}\partial_jH\,\partial_lH = (g^\sharp R(dz^i, dH)dH)^k`,
        shape ``(n, n)``, so :math:`(F, G) = M^{ik}F_iG_k`."""
        h = _vector(dh)
        rows = []
        for i in range(self.dim):
            e = np.zeros(self.dim, dtype=h.dtype)
            e[i] = 1
            rows.append(self.sharp(self.action(e, h, h)))
        return np.array(rows)

    def metriplectic_field(self, dh: Any, ds: Any) -> np.ndarray:
        r""":math:`M^{ik}\partial_kS = R^{ijkl}\partial_jH\,\partial_kS\,\partial_lH` (shape n)."""
        return self.metriplectic_matrix(dh) @ _vector(ds)

