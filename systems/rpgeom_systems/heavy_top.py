r"""The metriplectic heavy top on so(3) ⋉ R³.

State (L1, L2, L3, Γ1, Γ2, Γ3), Lie–Poisson bracket with the default sign (the
heavy-top bracket :math:`\{F,G\} = -\epsilon_{ijk}L^iF_{L^j}G_{L^k}
- \epsilon_{ijk}\Gamma^i(F_{L^j}G_{\Gamma^k} - G_{L^j}F_{\Gamma^k})`), Euclidean metric,
symmetric top :math:`I_2 = I_1` (or ``I2`` given),

.. math:: H = \tfrac12\Big(\frac{L_1^2}{I_1} + \frac{L_2^2}{I_2} + \frac{L_3^2}{I_3}\Big)
          + \xi\,\Gamma_3, \qquad S = C(\Gamma\cdot L),

with :math:`C(x) = \lambda x` (``"linear"``), :math:`\lambda\log x` (``"log"``, only where
:math:`\Gamma\cdot L > 0`) or :math:`\lambda x^2/2` (``"quadratic"``). The curvature bracket is
:math:`\tfrac14(|\omega|^2\delta_{ij} - \omega_i\omega_j)`; the dissipation scale 4 makes the
equations of motion those printed in the source thesis, which drops the 1/4.

Stability-map hooks (:mod:`rpgeom.dynamics.families`): the families ``"equilibrium"``
(a = :math:`L_3^*`, b = :math:`\Gamma_3^*`: the equilibrium
:math:`z^* = (0, 0, L_3^*, 0, 0, \Gamma_3^*)` perturbed at fixed :math:`|\Gamma|` by
``delta`` = 0.05 rad and ``delta_L`` = 0.05, linearized at :math:`z^*`) and ``"tilt_spin"``
(a = tilt :math:`\theta`, b = :math:`L_3`: :math:`\Gamma = g(\sin\theta, 0, \cos\theta)`,
``g`` = 3, :math:`L = (\ell_1, 0, L_3)`, ``l1`` = 0.1, linearized at the relaxed state). An
end state is ``"upright"`` if it converged with :math:`\Gamma_3 > 0` and
:math:`\sqrt{\Gamma_1^2+\Gamma_2^2} <` ``align_tol`` :math:`|\Gamma|`, else
``"inverted/other"``. The thesis' printed criteria (:func:`printed_criteria`) come with the
linear and logarithmic entropies of the symmetric top.
"""

from __future__ import annotations

from functools import partial

import numpy as np
import sympy

from rpgeom import (
    Constraint,
    EuclideanMetric,
    Family,
    LiePoisson,
    MetriplecticSystem,
    algebras,
    parameter_symbols,
)

ENTROPIES = ("linear", "log", "quadratic")


def build(entropy: str = "linear", I1: float = 1.0, I3: float = 2.0, xi: float = 1.0,
          lam: float = 0.1, I2: float | None = None) -> MetriplecticSystem:
    """Metriplectic heavy top (symmetric unless I2 is given); entropy C(Γ·L) of the given kind.

    Parameters
    ----------
    entropy : {"linear", "log", "quadratic"}
        The function C of the entropy S = C(Γ·L).
    I1, I3, xi, lam : float
        Moments of inertia, gravity coefficient ξ, entropy coefficient λ (the order of the
        parameter vector ``p``; ``I2`` is appended when given).
    I2 : float, optional
        Second moment of inertia (default: equal to I1, the symmetric top).

    Returns
    -------
    MetriplecticSystem
        With the state families and (for the linear and log entropies of the symmetric
        top) the printed criteria of the module docstring.
    """
    if entropy not in ENTROPIES:
        raise ValueError(f"unknown entropy {entropy!r} for heavy_top (choose from "
                         f"{', '.join(ENTROPIES)})")
    poisson = LiePoisson(algebras.get("heavy_top"))
    l1, l2, l3, g1, g2, g3 = poisson.coords
    names = ["I1", "I3", "xi", "lam"] + (["I2"] if I2 is not None else [])
    values = [I1, I3, xi, lam] + ([I2] if I2 is not None else [])
    sym = dict(zip(names, parameter_symbols(names), strict=True))
    i2 = sym.get("I2", sym["I1"])
    h = (l1**2 / sym["I1"] + l2**2 / i2 + l3**2 / sym["I3"]) / 2 + sym["xi"] * g3
    x = g1 * l1 + g2 * l2 + g3 * l3
    lam_s = sym["lam"]
    s = {"linear": lam_s * x, "log": lam_s * sympy.log(x), "quadratic": lam_s * x**2 / 2}[entropy]
    domain = (Constraint(x, "Gamma.L > 0 (the entropy lam*log(Gamma.L) needs it)"),) \
        if entropy == "log" else ()
    positive = tuple(Constraint(sym[n], f"{n} > 0 (a moment of inertia)")
                     for n in names if n.startswith("I"))
    return MetriplecticSystem(
        name="heavy_top", poisson=poisson, metric=EuclideanMetric(6), hamiltonian=h, entropy=s,
        parameters=dict(zip(names, values, strict=True)), dissipation_scale=4,
        casimirs={"Gamma^2": g1**2 + g2**2 + g3**2, "Gamma.L": x},
        state_constraints=domain, parameter_constraints=positive,
        blocks={"L": (0, 1, 2), "Gamma": (3, 4, 5)}, controls={"torque": "L"},
        description=f"metriplectic heavy top on so(3)xR3, S = C(Gamma.L), C {entropy}",
        families=FAMILIES,
        criteria=partial(printed_criteria, kind=entropy)
        if entropy in ("linear", "log") and I2 is None else None,
    )


