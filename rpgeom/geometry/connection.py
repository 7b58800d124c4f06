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
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property
from typing import TYPE_CHECKING, Any, final

import numpy as np
import sympy

from rpgeom.core.checks import CheckResult
from rpgeom.core.exact import is_rational
from rpgeom.core.sparse_rational import SparseRational
from rpgeom.core.tensor_ops import ExprScalars, FieldScalars, einsum, nonzero_dict, scalars_for
from rpgeom.geometry.metric import Metric
from rpgeom.geometry.poisson import LiePoisson, PoissonStructure

if TYPE_CHECKING:
    from rpgeom.geometry.curvature import Curvature

__all__ = ["ContravariantConnection", "ContravariantLeviCivita"]


class ContravariantConnection(ABC):
    """A contravariant connection on a Poisson manifold, by its symbols :math:`\\Gamma^{ij}_k`.

    Subclasses provide ``poisson``, ``metric`` (may be ``None`` for a connection
    without a metric) and :meth:`christoffel_array`; everything else is derived.
    """

    poisson: PoissonStructure
    metric: Metric | None

    @abstractmethod
    def christoffel_array(self) -> np.ndarray:
        """Object array ``G[i, j, k]`` :math:`= \\Gamma^{ij}_k` of canonical sympy expressions."""

    def sparse_christoffel(self) -> SparseRational | None:
        """:math:`\\Gamma` as an exact sparse tensor when it is constant and rational, else None."""
        return None

    @cached_property
    def scalars(self) -> ExprScalars | FieldScalars:
        """The exact scalar backend of the general path (rational functions when possible)."""
        mats = [self.poisson.tensor()] + ([self.metric.matrix()] if self.metric else [])
        return scalars_for(self.poisson.coords, *mats)

    def internal_christoffel(self) -> np.ndarray:
        """:math:`\\Gamma^{ij}_k` in the scalar backend (:attr:`scalars`) for internal formulas."""
        return self.scalars.array(self.christoffel_array())

    @cached_property
    def internal_poisson(self) -> np.ndarray:
        """:math:`J^{ij}` in the scalar backend."""
        return self.scalars.array(self.poisson.tensor())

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
        j = self.poisson.tensor()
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

    def _dj(self) -> np.ndarray:
        return self.scalars.derivative(self.internal_poisson)

    def check_torsion_free(self) -> CheckResult:
        """Residual :math:`T^{ij}_k = \\Gamma^{ij}_k - \\Gamma^{ji}_k - \\partial_k J^{ij}`."""
        sg = self.sparse_christoffel()
        formula = "Gamma^{ij}_k - Gamma^{ji}_k - d_k J^{ij}"
        if sg is not None and isinstance(self.poisson, LiePoisson):
            n = self.dim
            c = SparseRational.from_dict(self.poisson.coefficients(), (n, n, n))
            sparse_res = sg - sg.reindex((1, 0, 2)) - c
            return CheckResult("torsion-free", sparse_res.to_dict(), formula)
        sc = self.scalars
        g = self.internal_christoffel()
        dj = self._dj()  # dj[k, i, j]
        res = sc.canonical(g - g.transpose(1, 0, 2) - dj.transpose(1, 2, 0))
        return CheckResult("torsion-free", nonzero_dict(sc.to_expr(res)), formula)

    def check_metric_compatibility(self) -> CheckResult:
        r"""Residual :math:`J^{ia}\partial_a g^{jk} - g^{ka}\Gamma^{ij}_a - g^{ja}\Gamma^{ik}_a`."""
        if self.metric is None:
            raise ValueError("this connection has no metric to be compatible with")
        formula = "J^{ia} d_a g^{jk} - g^{ka} Gamma^{ij}_a - g^{ja} Gamma^{ik}_a"
        n = self.dim
        sg = self.sparse_christoffel()
        if sg is not None:
            sparse_g = SparseRational.from_dict(_matrix_dict(self.metric.matrix()), (n, n))
            t = sg.tensordot(sparse_g, [2], [0])  # [i, j, k] = Gamma^{ij}_a g^{ak}
            sparse_res = -(t + t.reindex((0, 2, 1)))
            return CheckResult("metric compatibility", sparse_res.to_dict(), formula)
        sc = self.scalars
        j = self.internal_poisson
        gm = sc.array(self.metric.matrix())
        dg = sc.derivative(gm)
        gam = self.internal_christoffel()
        res = (einsum("ia,ajk->ijk", j, dg) - einsum("ka,ija->ijk", gm, gam)
               - einsum("ja,ika->ijk", gm, gam))
        return CheckResult("metric compatibility", nonzero_dict(sc.to_expr(sc.canonical(res))),
                           formula)

    def curvature(self) -> Curvature:
        """The curvature of this connection (see :class:`rpgeom.geometry.curvature.Curvature`)."""
        from rpgeom.geometry.curvature import Curvature

        return Curvature(self)


