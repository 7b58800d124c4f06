r"""The operator (matrix-free) curvature: R(α, β)γ without materializing Γ or R.

For a Lie–Poisson structure :math:`J^{ij} = c^{ij}_k z^k` (:math:`c` = sign times the
structure constants) with a constant metric, Γ and R are constant, and for constant covectors

.. math::
   \Gamma(\alpha,\beta)_l = \Gamma^{ij}_l\alpha_i\beta_j
   = \tfrac12\big(c^{ij}_l\alpha_i\beta_j - g_{lm}c^{jm}_a\beta_j(g\alpha)^a
   + g_{lm}c^{mi}_a\alpha_i(g\beta)^a\big),

the Koszul formula of :mod:`rpgeom.geometry.connection` contracted with
:math:`\alpha_i\beta_j`; then :math:`R(\alpha,\beta)\gamma = \Gamma(\alpha,\Gamma(\beta,\gamma))
- \Gamma(\beta,\Gamma(\alpha,\gamma)) - \Gamma([\alpha,\beta],\gamma)` with the Koszul bracket
:math:`[\alpha,\beta]_k = c^{ij}_k\alpha_i\beta_j` (the derivative terms vanish for constant
covectors and constant tensors). Each Γ is three gathers and bincounts over the nonzero
structure constants: one evaluation costs :math:`O(\mathrm{nnz}(c))` plus :math:`O(n^2)` for a
non-diagonal metric, instead of :math:`O(\mathrm{nnz}(R))`.

The metriplectic field needs one action only: with the pair symmetry of the Levi-Civita
curvature of a Poisson tensor (antisymmetries and the first Bianchi identity),

.. math::
   R^{ijkl}u_j w_k u_l = g(R(dz^i, u)u, w) = g(R(w, u)u, dz^i) = -\big(g^\sharp R(u, w)u\big)^i .

Numbers are floats; the exact tensors (:class:`~rpgeom.geometry.tensor_curvature.TensorCurvature`)
remain the reference and the tests compare the two.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, final

import numpy as np

from rpgeom.geometry.curvature import Curvature
from rpgeom.geometry.metric import EuclideanMetric
from rpgeom.geometry.poisson import LiePoisson

if TYPE_CHECKING:
    from rpgeom.geometry.connection import ContravariantConnection

__all__ = ["OperatorCurvature"]


@final
@dataclass(frozen=True, eq=False)
class OperatorCurvature(Curvature):
    """Matrix-free curvature of a contravariant Levi-Civita connection (Lie–Poisson, constant g).

    Parameters
    ----------
    connection : ContravariantConnection
        A Levi-Civita connection (``connection.is_levi_civita``) of a
        :class:`~rpgeom.geometry.poisson.LiePoisson` structure with rational structure
        constants and a constant metric with numeric entries.
    """

    connection: ContravariantConnection
    _i: np.ndarray = field(init=False, repr=False)
    _j: np.ndarray = field(init=False, repr=False)
    _k: np.ndarray = field(init=False, repr=False)
    _v: np.ndarray = field(init=False, repr=False)
    _g: np.ndarray | None = field(init=False, repr=False)
    _gi: np.ndarray | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        conn, poisson = self.connection, self.connection.poisson
        if not conn.is_levi_civita:
            raise ValueError("the operator curvature needs the contravariant Levi-Civita "
                             "connection (its Γ is the Koszul formula)")
        if not isinstance(poisson, LiePoisson) or not poisson.algebra.exact_rational():
            raise ValueError("the operator curvature needs a Lie–Poisson structure with "
                             "numeric (rational) structure constants")
        items = list(poisson.algebra.constants.items())
        idx = np.array([k for k, _ in items], dtype=np.int64).reshape(-1, 3)
        # the private arrays are derived from the connection, never given (init=False)
        object.__setattr__(self, "_i", idx[:, 0])
        object.__setattr__(self, "_j", idx[:, 1])
        object.__setattr__(self, "_k", idx[:, 2])
        object.__setattr__(self, "_v", np.array([float(v) for _, v in items]) * poisson.sign)
        g = gi = None
        if not isinstance(conn.metric, EuclideanMetric):  # identity: skip the n x n products
            metric = self.metric
            if not metric.is_constant():
                raise ValueError("the operator curvature needs a constant metric")
            g = np.array(metric.matrix().evalf(), dtype=float)
            gi = np.linalg.inv(g)
        object.__setattr__(self, "_g", g)
        object.__setattr__(self, "_gi", gi)

    @property
    def dim(self) -> int:
        return self.connection.poisson.dim

    def sharp(self, alpha: Any) -> np.ndarray:
        a = np.asarray(alpha, dtype=float)
        return a if self._g is None else self._g @ a

    def _flat(self, a: np.ndarray) -> np.ndarray:
        return a if self._gi is None else self._gi @ a

    def _sum(self, index: np.ndarray, weights: np.ndarray) -> np.ndarray:
        return np.bincount(index, weights=weights, minlength=self.dim)

    # -- the pieces ----------------------------------------------------------------------
    def koszul(self, a: Any, b: Any) -> np.ndarray:
        """:math:`[a, b]_k = c^{ij}_k a_i b_j` for constant covectors, shape ``(n,)``."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        return self._sum(self._k, self._v * a[self._i] * b[self._j])

    def christoffel(self, a: Any, b: Any) -> np.ndarray:
        """:math:`D_a b = \\Gamma(a, b)_l = \\Gamma^{ij}_l a_i b_j` (constant covectors)."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        i, j, k, v = self._i, self._j, self._k, self._v
        ga, gb = self.sharp(a), self.sharp(b)
        t1 = self._sum(k, v * a[i] * b[j])
        t2 = self._sum(j, v * b[i] * ga[k])  # c^{jm}_a b_j (g a)^a, indexed by m
        t3 = self._sum(i, v * a[j] * gb[k])  # c^{mi}_a a_i (g b)^a, indexed by m
        return 0.5 * (t1 - self._flat(t2) + self._flat(t3))

    def action(self, alpha: Any, beta: Any, gamma: Any) -> np.ndarray:
        """:math:`R(\\alpha, \\beta)\\gamma` for constant covectors, shape ``(n,)``."""
        gm = self.christoffel
        return (gm(alpha, gm(beta, gamma)) - gm(beta, gm(alpha, gamma))
                - gm(self.koszul(alpha, beta), gamma))

    # -- vector fields ---------------------------------------------------------------------
    def metriplectic_field(self, dh: Any, ds: Any) -> np.ndarray:
        """:math:`R^{ijkl}\\partial_jH\\,\\partial_kS\\,\\partial_lH = -(g^\\sharp R(dH, dS)dH)^i`.

        One action instead of ``n`` (pair symmetry; see the module docstring).
        """
        return -self.sharp(self.action(dh, ds, dh))

    def hamiltonian_field(self, z: Any, dh: Any) -> np.ndarray:
        """:math:`J^{ij}\\partial_j H = c^{ij}_k z^k\\,\\partial_jH`."""
        z, dh = np.asarray(z, dtype=float), np.asarray(dh, dtype=float)
        return self._sum(self._i, self._v * z[self._k] * dh[self._j])

    def vector_field(self, z: Any, dh: Any, ds: Any, scale: float = 1.0) -> np.ndarray:
        """:math:`\\dot z = J\\nabla H + s\\,M\\nabla S` from the numeric gradients at ``z``."""
        z, dh, ds = (np.asarray(x, dtype=float).reshape(-1) for x in (z, dh, ds))
        for name, x in (("z", z), ("dH", dh), ("dS", ds)):
            if x.size != self.dim:
                raise ValueError(f"{name} has {x.size} entries, the algebra dimension is "
                                 f"{self.dim}")
        return self.hamiltonian_field(z, dh) + scale * self.metriplectic_field(dh, ds)