# -- stability-map hooks: state families and the thesis' printed criteria ----------------------
def _aligned(z: np.ndarray, tol: float) -> np.ndarray:
    """Γ along the axis: :math:`\\sqrt{\\Gamma_1^2+\\Gamma_2^2} <` tol :math:`|\\Gamma|`."""
    perp = np.hypot(z[..., 3], z[..., 4])
    return perp < tol * np.maximum(np.linalg.norm(z[..., 3:], axis=-1), 1e-300)


def _side(z: np.ndarray) -> np.ndarray:
    """The sign of Γ3 (> 0: upright)."""
    return np.sign(z[..., 5])


def tilt_spin(a: np.ndarray, b: np.ndarray, *, gamma: float = 3.0, l1: float = 0.1
              ) -> tuple[np.ndarray, None]:
    """Γ = g(sin θ, 0, cos θ), L = (l1, 0, L3) for a = θ, b = L3; linearized where it relaxes."""
    z = np.zeros((a.size, 6))
    z[:, 0], z[:, 2] = l1, b
    z[:, 3], z[:, 5] = gamma * np.sin(a), gamma * np.cos(a)
    return z, None


def perturbed_equilibrium(a: np.ndarray, b: np.ndarray, *, delta: float = 0.05,
                          delta_L: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """z* = (0, 0, L3*, 0, 0, Γ3*) for a = L3*, b = Γ3*, started at Γ = Γ3*(sin δ, 0, cos δ),
    L = (δ_L, 0, L3*) (fixed |Γ|); linearized at z*."""
    eq = np.zeros((a.size, 6))
    eq[:, 2], eq[:, 5] = a, b
    z = eq.copy()
    z[:, 0] = delta_L
    z[:, 3], z[:, 5] = b * np.sin(delta), b * np.cos(delta)
    return z, eq


FAMILIES = {
    "tilt_spin": Family(
        name="tilt_spin", a_label="tilt angle theta of Gamma [rad]", b_label="initial spin L3",
        states=tilt_spin, description="Gamma = g(sin th, 0, cos th), L = (l1, 0, L3)",
        aligned=_aligned, side=_side, defaults={"gamma": 3.0, "l1": 0.1},
        target="upright", other="inverted/other"),
    "equilibrium": Family(
        name="equilibrium", a_label="L3*", b_label="Gamma3*", states=perturbed_equilibrium,
        description="z* = (0,0,L3*,0,0,G3*); start Gamma = G3*(sin d, 0, cos d), "
                    "L = (dL, 0, L3*)",
        aligned=_aligned, side=_side, defaults={"delta": 0.05, "delta_L": 0.05},
        target="upright", other="inverted/other"),
}


def printed_criteria(system: MetriplecticSystem, z: np.ndarray, p: np.ndarray, *, kind: str
                     ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The thesis' printed linear-stability criteria at equilibria ``z`` (``(N, 6)``).

    Stated for :math:`I_3 = 2I_1` (none otherwise) at :math:`(L_3^*, \\Gamma_3^*)`:

    * ``C = λx``: "stable iff :math:`(L_3^*)^2 \\ge 4\\Gamma_3^* I_1\\xi`" (for a real square
      root; for a complex root the thesis says "always stable"), returned both as the bare
      inequality and with the complex-root clause (discriminant
      :math:`-4I_1^2L^2 + \\Gamma^2L^2\\lambda^2 + 16\\Gamma I_1^3\\xi < 0`);
    * ``C = λ log x``: ":math:`\\Gamma_3^*(L_3^*)^2 > 4I_1\\xi`", stated for
      :math:`L_3^*, \\Gamma_3^* > 0` ("the realizable equilibrium conditions").

    They are compared with, never used for, the computed classification.
    """
    names = system.parameter_names
    if "I2" in names:
        return {}
    I1, I3, xi, lam = (p[:, names.index(k)] for k in ("I1", "I3", "xi", "lam"))
    if not np.allclose(I3, 2 * I1):
        return {}
    L3, G3 = z[:, 2], z[:, 5]
    if kind == "linear":
        ineq = L3 ** 2 >= 4 * G3 * I1 * xi
        disc = -4 * I1 ** 2 * L3 ** 2 + G3 ** 2 * L3 ** 2 * lam ** 2 + 16 * G3 * I1 ** 3 * xi
        every = np.ones(L3.shape, dtype=bool)
        return {"(L3*)^2 >= 4 G3* I1 xi": (ineq, every),
                "(L3*)^2 >= 4 G3* I1 xi or complex root": (ineq | (disc < 0), every)}
    return {"G3* (L3*)^2 > 4 I1 xi": (G3 * L3 ** 2 > 4 * I1 * xi, (L3 > 0) & (G3 > 0))}