def _matrix_dict(m: sympy.Matrix) -> dict[tuple[int, int], Any]:
    return {(i, j): m[i, j] for i in range(m.shape[0]) for j in range(m.shape[1]) if m[i, j] != 0}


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
        Use the exact sparse constant-tensor path where it applies (Lie–Poisson with a
        constant rational metric). ``False`` forces the general symbolic formulas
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
        for sym in self.metric.matrix().free_symbols:
            if str(sym) in names and sym != names[str(sym)]:
                # same name, other assumptions: sympy would treat it as a constant
                raise ValueError(f"metric uses a symbol {sym} that is not the Poisson "
                                 f"structure's coordinate {sym} (different sympy assumptions); "
                                 "build the metric from poisson.coords")

    @property
    def uses_fast_path(self) -> bool:
        """True for Lie–Poisson with a constant rational metric (constant exact tensors)."""
        return self.sparse_christoffel() is not None

    def sparse_christoffel(self) -> SparseRational | None:
        return self._sparse

    @cached_property
    def _sparse(self) -> SparseRational | None:
        p, m = self.poisson, self.metric
        if not self.fast or not isinstance(p, LiePoisson) or not p.algebra.exact_rational():
            return None
        g = m.matrix()
        if not all(is_rational(v) for v in g):
            return None
        n = self.dim
        try:
            c = SparseRational.from_dict(p.coefficients(), (n, n, n))
            if g == sympy.eye(n):
                # Gamma^{ij}_l = 1/2 (c^{ij}_l - c^{jl}_i + c^{li}_j)
                return (c - c.reindex((1, 2, 0)) + c.reindex((2, 0, 1))).scaled(Fraction(1, 2))
            gs = SparseRational.from_dict(_matrix_dict(g), (n, n))
            gi = SparseRational.from_dict(_matrix_dict(m.inverse()), (n, n))
            y = gs.tensordot(c.tensordot(gi, [1], [0]), [0], [1])  # [i,j,l] g^{ai} c^{jm}_a g_ml
            w = gs.tensordot(c.tensordot(gi, [0], [0]), [0], [1])  # [j,i,l] g^{aj} c^{mi}_a g_ml
            return (c - y + w.reindex((1, 0, 2))).scaled(Fraction(1, 2))
        except OverflowError:
            return None

    def christoffel_array(self) -> np.ndarray:
        return self._dense

    def internal_christoffel(self) -> np.ndarray:
        return self._internal

    @cached_property
    def _dense(self) -> np.ndarray:
        n = self.dim
        sg = self.sparse_christoffel()
        if sg is not None:
            out = np.full((n, n, n), sympy.Integer(0), dtype=object)
            for idx, v in sg.to_dict().items():
                out[idx] = v
            return out
        return self.scalars.to_expr(self._internal)

    @cached_property
    def _internal(self) -> np.ndarray:
        sc = self.scalars
        if self.sparse_christoffel() is not None:
            return sc.array(self._dense)
        j = self.internal_poisson
        g = sc.array(self.metric.matrix())
        gi = sc.array(self.metric.inverse())
        dj, dg = sc.derivative(j), sc.derivative(g)  # d[a, i, j]
        x = (einsum("ia,ajm->ijm", j, dg) - einsum("ma,aij->ijm", j, dg)
             + einsum("ja,ami->ijm", j, dg) + einsum("am,aij->ijm", g, dj)
             - einsum("ai,ajm->ijm", g, dj) + einsum("aj,ami->ijm", g, dj))
        return sc.canonical(einsum("ijm,ml->ijl", x, gi) * sc.half())
