r"""A free rigid body in four dimensions (the so(4) top), with relaxation.

State: the six components :math:`M_{ab}` (a<b) of the angular momentum in so(4), with
the Lie–Poisson bracket of ``algebras.get("so", n=4)`` and the default sign. Diagonal
"Manakov-type" Hamiltonian :math:`H = \tfrac12\sum_{a<b} M_{ab}^2 / I_{ab}`. The Casimirs are
:math:`|M|^2` and the Pfaffian :math:`M_{12}M_{34} - M_{13}M_{24} + M_{14}M_{23}`; the entropy
:math:`S = \lambda|M|^2/2`. Which Casimirs the dissipation keeps is decided exactly by
rpgeom (:attr:`MetriplecticSystem.conserved`), not assumed.
"""

from __future__ import annotations

from rpgeom import EuclideanMetric, LiePoisson, algebras
from rpgeom.dynamics.system import Constraint, MetriplecticSystem, parameter_symbols

NAMES = ["I12", "I13", "I14", "I23", "I24", "I34", "lam"]


def build(I12: float = 1.0, I13: float = 1.5, I14: float = 2.0, I23: float = 2.5,
          I24: float = 3.0, I34: float = 3.5, lam: float = 0.1) -> MetriplecticSystem:
    """so(4) free top with S = lam |M|^2 / 2."""
    poisson = LiePoisson(algebras.get("so", n=4))
    m12, m13, m14, m23, m24, m34 = poisson.coords
    syms = parameter_symbols(NAMES)
    inertia, lam_s = syms[:6], syms[6]
    h = sum(m**2 / i for m, i in zip(poisson.coords, inertia, strict=True)) / 2
    c1 = sum(m**2 for m in poisson.coords)
    pf = m12 * m34 - m13 * m24 + m14 * m23
    return MetriplecticSystem(
        name="so4_top", poisson=poisson, metric=EuclideanMetric(6), hamiltonian=h,
        entropy=lam_s * c1 / 2,
        parameters=dict(zip(NAMES, [I12, I13, I14, I23, I24, I34, lam], strict=True)),
        dissipation_scale=4, casimirs={"M^2": c1, "Pf": pf},
        parameter_constraints=tuple(Constraint(s, f"{s} > 0 (a moment of inertia)")
                                    for s in inertia),
        description="free rigid body in 4D on so(4), S = lam |M|^2/2",
    )
