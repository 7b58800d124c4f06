r"""The metriplectic field of a skew-Hermitian matrix family, one product per commutator.

For so(N), su(N) and u(N) every element and every (Frobenius-identified) dual element is
skew-Hermitian, :math:`A^\dagger = -A`. Then

* :math:`BA = (A^\dagger B^\dagger)^\dagger = (AB)^\dagger`, so a commutator is **one**
  product and an adjoint, :math:`[A, B] = AB - (AB)^\dagger`, and a sum of commutators
  :math:`\sum_k [A_k, B_k] = P - P^\dagger` with :math:`P = \sum_k A_kB_k`;
* :math:`\mathrm{coad}(b, \mu) = [b^\dagger, \mu] = [\mu, b]`.

With :math:`\sigma` the Lie–Poisson sign, :math:`\mathcal G` the metric operator
(:math:`\sharp`) and the Koszul form :math:`\Gamma(a, b) = \tfrac\sigma2([a, b]
- \mathcal G^{-1}([\mathcal Ga, b] + [\mathcal Gb, a]))` of
:mod:`rpgeom.geometry.operator_curvature`, the field :math:`-\mathcal G R(h, s)h` of that
module's ``_field`` (four Γ, [h, s] once) is, term by term,

.. math::
   a = [\mathcal Gs, h] + [\mathcal Gh, s],\quad b = [\mathcal Gh, h],\quad
   C = [h, s],\quad A = \mathcal G^{-1}a,\quad Y = \mathcal G^{-1}b:

   x = \Gamma(s, h) = -\tfrac\sigma2(C + A),\quad y = \Gamma(h, h) = -\sigma Y,\quad
   w = \sigma C,

and with :math:`R(h, s)h = \Gamma(h, x - w) + \sigma[h, w] - \Gamma(s, y)`,
:math:`\mathcal G(x - w) = -\tfrac\sigma2(3\mathcal GC + a)` and :math:`\mathcal Gy = -\sigma b`
(no solve), the last solve of the Γ meeting the final :math:`\mathcal G` (they cancel) and
:math:`\sigma^2 = 1`,

.. math::
   -\mathcal G R(h, s)h = \tfrac14\Big(\mathcal G\big([h, A - C] - 2[s, Y]\big)
   - [\mathcal Gh, A + 3C] - [3\mathcal GC + a, h] + 2[\mathcal Gs, Y] + 2[b, s]\Big).

Each bracketed sum is one :math:`P - P^\dagger`: ten products (five commutators' worth),
four applications of :math:`\mathcal G` and two solves, against twenty products, five
applications and four solves in the general form (the sign drops out, as it does from R).

**Certified bi-invariant metrics** (:class:`~rpgeom.geometry.metric_operator.TraceForm`, and
:class:`~rpgeom.geometry.metric_operator.BasisWeight` with equal weights, whose
bi-invariance is structural, not probed): :math:`R(a, b)c = -\tfrac14[[a, b], c]`
(docs/operator_curvature.rst, "The bi-invariant reduction"), and the field is the double
bracket :math:`\tfrac14\mathcal G[[h, s], h]`, two products. A user's claim
(``CallableMetric(bi_invariant=True)``) or a numerical probe does not select it.

The identities hold on the algebra only; :meth:`SkewField.accepts` tells the caller whether
given matrices are skew-Hermitian (to 1e-10 relative), else it uses the general form.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, final

import numpy as np

from rpgeom.geometry.metric_operator import (
    BasisWeight,
    CallableMetric,
    CoordinateMetric,
    MetricOperator,
    TraceForm,
)

__all__ = ["SkewField"]

_SEED = 2025  # fixed: the probe of a user metric is reproducible
_SKEW_TOL = 1e-10  # relative: rounding in an integrator's state is far below it


def _adjoint(a: np.ndarray) -> np.ndarray:
    t = np.swapaxes(a, -1, -2)
    return t.conj() if a.dtype.kind == "c" else t


def _skew_part(p: np.ndarray) -> np.ndarray:
    r""":math:`P - P^\dagger` (for :math:`P = \sum A_kB_k`: the sum of the commutators)."""
    return p - _adjoint(p)


def _largest(a: np.ndarray) -> float:
    # max |entry| of the real and imaginary parts (views, any memory layout): no sqrt
    if a.dtype.kind != "c":
        return float(np.abs(a).max(initial=0.0))
    return max(float(np.abs(a.real).max(initial=0.0)), float(np.abs(a.imag).max(initial=0.0)))


def _is_skew(a: np.ndarray, tol: float = _SKEW_TOL) -> bool:
    return _largest(a + _adjoint(a)) <= tol * _largest(a)


def _keeps_the_algebra(metric: MetricOperator, rep: Any) -> bool:
    """Whether G and G^-1 map the algebra to itself (skew-Hermitian to skew-Hermitian)."""
    if isinstance(metric, (TraceForm, BasisWeight, CoordinateMetric)):
        return True  # the identity, or built from the basis (entrywise or by to_matrix)
    if not isinstance(metric, CallableMetric):
        return False  # an unknown subclass: the general form
    a = np.asarray(rep.to_matrix(np.random.default_rng(_SEED).normal(size=int(rep.dim))))
    return all(_is_skew(np.asarray(f(a)), 1e-12) for f in (metric.apply, metric.solve))


@final
@dataclass(frozen=True, eq=False)
class SkewField:
    r"""The field :math:`-\mathcal G R(h, s)h` in one-product commutators (module docstring).

    Build with :meth:`of`, which returns ``None`` when the family is not skew-Hermitian or
    the metric is not known to keep the algebra.

    Parameters
    ----------
    metric : MetricOperator
    sign : int
        The Lie–Poisson sign (+1 or -1).
    double_bracket : bool
        The metric is certified bi-invariant: the field is :math:`\tfrac14\mathcal G[[h,s],h]`.
    identity : bool
        The metric is the trace form (:math:`\mathcal G = 1`, nothing applied).
    """

    metric: MetricOperator
    sign: int
    double_bracket: bool
    identity: bool

    @classmethod
    def of(cls, rep: Any, metric: MetricOperator, sign: int) -> SkewField | None:
        """The fast field for ``rep`` and ``metric``, or ``None`` where it does not apply."""
        if not TraceForm().is_bi_invariant(rep):  # exact: the family is skew-Hermitian
            return None
        if not _keeps_the_algebra(metric, rep):
            return None
        certified = (isinstance(metric, (TraceForm, BasisWeight))
                     and metric.is_bi_invariant(rep) is True)
        return cls(metric, sign, certified, isinstance(metric, TraceForm))

    @staticmethod
    def accepts(*xs: np.ndarray) -> bool:
        """Whether every matrix is skew-Hermitian (to 1e-10 relative): an algebra element."""
        return all(_is_skew(np.asarray(x)) for x in xs)

    def _g(self, a: np.ndarray) -> np.ndarray:
        return a if self.identity else np.asarray(self.metric.apply(a))

    def _g_inv(self, a: np.ndarray) -> np.ndarray:
        return a if self.identity else np.asarray(self.metric.solve(a))

    def __call__(self, h: np.ndarray, s: np.ndarray) -> np.ndarray:
        r""":math:`-\mathcal G R(h, s)h` for skew-Hermitian ``h``, ``s`` (or batches)."""
        hs = _skew_part(h @ s)  # [h, s]
        if self.double_bracket:
            out = self._g(_skew_part(hs @ h))  # G[[h, s], h]: a fresh array for G = 1
            if self.identity:
                out *= 0.25
                return out
            return 0.25 * out
        return self._general(h, s, hs)

    def _general(self, h: np.ndarray, s: np.ndarray, hs: np.ndarray) -> np.ndarray:
        # the module docstring's terms with the signs and halves collected: x = -σ/2 (C + A),
        # y = -σ Y, u = -σ/2 (A + 3C), x + w = -σ/2 (A - C), Gu = -σ/2 (3 GC + a), Gy = -σ b
        # (C = [h, s], A = G^-1 a, Y = G^-1 b); σ^2 = 1 leaves
        # field = ¼ (G[h, A - C] - 2G[s, Y] - [Gh, A + 3C] - [3GC + a, h] + 2[Gs, Y] + 2[b, s])
        gh, gs = self._g(h), self._g(s)
        p = gs @ h
        p += gh @ s
        a = _skew_part(p)  # [Gs, h] + [Gh, s]
        b = _skew_part(gh @ h)  # [Gh, h]
        big_a, y2 = self._g_inv(a), 2.0 * self._g_inv(b)
        q = h @ (big_a - hs)
        q -= s @ y2
        p = gh @ (big_a + 3.0 * hs)
        p += (3.0 * self._g(hs) + a) @ h
        p -= gs @ y2
        p -= (2.0 * b) @ s
        out = self._g(_skew_part(q)) - _skew_part(p)
        out *= 0.25
        return out
