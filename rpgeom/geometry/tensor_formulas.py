r"""Each exact tensor formula of the connection and its curvature, written once.

The functions take a :class:`~rpgeom.geometry.backend.TensorBackend` ``b`` and tensors of
that backend; index placement is that of :mod:`rpgeom.geometry.connection` and
:mod:`rpgeom.geometry.curvature` (a derivative index comes first: ``dJ[a, i, j]`` =
:math:`\partial_a J^{ij}`, ``A[i, ...]`` = :math:`J^{ib}\partial_b(\ldots)`).
:class:`ExactTensors` caches the results for one connection and one backend.
"""

from __future__ import annotations

from fractions import Fraction
from functools import cached_property
from typing import Any

from rpgeom.geometry.backend import TensorBackend

__all__ = ["koszul_christoffel", "curvature_endomorphism", "lowered_curvature",
           "curvature_derivative", "torsion", "metric_incompatibility", "bianchi_first",
           "bianchi_second", "ExactTensors"]


def koszul_christoffel(b: TensorBackend) -> Any:
    r""":math:`\Gamma^{ij}_l` of the contravariant Levi-Civita connection (Koszul formula).

    .. math::
       2\Gamma^{ij}_b g^{bm} = J^{ia}\partial_a g^{jm} - J^{ma}\partial_a g^{ij}
       + J^{ja}\partial_a g^{mi} + g^{am}\partial_a J^{ij} - g^{ai}\partial_a J^{jm}
       + g^{aj}\partial_a J^{mi}.
    """
    g, dj = b.metric(), b.poisson_derivative()
    a = b.anchor_derivative(g)  # a[i, j, m] = J^{ia} d_a g^{jm}
    x = (a - b.einsum("mij->ijm", a) + b.einsum("jmi->ijm", a) + b.einsum("am,aij->ijm", g, dj)
         - b.einsum("ai,ajm->ijm", g, dj) + b.einsum("aj,ami->ijm", g, dj))
    return b.scale(b.einsum("ijm,ml->ijl", x, b.inverse_metric()), Fraction(1, 2))


def curvature_endomorphism(b: TensorBackend, gam: Any) -> Any:
    r""":math:`R^{ijk}_l = J^{ib}\partial_b\Gamma^{jk}_l - J^{jb}\partial_b\Gamma^{ik}_l
    + \Gamma^{jk}_a\Gamma^{ia}_l - \Gamma^{ik}_a\Gamma^{ja}_l - \partial_a J^{ij}\Gamma^{ak}_l`."""
    a = b.anchor_derivative(gam)  # a[i, j, k, l] = J^{ib} d_b Gamma^{jk}_l
    return (a - b.einsum("jikl->ijkl", a) + b.einsum("jka,ial->ijkl", gam, gam)
            - b.einsum("ika,jal->ijkl", gam, gam)
            - b.einsum("aij,akl->ijkl", b.poisson_derivative(), gam))


def lowered_curvature(b: TensorBackend, endo: Any) -> Any:
    r""":math:`R^{ijkl} = R^{ijl}_a g^{ak}` (the 4-bracket convention)."""
    return b.einsum("ijla,ak->ijkl", endo, b.metric())


def curvature_derivative(b: TensorBackend, gam: Any, endo: Any) -> Any:
    r"""``DR[m, i, j, k, l]`` :math:`= J^{mb}\partial_b R^{ijk}_l + R^{ijk}_a\Gamma^{ma}_l
    - \Gamma^{mi}_a R^{ajk}_l - \Gamma^{mj}_a R^{iak}_l - \Gamma^{mk}_a R^{ija}_l`."""
    return (b.anchor_derivative(endo) + b.einsum("ijka,mal->mijkl", endo, gam)
            - b.einsum("mia,ajkl->mijkl", gam, endo) - b.einsum("mja,iakl->mijkl", gam, endo)
            - b.einsum("mka,ijal->mijkl", gam, endo))


def torsion(b: TensorBackend, gam: Any) -> Any:
    r""":math:`T^{ij}_k = \Gamma^{ij}_k - \Gamma^{ji}_k - \partial_k J^{ij}`."""
    return gam - b.einsum("jik->ijk", gam) - b.einsum("kij->ijk", b.poisson_derivative())


def metric_incompatibility(b: TensorBackend, gam: Any) -> Any:
    r""":math:`J^{ia}\partial_a g^{jk} - g^{ka}\Gamma^{ij}_a - g^{ja}\Gamma^{ik}_a`."""
    g = b.metric()
    return (b.anchor_derivative(g) - b.einsum("ka,ija->ijk", g, gam)
            - b.einsum("ja,ika->ijk", g, gam))


def bianchi_first(b: TensorBackend, endo: Any) -> Any:
    r""":math:`R^{ijk}_l + R^{jki}_l + R^{kij}_l`."""
    return endo + b.einsum("jkil->ijkl", endo) + b.einsum("kijl->ijkl", endo)


def bianchi_second(b: TensorBackend, dr: Any) -> Any:
    r""":math:`(D_m R)^{ijk}_l + (D_i R)^{jmk}_l + (D_j R)^{mik}_l`."""
    return dr + b.einsum("ijmkl->mijkl", dr) + b.einsum("jmikl->mijkl", dr)


class ExactTensors:
    """Γ, R, the lowered R and DR of one connection in one backend, each computed once.

    Parameters
    ----------
    backend : TensorBackend
    christoffel : callable
        ``christoffel(backend)`` gives :math:`\\Gamma` in that backend.
    """

    def __init__(self, backend: TensorBackend, christoffel: Any) -> None:
        self.backend = backend
        self._christoffel = christoffel

    @cached_property
    def christoffel(self) -> Any:
        return self._christoffel(self.backend)

    @cached_property
    def endomorphism(self) -> Any:
        return curvature_endomorphism(self.backend, self.christoffel)

    @cached_property
    def lowered(self) -> Any:
        return lowered_curvature(self.backend, self.endomorphism)

    @cached_property
    def derivative(self) -> Any:
        return curvature_derivative(self.backend, self.christoffel, self.endomorphism)
