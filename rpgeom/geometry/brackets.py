r"""4-brackets and the metriplectic 2-bracket derived from them.

* :class:`FourBracket` (abstract): a 4-bracket by its components :math:`T^{ijkl}(z)`.
* :class:`CurvatureFourBracket`: :math:`(F,K;G,N) = R^{ijkl}\,F_i K_j G_k N_l` from the exact
  curvature tensors (convention of :mod:`rpgeom.geometry.curvature`).
* :class:`KulkarniNomizuBracket`:
  :math:`(F,K;G,N) = \sigma(dF,dG)\mu(dK,dN) - \sigma(dF,dN)\mu(dK,dG)
  + \mu(dF,dG)\sigma(dK,dN) - \mu(dF,dN)\sigma(dK,dG)` (Morrison & Updike 2024).
* :class:`MetriplecticBracket`: :math:`(F,G) = (F,H;G,H)`, i.e. the symmetric matrix
  :math:`M^{ik} = R^{ijkl}\,\partial_j H\,\partial_l H` with :math:`(F,G) = M^{ik}F_iG_k`.
  Symmetric by pair symmetry; :math:`M\,\nabla H = 0` by antisymmetry, so :math:`(F,H) = 0`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, final

import numpy as np
import sympy

from rpgeom.core import display
from rpgeom.core.checks import CheckResult
from rpgeom.core.exact import is_zero
from rpgeom.core.symbolic_cost import check_derivation
from rpgeom.geometry.tensor_curvature import TensorCurvature

__all__ = ["FourBracket", "CurvatureFourBracket", "KulkarniNomizuBracket", "MetriplecticBracket"]


class FourBracket(ABC):
    """A 4-bracket given by its contravariant components :math:`T^{ijkl}(z)`.

    Implementations give ``coords`` and the one abstract method :meth:`components`.
    """

    coords: tuple[sympy.Symbol, ...]

    @abstractmethod
    def components(self) -> Mapping[tuple[int, int, int, int], Any]:
        """Nonzero :math:`T^{ijkl}` as a read-only mapping ``{(i, j, k, l): expression}``."""

    def __call__(self, f: Any, k: Any, g: Any, n: Any) -> sympy.Expr:
        """:math:`(F,K;G,N) = T^{ijkl}\\,F_i K_j G_k N_l`."""
        grads = [[sympy.diff(sympy.sympify(h), z) for z in self.coords] for h in (f, k, g, n)]
        total = sympy.Integer(0)
        for (i, j, kk, l), v in self.components().items():
            total += v * grads[0][i] * grads[1][j] * grads[2][kk] * grads[3][l]
        return sympy.expand(total)

    def four_tensor(self) -> sympy.Array:
        """:math:`T^{ijkl}` as a dense rank-4 sympy Array."""
        n = len(self.coords)
        arr = np.full((n,) * 4, sympy.Integer(0), dtype=object)
        for idx, v in self.components().items():
            arr[idx] = v
        return sympy.Array(arr.tolist())


@final
@dataclass(frozen=True, eq=False)
class CurvatureFourBracket(FourBracket):
    """The curvature 4-bracket :math:`(F,K;G,N) = R^{ijkl}F_iK_jG_kN_l` of ``curvature``."""

    curvature: TensorCurvature

    @property
    def coords(self) -> tuple[sympy.Symbol, ...]:  # type: ignore[override]
        return self.curvature.coords

    def components(self) -> Mapping[tuple[int, int, int, int], Any]:
        return self.curvature.components()


@final
@dataclass(frozen=True, eq=False, init=False)
class KulkarniNomizuBracket(FourBracket):
    r"""Kulkarni–Nomizu 4-bracket of two symmetric contravariant tensors :math:`\sigma, \mu`:

    :math:`T^{ijkl} = \sigma^{ik}\mu^{jl} - \sigma^{il}\mu^{jk}
    + \mu^{ik}\sigma^{jl} - \mu^{il}\sigma^{jk}`.

    Parameters
    ----------
    sigma, mu : (n, n) array_like
        Symmetric; stored as sympy Matrices.
    coords : sequence of sympy.Symbol
    """

    sigma: sympy.Matrix
    mu: sympy.Matrix
    coords: tuple[sympy.Symbol, ...]

    def __init__(self, sigma: Any, mu: Any, coords: Any = ()) -> None:
        s, m = sympy.Matrix(sigma), sympy.Matrix(mu)
        object.__setattr__(self, "coords", tuple(coords))
        n = len(self.coords)
        for name, x in (("sigma", s), ("mu", m)):
            if x.shape != (n, n):
                raise ValueError(f"{name} must be {n}x{n} (one row per coordinate), got {x.shape}")
            if not all(is_zero(x[i, j] - x[j, i]) for i in range(n) for j in range(n)):
                raise ValueError(f"{name} is not symmetric")
        object.__setattr__(self, "sigma", s)
        object.__setattr__(self, "mu", m)

    def components(self) -> dict[tuple[int, int, int, int], Any]:
        s, m = self.sigma, self.mu
        n = len(self.coords)
        out = {}
        for i in range(n):
            for j in range(n):
                for k in range(n):
                    for l in range(n):
                        v = sympy.expand(s[i, k] * m[j, l] - s[i, l] * m[j, k]
                                         + m[i, k] * s[j, l] - m[i, l] * s[j, k])
                        if v != 0:
                            out[(i, j, k, l)] = v
        return out


@final
@dataclass(frozen=True, eq=False, init=False)
class MetriplecticBracket:
    """The metriplectic bracket :math:`(F,G) = (F,H;G,H)` of a 4-bracket and a Hamiltonian.

    Parameters
    ----------
    bracket : TensorCurvature or FourBracket
        A curvature is wrapped in :class:`CurvatureFourBracket`.
    hamiltonian : sympy expression in the coordinates (may contain parameters).
    """

    bracket: FourBracket
    hamiltonian: sympy.Expr

    def __init__(self, bracket: TensorCurvature | FourBracket, hamiltonian: Any) -> None:
        b = CurvatureFourBracket(bracket) if isinstance(bracket, TensorCurvature) else bracket
        if not isinstance(b, FourBracket):
            raise TypeError("MetriplecticBracket needs a TensorCurvature or a 4-bracket")
        object.__setattr__(self, "bracket", b)
        object.__setattr__(self, "hamiltonian", sympy.sympify(hamiltonian))

    @property
    def coords(self) -> tuple[sympy.Symbol, ...]:
        return self.bracket.coords

    def matrix(self) -> sympy.Matrix:
        """:math:`M^{ik} = R^{ijkl}\\,\\partial_jH\\,\\partial_lH` (a copy).

        So :math:`(F,G) = M^{ik}F_iG_k`; derived once and cached.
        """
        return self._matrix.copy()

    def _repr_latex_(self) -> str:
        r""":math:`M^{ik}` with :math:`(F, G) = M^{ik} F_i G_k`."""
        return display.latex_matrix(self.matrix(), "M")

    @cached_property
    def _matrix(self) -> sympy.Matrix:
        """:math:`M^{ik} = R^{ijkl}\\,\\partial_jH\\,\\partial_lH`.

        So :math:`(F,G) = M^{ik}F_iG_k`.
        """
        z = self.coords
        n = len(z)
        check_derivation(self.hamiltonian, z)  # before differentiating: refused in one line
        dh = [sympy.diff(self.hamiltonian, x) for x in z]
        m = sympy.zeros(n, n)
        for (i, j, k, l), v in self.bracket.components().items():
            if dh[j] != 0 and dh[l] != 0:
                m[i, k] += v * dh[j] * dh[l]
        return m.applyfunc(lambda e: sympy.factor(sympy.cancel(sympy.expand(e))))

    def __call__(self, f: Any, g: Any) -> sympy.Expr:
        m = self.matrix()
        z = self.coords
        df = [sympy.diff(sympy.sympify(f), x) for x in z]
        dg = [sympy.diff(sympy.sympify(g), x) for x in z]
        n = len(z)
        return sympy.expand(sum((df[i] * m[i, k] * dg[k] for i in range(n) for k in range(n)),
                                sympy.Integer(0)))

    def check_symmetric(self) -> CheckResult:
        """Residual :math:`M^{ik} - M^{ki}`."""
        m = self.matrix()
        n = m.shape[0]
        res: dict[tuple[int, ...], Any] = {
            (i, k): sympy.simplify(m[i, k] - m[k, i]) for i in range(n) for k in range(n)
            if not is_zero(m[i, k] - m[k, i])}
        return CheckResult("symmetric", res, "M^{ik} - M^{ki}")

    def check_kernel(self) -> CheckResult:
        """Residual :math:`M^{ik}\\partial_k H` (zero means :math:`(F, H) = 0` for every F)."""
        m = self.matrix()
        dh = [sympy.diff(self.hamiltonian, x) for x in self.coords]
        res: dict[tuple[int, ...], Any] = {}
        for i in range(m.shape[0]):
            r = sum((m[i, k] * dh[k] for k in range(m.shape[0])), sympy.Integer(0))
            if not is_zero(r):
                res[(i,)] = sympy.simplify(r)
        return CheckResult("H in the kernel", res, "M^{ik} d_k H")

    def signature(self, point: Sequence[float] | np.ndarray,
                  parameters: dict[Any, float] | None = None,
                  tol: float = 1e-10) -> tuple[int, int, int]:
        """(positive, negative, zero) eigenvalue counts of :math:`M` at a numeric point."""
        subs = dict(zip(self.coords, point, strict=True))
        subs.update(parameters or {})
        mn = np.array(self.matrix().subs(subs).evalf(), dtype=float)
        ev = np.linalg.eigvalsh((mn + mn.T) / 2)
        scale = max(1.0, float(np.abs(ev).max()))
        return (int((ev > tol * scale).sum()), int((ev < -tol * scale).sum()),
                int((np.abs(ev) <= tol * scale).sum()))

    def check_positive_semidefinite(self, points: Sequence[Sequence[float]] | np.ndarray,
                                    parameters: dict[Any, float] | None = None,
                                    tol: float = 1e-10) -> CheckResult:
        """Numerically: no negative eigenvalue of :math:`M` at ``points``.

        "Negative" means below ``-tol * max|eig|``.

        Residual: ``{(point number,): smallest eigenvalue}`` where it is negative.
        """
        res: dict[tuple[int, ...], Any] = {}
        for p, point in enumerate(points):
            subs = dict(zip(self.coords, point, strict=True))
            subs.update(parameters or {})
            mn = np.array(self.matrix().subs(subs).evalf(), dtype=float)
            ev = np.linalg.eigvalsh((mn + mn.T) / 2)
            if ev.min() < -tol * max(1.0, float(np.abs(ev).max())):
                res[(p,)] = float(ev.min())
        return CheckResult("positive semi-definite", res, "min eigenvalue of M", tolerance=tol)
