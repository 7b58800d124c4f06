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
"""

from __future__ import annotations

import sympy

from rpgeom import EuclideanMetric, LiePoisson, algebras
from rpgeom.dynamics.system import Constraint, MetriplecticSystem, parameter_symbols

ENTROPIES = ("linear", "log", "quadratic")


def build(entropy: str = "linear", I1: float = 1.0, I3: float = 2.0, xi: float = 1.0,
          lam: float = 0.1, I2: float | None = None) -> MetriplecticSystem:
    """Metriplectic heavy top (symmetric unless I2 is given); entropy C(Γ·L) of the given kind."""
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
    )
