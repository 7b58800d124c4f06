r"""A rigid body in an ideal fluid (Kirchhoff's equations) on se(3), with relaxation.

State (L1, L2, L3, P1, P2, P3): angular and linear impulse. Lie–Poisson bracket of
se(3) = so(3) ⋉ R³ with the default sign (:math:`\dot L = L\times\omega + P\times v`,
:math:`\dot P = P\times\omega`), Euclidean metric, diagonal added-mass Hamiltonian

.. math:: H = \tfrac12\sum_i \frac{L_i^2}{I_i} + \tfrac12\sum_i \frac{P_i^2}{m_i}.

The Casimirs are :math:`|P|^2` and :math:`P\cdot L`; the entropy :math:`S = \lambda\,P\cdot L`
makes the body relax at constant energy and constant :math:`|P|` towards a steady motion, like the
heavy top (the curvature bracket again lives on the L block only).
"""

from __future__ import annotations

from rpgeom import EuclideanMetric, LiePoisson, algebras
from rpgeom.dynamics.system import Constraint, MetriplecticSystem, parameter_symbols

NAMES = ["I1", "I2", "I3", "m1", "m2", "m3", "lam"]


def build(I1: float = 1.0, I2: float = 2.0, I3: float = 3.0, m1: float = 1.0, m2: float = 1.5,
          m3: float = 2.0, lam: float = 0.1) -> MetriplecticSystem:
    """Kirchhoff body in an ideal fluid on se(3) with S = lam P.L."""
    poisson = LiePoisson(algebras.get("se3"))
    l1, l2, l3, p1, p2, p3 = poisson.coords
    i1, i2, i3, ma, mb, mc, lam_s = parameter_symbols(NAMES)
    h = (l1**2 / i1 + l2**2 / i2 + l3**2 / i3 + p1**2 / ma + p2**2 / mb + p3**2 / mc) / 2
    pl = p1 * l1 + p2 * l2 + p3 * l3
    return MetriplecticSystem(
        name="kirchhoff", poisson=poisson, metric=EuclideanMetric(6), hamiltonian=h,
        entropy=lam_s * pl,
        parameters=dict(zip(NAMES, [I1, I2, I3, m1, m2, m3, lam], strict=True)),
        dissipation_scale=4, casimirs={"P^2": p1**2 + p2**2 + p3**2, "P.L": pl},
        blocks={"L": (0, 1, 2), "P": (3, 4, 5)}, controls={"torque": "L"},
        parameter_constraints=tuple(Constraint(s, f"{s} > 0 (inertia / added mass)")
                                    for s in (i1, i2, i3, ma, mb, mc)),
        description="rigid body in an ideal fluid (Kirchhoff) on se(3), S = lam P.L",
    )
