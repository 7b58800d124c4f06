r"""The metriplectic free rigid body on so(3) (Matterasi–Morrison relaxation).

State (L1, L2, L3), :math:`\{L^i, L^j\} = -\epsilon^{ijk}L^k`, Euclidean metric,
:math:`H = \tfrac12\sum_i L_i^2/I_i`, entropy :math:`S = \lambda|L|^2/2` (a function of the
Casimir). The derived bracket is :math:`\tfrac14(|\omega|^2\delta_{ij} - \omega_i\omega_j)`; the
dissipation scale 4 gives the Matterasi–Morrison bracket
:math:`|\omega|^2\delta_{ij} - \omega_i\omega_j`.
With :math:`\lambda > 0` the body relaxes at constant energy to rotation about the axis of
largest moment of inertia (:math:`|L|^2` grows), with :math:`\lambda < 0` to the smallest.
"""

from __future__ import annotations

from rpgeom import EuclideanMetric, LiePoisson, algebras
from rpgeom.dynamics.system import Constraint, MetriplecticSystem, parameter_symbols


def build(I1: float = 1.0, I2: float = 2.0, I3: float = 3.0, lam: float = 0.1
          ) -> MetriplecticSystem:
    """Metriplectic free rigid body, S = lam |L|^2 / 2."""
    poisson = LiePoisson(algebras.get("so3"))
    l1, l2, l3 = poisson.coords
    i1, i2, i3, lam_s = parameter_symbols(["I1", "I2", "I3", "lam"])
    h = (l1**2 / i1 + l2**2 / i2 + l3**2 / i3) / 2
    c = l1**2 + l2**2 + l3**2
    return MetriplecticSystem(
        name="rigid_body", poisson=poisson, metric=EuclideanMetric(3), hamiltonian=h,
        entropy=lam_s * c / 2, parameters={"I1": I1, "I2": I2, "I3": I3, "lam": lam},
        dissipation_scale=4, casimirs={"L^2": c},
        parameter_constraints=tuple(Constraint(s, f"{s} > 0 (a moment of inertia)")
                                    for s in (i1, i2, i3)),
        description="metriplectic free rigid body on so(3), S = lam |L|^2/2",
    )
