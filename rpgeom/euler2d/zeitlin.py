r"""Zeitlin's truncation of 2-D Euler on the sphere, with metriplectic relaxation.

The state is the vorticity matrix :math:`W \in \mathfrak{su}(N)` (skew-Hermitian,
traceless); the stream matrix is :math:`P = \Delta_N^{-1}W` (Hoppe–Yau Laplacian,
:mod:`rpgeom.euler2d.hoppe_yau`). Identify :math:`\mathfrak{su}(N)^*` with
:math:`\mathfrak{su}(N)` by :math:`\langle X, Y\rangle = -\mathrm{tr}(XY)`.

* Energy :math:`H(W) = \tfrac12\langle W, -\Delta_N^{-1}W\rangle = \tfrac12\mathrm{tr}(WP)
  \ge 0`, gradient :math:`D_H = -P`.
* Entropy :math:`S(W) = -\tfrac12\langle W, W\rangle = \tfrac12\mathrm{tr}(W^2)`, minus the
  enstrophy (a Casimir), gradient :math:`D_S = -W`.
* Casimirs :math:`c_k = \mathrm{tr}\big((-iW)^k\big)`, :math:`k = 2..K`: real numbers
  (:math:`-iW` is Hermitian; :math:`\mathrm{tr}W^k = i^k c_k`); :math:`c_2 = -2S`.
  Gradient :math:`D_{c_k} = ik(-iW)^{k-1}`.
* Hamiltonian field: rpgeom's Lie–Poisson flow with sign -1 is Euler's equation
  :math:`\dot W = [P, W]`.
* Dissipative field: :math:`s\,M(D_H, D_S)` with :math:`M` rpgeom's metriplectic field
  :math:`-\sharp R(D_H, D_S)D_H` (:mod:`rpgeom.euler2d.dissipation`), which for the
  bi-invariant trace form is :math:`\tfrac s4[[D_H, D_S], D_H] = \tfrac s4[P, [P, W]]`.

Then :math:`\dot H = 0` and :math:`\dot S = \tfrac s4\|[P, W]\|^2 \ge 0` (selective decay:
energy fixed, enstrophy decays), relaxed states have :math:`[P, W] = 0` (steady Euler
flows), and the other Casimirs are *not* conserved:
:math:`\dot c_k = s\,(c_k, S) = \tfrac s4\langle[D_{c_k}, D_H], [D_S, D_H]\rangle`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import final

import numpy as np

from rpgeom.euler2d.dissipation import MatrixField
from rpgeom.euler2d.hoppe_yau import HoppeYauLaplacian
from rpgeom.euler2d.poisson import poisson_solver

__all__ = ["ZeitlinModel", "pairing"]


def pairing(x: np.ndarray, y: np.ndarray) -> float:
    r""":math:`\langle X, Y\rangle = \mathrm{Re\,tr}(X^\dagger Y)` (skew-Hermitian: ``-tr(XY)``)."""
    return float(np.vdot(x, y).real)


def _skew(w: np.ndarray) -> np.ndarray:
    return 0.5 * (w - w.conj().T)


def _commutator(p: np.ndarray, w: np.ndarray) -> np.ndarray:
    r""":math:`[P, W] = PW - (PW)^\dagger` for skew-Hermitian :math:`P, W` (one product)."""
    pw = p @ w
    return pw - pw.conj().T


@final
@dataclass(frozen=True, eq=False)
class ZeitlinModel:
    r"""The metriplectic Zeitlin model on :math:`\mathfrak{su}(N)` (module docstring).

    Parameters
    ----------
    n : int
        The truncation :math:`N`.
    metriplectic : MatrixField
        ``(D_H, D_S) -> -♯R(D_H, D_S)D_H`` as a matrix (see
        :func:`rpgeom.euler2d.dissipation.curvature_field`); quadratic in ``D_H`` and linear
        in ``D_S``, as the curvature's field is (the model calls it at ``(P, W)`` and negates).
    scale : float
        The dissipation scale :math:`s \ge 0` (0: pure Euler).
    casimir_orders : int
        Casimirs :math:`c_2..c_K` are reported, ``K = casimir_orders`` (2 to 12).
    source : str
        Name of the metriplectic field's origin (recorded in summaries).
    """

    n: int
    metriplectic: MatrixField
    scale: float = 1.0
    casimir_orders: int = 5
    source: str = ""
    laplacian: HoppeYauLaplacian = field(init=False, repr=False)
    poisson: Callable[[np.ndarray], np.ndarray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.scale) and self.scale >= 0):
            raise ValueError(f"the dissipation scale s must be a finite number >= 0, got "
                             f"{self.scale}")
        if not 2 <= self.casimir_orders <= 12:
            raise ValueError(f"casimir_orders must be between 2 and 12, got "
                             f"{self.casimir_orders}")
        object.__setattr__(self, "laplacian", HoppeYauLaplacian(self.n))
        # the compiled solve (rpgeom.euler2d.poisson): the same numbers as laplacian.solve
        object.__setattr__(self, "poisson", poisson_solver(self.laplacian))

    def stream(self, w: np.ndarray) -> np.ndarray:
        r"""The stream matrix :math:`P = \Delta_N^{-1}W` (traceless)."""
        return self.poisson(w)

    def energy(self, w: np.ndarray) -> float:
        r""":math:`H = \tfrac12\langle W, -P\rangle \ge 0`."""
        return 0.5 * pairing(w, -self.stream(w))

    def entropy(self, w: np.ndarray) -> float:
        r""":math:`S = -\tfrac12\langle W, W\rangle` (minus the enstrophy)."""
        return -0.5 * pairing(w, w)

    def casimirs(self, w: np.ndarray) -> np.ndarray:
        r""":math:`c_k = \mathrm{tr}((-iW)^k)` for :math:`k = 2..K` (real; shape ``(K-1,)``).

        From one eigendecomposition: :math:`c_k = \sum_j \lambda_j^k` with :math:`\lambda_j`
        the eigenvalues of the Hermitian :math:`-iW` (one ``eigvalsh`` instead of
        :math:`K - 1` products); :math:`c_2 = \|W\|_F^2` directly.
        """
        lam = np.linalg.eigvalsh(-1j * _skew(w))
        powers = np.power.outer(lam, np.arange(3, self.casimir_orders + 1)).sum(axis=0)
        return np.concatenate([[pairing(w, w)], powers])

    def hamiltonian_field(self, w: np.ndarray, p: np.ndarray | None = None) -> np.ndarray:
        r"""Euler's field :math:`[P, W]` (``p`` the stream matrix, if already known).

        One product: for skew-Hermitian :math:`P, W`, :math:`WP = (PW)^\dagger`."""
        return _commutator(self.stream(w) if p is None else p, w)

    def dissipative_field(self, w: np.ndarray, p: np.ndarray | None = None) -> np.ndarray:
        r""":math:`s\,M(D_H, D_S)` with :math:`D_H = -P`, :math:`D_S = -W`."""
        if self.scale == 0:
            return np.zeros_like(w)
        p = self.stream(w) if p is None else p
        # M(-P, -W) = -M(P, W): the field is quadratic in D_H and linear in D_S (R is
        # trilinear, the metric linear), so the two negations fold into the scale
        return (-self.scale) * self.metriplectic(p, w)

    def field(self, w: np.ndarray) -> np.ndarray:
        """The total field, Hamiltonian plus dissipative (one Poisson solve)."""
        p = self.stream(w)
        out = self.hamiltonian_field(w, p)
        if self.scale:
            out = out + self.dissipative_field(w, p)
        return out

    def entropy_rate(self, w: np.ndarray) -> float:
        r"""The predicted :math:`\dot S = \langle D_S, \dot W\rangle = s\,(S, S)`, from the
        model's own metriplectic field (S is a Casimir: the Hamiltonian part does not
        contribute). For the bi-invariant trace form it is :math:`\tfrac s4\|[P, W]\|^2 \ge 0`
        (the tests compare the two)."""
        return pairing(-w, self.dissipative_field(w))

    def casimir_gradient(self, w: np.ndarray, k: int) -> np.ndarray:
        r""":math:`D_{c_k} = ik(-iW)^{k-1}` (so that :math:`dc_k = \langle D_{c_k}, dW\rangle`)."""
        return 1j * k * np.linalg.matrix_power(-1j * w, k - 1)

    def casimir_rate(self, w: np.ndarray, k: int) -> float:
        r"""The predicted :math:`\dot c_k = \langle D_{c_k}, \dot W\rangle = s\,(c_k, S)`,
        from the model's own metriplectic field.

        For the bi-invariant trace form it is
        :math:`\tfrac s4\langle[D_{c_k}, D_H], [D_S, D_H]\rangle`: zero for :math:`k = 2`
        (:math:`c_2 = -2S`), generally nonzero for :math:`k \ge 3` (the double bracket does
        not preserve the spectrum).
        """
        return pairing(self.casimir_gradient(w, k), self.dissipative_field(w))

    def steadiness(self, w: np.ndarray) -> float:
        r""":math:`\|[P, W]\| / (\|P\|\,\|W\|)`: 0 exactly at a steady Euler flow."""
        p = self.stream(w)
        denom = float(np.linalg.norm(p) * np.linalg.norm(w))
        if denom == 0:
            raise ValueError("the zero vorticity has no steadiness measure")
        return float(np.linalg.norm(_commutator(p, w))) / denom
