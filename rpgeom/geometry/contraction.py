r"""The contraction path: metriplectic vector fields without materializing Γ or R.

For a Lie–Poisson structure :math:`J^{ij} = c^{ij}_k z^k` with a constant metric, every
tensor is constant, and the curvature enters the dynamics only through
:math:`R^{ijkl}\partial_jH\,\partial_kS\,\partial_lH`. At a point, with the numeric covectors
:math:`u = dH`, :math:`w = dS`, the symmetries of the Levi-Civita curvature give

.. math::
   R^{ijkl}u_j w_k u_l = g(R(e^i, u)u, w) = g(R(u, w)e^i, u) = -\big(g^\sharp R(u, w)u\big)^i ,

and for constant covectors :math:`R(u,w)u = \Gamma(u,\Gamma(w,u)) - \Gamma(w,\Gamma(u,u)) -
\Gamma([u,w],u)`, with :math:`[u,w]_k = c^{ij}_k u_i w_j` (the Koszul bracket) and

.. math::
   \Gamma(\alpha,\beta)_l = \tfrac12\big(c^{ij}_l\alpha_i\beta_j - g_{lm}c^{jm}_a\beta_j(g\alpha)^a
   + g_{lm}c^{mi}_a\alpha_i(g\beta)^a\big).

Each :math:`\Gamma` is three sparse contractions with the structure constants, so one
evaluation of the dissipative field costs :math:`O(\mathrm{nnz}(c))` (plus :math:`O(n^2)` for a
non-diagonal metric) instead of :math:`O(\mathrm{nnz}(R))`: the route to so(n) and su(N) with
dimensions in the thousands. The exact sparse tensors of :mod:`rpgeom.geometry.curvature` remain the
reference; tests check that both agree.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, final

import numpy as np

from rpgeom.algebras.lie_algebra import LieAlgebra

__all__ = ["LiePoissonContraction"]


@final
@dataclass(frozen=True, eq=False)
class LiePoissonContraction:
    """Numeric Lie–Poisson geometry by contraction with the structure constants.

    Parameters
    ----------
    algebra : LieAlgebra (rational structure constants)
    metric : (n, n) array_like, optional
        Constant cometric :math:`g^{ij}`; default Euclidean.
    sign : {-1, 1}
        :math:`J^{ij} = \\mathrm{sign}\\,C^{ij}_k z^k`, as :class:`rpgeom.LiePoisson`.
    """

    algebra: LieAlgebra
    metric: Any = None
    sign: int = -1
    _i: np.ndarray = field(init=False, repr=False)
    _j: np.ndarray = field(init=False, repr=False)
    _k: np.ndarray = field(init=False, repr=False)
    _v: np.ndarray = field(init=False, repr=False)
    _g: np.ndarray | None = field(init=False, repr=False)
    _gi: np.ndarray | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.sign not in (-1, 1):
            raise ValueError(f"sign must be -1 or +1, got {self.sign!r}")
        if not self.algebra.exact_rational():
            raise ValueError("the contraction path needs numeric (rational) structure constants")
        items = list(self.algebra.constants.items())
        n = self.dim
        idx = np.array([k for k, _ in items], dtype=np.int64).reshape(-1, 3)
        vals = np.array([float(v) for _, v in items], dtype=float) * self.sign
        object.__setattr__(self, "_i", idx[:, 0])
        object.__setattr__(self, "_j", idx[:, 1])
        object.__setattr__(self, "_k", idx[:, 2])
        object.__setattr__(self, "_v", vals)
        if self.metric is None:
            object.__setattr__(self, "_g", None)
            object.__setattr__(self, "_gi", None)
            return
        g = np.asarray(self.metric, dtype=float)
        if g.shape != (n, n):
            raise ValueError(f"metric must be {n}x{n}, got {g.shape}")
        if not np.allclose(g, g.T, rtol=0, atol=0):
            raise ValueError("metric is not symmetric")
        if np.linalg.matrix_rank(g) < n:
            raise ValueError("metric is singular: a metric must be nondegenerate")
        object.__setattr__(self, "_g", g)
        object.__setattr__(self, "_gi", np.linalg.inv(g))

    @property
    def dim(self) -> int:
        assert self.algebra.dim is not None
        return self.algebra.dim

    def _raise(self, a: np.ndarray) -> np.ndarray:
        return a if self._g is None else self._g @ a

    def _lower(self, a: np.ndarray) -> np.ndarray:
        return a if self._gi is None else self._gi @ a

    def _sum(self, index: np.ndarray, weights: np.ndarray) -> np.ndarray:
        return np.bincount(index, weights=weights, minlength=self.dim)

    # -- the pieces ----------------------------------------------------------------------
    def koszul(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """:math:`[a, b]_k = c^{ij}_k a_i b_j` for constant covectors."""
        return self._sum(self._k, self._v * a[self._i] * b[self._j])

    def gamma(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """:math:`D_a b = \\Gamma(a, b)_l = \\Gamma^{ij}_l a_i b_j` (constant covectors)."""
        i, j, k, v = self._i, self._j, self._k, self._v
        ga, gb = self._raise(a), self._raise(b)
        t1 = self._sum(k, v * a[i] * b[j])
        t2 = self._sum(j, v * b[i] * ga[k])  # c^{jm}_a b_j (g a)^a, indexed by m
        t3 = self._sum(i, v * a[j] * gb[k])  # c^{mi}_a a_i (g b)^a, indexed by m
        return 0.5 * (t1 - self._lower(t2) + self._lower(t3))

    def curvature(self, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        """:math:`R(a, b)c = D_aD_bc - D_bD_ac - D_{[a,b]}c` for constant covectors."""
        return (self.gamma(a, self.gamma(b, c)) - self.gamma(b, self.gamma(a, c))
                - self.gamma(self.koszul(a, b), c))

    # -- vector fields ---------------------------------------------------------------------
    def hamiltonian_field(self, z: np.ndarray, dh: np.ndarray) -> np.ndarray:
        """:math:`J^{ij}\\partial_j H = c^{ij}_k z^k\\,\\partial_jH`."""
        return self._sum(self._i, self._v * z[self._k] * dh[self._j])

    def dissipative_field(self, dh: np.ndarray, ds: np.ndarray) -> np.ndarray:
        """:math:`R^{ijkl}\\partial_jH\\,\\partial_kS\\,\\partial_lH`.

        Equal to :math:`-(g^\\sharp R(dH, dS)dH)^i` (see the module docstring).
        """
        return -self._raise(self.curvature(dh, ds, dh))

    def vector_field(self, z: Any, dh: Any, ds: Any, scale: float = 1.0) -> np.ndarray:
        """:math:`\\dot z = J\\nabla H + s\\,M\\nabla S` from the numeric gradients at ``z``."""
        z, dh, ds = (np.asarray(x, dtype=float).reshape(-1) for x in (z, dh, ds))
        for name, x in (("z", z), ("dH", dh), ("dS", ds)):
            if x.size != self.dim:
                raise ValueError(f"{name} has {x.size} entries, the algebra dimension is "
                                 f"{self.dim}")
        return self.hamiltonian_field(z, dh) + scale * self.dissipative_field(dh, ds)
