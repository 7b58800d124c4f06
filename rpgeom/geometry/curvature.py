r"""Curvature of a contravariant connection and the curvature 4-tensor.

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
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, cast, final

import numpy as np
import sympy

from rpgeom.core.checks import CheckResult
from rpgeom.core.sparse_rational import SparseRational
from rpgeom.core.tensor_ops import einsum, nonzero_dict
from rpgeom.geometry.connection import ContravariantConnection, _matrix_dict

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


@final
@dataclass(frozen=True, eq=False)
class Curvature:
    """The curvature of a contravariant connection (final; wraps the connection).

    For a Lie–Poisson structure with a constant rational metric every tensor here
    is constant and computed exactly on sparse integer arrays; otherwise the
    general symbolic formulas are used.
    """

    connection: ContravariantConnection

    @property
    def dim(self) -> int:
        return self.connection.dim

    @property
    def coords(self) -> tuple[sympy.Symbol, ...]:
        return self.connection.poisson.coords

    # -- the fast (sparse, exact, constant) path --------------------------------------
    def sparse_endomorphism(self) -> SparseRational | None:
        """:math:`R^{ijk}_l` as an exact sparse tensor on the fast path, else None."""
        return self._sparse_pair[0] if self._sparse_pair else None

    def sparse_tensor(self) -> SparseRational | None:
        """:math:`R^{ijkl}` (4-bracket convention) as an exact sparse tensor, else None."""
        return self._sparse_pair[1] if self._sparse_pair else None

    @cached_property
    def _sparse_pair(self) -> tuple[SparseRational, SparseRational] | None:
        gam = self.connection.sparse_christoffel()
        metric = self.connection.metric
        poisson = self.connection.poisson
        if gam is None or metric is None or not hasattr(poisson, "coefficients"):
            return None
        n = self.dim
        try:
            c = SparseRational.from_dict(poisson.coefficients(), (n, n, n))
            t = gam.tensordot(gam, [2], [1])  # [j,k,i,l] = Gamma^{jk}_a Gamma^{ia}_l
            endo = t.reindex((1, 2, 0, 3)) - t.reindex((0, 2, 1, 3)) - c.tensordot(gam, [2], [0])
            g = SparseRational.from_dict(_matrix_dict(metric.matrix()), (n, n))
            low = endo.tensordot(g, [3], [0]).reindex((0, 1, 3, 2))  # R^{ijl}_a g^{ak}
        except OverflowError:
            return None
        return endo, low

    # -- dense (general) ----------------------------------------------------------------
    def endomorphism_array(self) -> np.ndarray:
        """Object array ``E[i,j,k,l]`` :math:`= R^{ijk}_l` (standard endomorphism)."""
        return self._endo

    @cached_property
    def _endo(self) -> np.ndarray:
        sp_endo = self.sparse_endomorphism()
        if sp_endo is not None:
            return _dense(sp_endo, self.dim)
        return self.connection.scalars.to_expr(self._endo_internal)

    @cached_property
    def _endo_internal(self) -> np.ndarray:
        conn = self.connection
        sc = conn.scalars
        if self.sparse_endomorphism() is not None:
            return sc.array(self._endo)
        j = conn.internal_poisson
        gam = conn.internal_christoffel()
        dgam = sc.derivative(gam)  # [b, j, k, l]
        dj = sc.derivative(j)  # [a, i, j]
        r = (einsum("ib,bjkl->ijkl", j, dgam) - einsum("jb,bikl->ijkl", j, dgam)
             + einsum("jka,ial->ijkl", gam, gam) - einsum("ika,jal->ijkl", gam, gam)
             - einsum("aij,akl->ijkl", dj, gam))
        return sc.canonical(r)

    def tensor_array(self) -> np.ndarray:
        """Object array ``R[i,j,k,l]`` :math:`= R^{ijkl} = R^{ijl}_a g^{ak}`."""
        return self._tensor

    @cached_property
    def _tensor(self) -> np.ndarray:
        low = self.sparse_tensor()
        if low is not None:
            return _dense(low, self.dim)
        metric = self.connection.metric
        if metric is None:
            raise ValueError("the 4-tensor needs a metric to lower with")
        sc = self.connection.scalars
        g = sc.array(metric.matrix())
        return sc.to_expr(sc.canonical(einsum("ijla,ak->ijkl", self._endo_internal, g)))

    def endomorphism(self) -> sympy.Array:
        """:math:`R^{ijk}_l` as a rank-4 sympy Array ``[i, j, k, l]``."""
        return sympy.Array(self.endomorphism_array().tolist())

    def tensor(self) -> sympy.Array:
        """:math:`R^{ijkl}` in the 4-bracket convention, a rank-4 sympy Array."""
        return sympy.Array(self.tensor_array().tolist())

    def components(self) -> dict[Index4, Any]:
        """Nonzero :math:`R^{ijkl}` as ``{(i, j, k, l) zero-based: exact value}``.

        On the fast path this never builds a dense :math:`n^4` array.
        """
        low = self.sparse_tensor()
        # a rank-4 tensor: every key is a 4-tuple
        if low is not None:
            return cast("dict[Index4, Any]", low.to_dict())
        return cast("dict[Index4, Any]", nonzero_dict(self.tensor_array()))

    def orbits(self) -> dict[Index4, list[tuple[Index4, int]]]:
        """Nonzero components grouped into orbits of the symmetries of :func:`canonical_index`.

        ``{representative: [(index, sign), ...]}`` with ``R[index] = sign * R[representative]``
        (when the symmetries hold; see :meth:`check_pair_symmetry`).
        """
        out: dict[Index4, list[tuple[Index4, int]]] = {}
        for idx in self.components():
            rep, sign = canonical_index(idx)
            out.setdefault(rep, []).append((idx, sign))
        return out

    def independent_components(self) -> int:
        """Number of symmetry orbits among the nonzero components."""
        return len(self.orbits())

    # -- identities ---------------------------------------------------------------------
    def check_antisymmetry(self) -> CheckResult:
        """Residuals :math:`R^{ijkl} + R^{jikl}` and :math:`R^{ijkl} + R^{ijlk}`.

        Their keys are tagged 0 and 1 respectively.
        """
        comp = self.components()
        res: dict[tuple[int, ...], Any] = {}
        for (i, j, k, l), v in comp.items():
            for tag, other in ((0, (j, i, k, l)), (1, (i, j, l, k))):
                r = _canon(v + comp.get(other, 0))
                if r != 0:
                    res[(tag, i, j, k, l)] = r
        return CheckResult("antisymmetry", res,
                           "R^{ijkl} + R^{jikl} (tag 0), R^{ijkl} + R^{ijlk} (tag 1)")

    def check_pair_symmetry(self) -> CheckResult:
        """Residual :math:`R^{ijkl} - R^{klij}`."""
        comp = self.components()
        res = {}
        for (i, j, k, l), v in comp.items():
            r = _canon(v - comp.get((k, l, i, j), 0))
            if r != 0:
                res[(i, j, k, l)] = r
        for (i, j, k, l) in comp:
            if (k, l, i, j) not in comp and (k, l, i, j) not in res:
                res[(k, l, i, j)] = _canon(-comp[(i, j, k, l)])
        return CheckResult("pair symmetry", {k: v for k, v in res.items() if v != 0},
                           "R^{ijkl} - R^{klij}")

    def check_bianchi_first(self) -> CheckResult:
        r"""Residual :math:`R^{ijk}_l + R^{jki}_l + R^{kij}_l` (first Bianchi identity).

        For a torsion-free connection it equals :math:`+\partial_l \mathrm{Jac}^{ijk}` of
        the Jacobiator, so it vanishes for Poisson tensors (and for almost-Poisson
        ones with a constant Jacobiator).
        """
        formula = "R^{ijk}_l + R^{jki}_l + R^{kij}_l"
        endo = self.sparse_endomorphism()
        if endo is not None:
            res = endo + endo.reindex((1, 2, 0, 3)) + endo.reindex((2, 0, 1, 3))
            return CheckResult("Bianchi I", res.to_dict(), formula)
        sc = self.connection.scalars
        e = self._endo_internal
        res_arr = sc.canonical(e + e.transpose(1, 2, 0, 3) + e.transpose(2, 0, 1, 3))
        return CheckResult("Bianchi I", nonzero_dict(sc.to_expr(res_arr)), formula)

    def covariant_derivative_array(self) -> np.ndarray:
        r"""``DR[m,i,j,k,l]`` :math:`= (D_{dz^m}R)^{ijk}_l = J^{mb}\partial_b R^{ijk}_l
        + R^{ijk}_a\Gamma^{ma}_l - \Gamma^{mi}_a R^{ajk}_l - \Gamma^{mj}_a R^{iak}_l
        - \Gamma^{mk}_a R^{ija}_l`."""
        return self.connection.scalars.to_expr(self._dr_internal)

    @cached_property
    def _dr_internal(self) -> np.ndarray:
        conn = self.connection
        sc = conn.scalars
        e = self._endo_internal
        gam = conn.internal_christoffel()
        out = (einsum("ijka,mal->mijkl", e, gam) - einsum("mia,ajkl->mijkl", gam, e)
               - einsum("mja,iakl->mijkl", gam, e) - einsum("mka,ijal->mijkl", gam, e))
        # the transport term J^{mb} d_b R (zero for constant R, where it costs little)
        out = out + einsum("mb,bijkl->mijkl", conn.internal_poisson, sc.derivative(e))
        return sc.canonical(out)

    def sparse_covariant_derivative(self) -> SparseRational | None:
        """:math:`(D_{dz^m}R)^{ijk}_l` ``[m, i, j, k, l]`` on the fast path, else None.

        On the fast path (constant tensors) the derivative term vanishes and the formula of
        :meth:`covariant_derivative_array` is a sum of sparse contractions.
        """
        endo = self.sparse_endomorphism()
        gam = self.connection.sparse_christoffel()
        if endo is None or gam is None:
            return None
        try:
            return (endo.tensordot(gam, [3], [1]).reindex((1, 2, 3, 0, 4))
                    - gam.tensordot(endo, [2], [0])
                    - gam.tensordot(endo, [2], [1]).reindex((0, 2, 1, 3, 4))
                    - gam.tensordot(endo, [2], [2]).reindex((0, 3, 1, 2, 4)))
        except OverflowError:
            return None

    def check_bianchi_second(self) -> CheckResult:
        """Residual :math:`(D_m R)^{ijk}_l + (D_i R)^{jmk}_l + (D_j R)^{mik}_l` (second Bianchi)."""
        formula = "(D_m R)^{ijk}_l + (D_i R)^{jmk}_l + (D_j R)^{mik}_l"
        dr = self.sparse_covariant_derivative()
        if dr is not None:
            try:
                res = dr + dr.reindex((1, 2, 0, 3, 4)) + dr.reindex((2, 0, 1, 3, 4))
                return CheckResult("Bianchi II", res.to_dict(), formula)
            except OverflowError:
                pass
        sc = self.connection.scalars
        d = self._dr_internal
        res_arr = sc.canonical(d + d.transpose(2, 0, 1, 3, 4) + d.transpose(1, 2, 0, 3, 4))
        return CheckResult("Bianchi II", nonzero_dict(sc.to_expr(res_arr)), formula)


def _canon(e: Any) -> Any:
    e = sympy.sympify(e)
    return e if e.is_Number else sympy.cancel(sympy.expand(e))


def _dense(s: SparseRational, n: int) -> np.ndarray:
    out = np.full((n,) * len(s.shape), sympy.Integer(0), dtype=object)
    for idx, v in s.to_dict().items():
        out[idx] = v
    return out
