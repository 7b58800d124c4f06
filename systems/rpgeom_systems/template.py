r"""Annotated template for a new rpgeom system (copy, rename, register).

1. Pick the geometry: a registered algebra (``algebras.get("sl2")``) or your own
   ``LieAlgebra(table)`` / ``LieAlgebra.from_matrices(mats)``; wrap it in ``LiePoisson``
   (or give a general ``PoissonTensor``). Choose a metric on 1-forms.
2. Write H (and S, a Casimir or a function of one) in ``poisson.coords`` and in the
   parameter symbols from ``parameter_symbols`` (their order is the order of ``p``).
3. Register the module's ``build`` under the ``rpgeom.systems`` entry-point group in
   your package's pyproject.toml::

       [project.entry-points."rpgeom.systems"]
       my_system = "my_package.my_module:build"

   or at run time: ``rpgeom.systems.register("my_system", build)``.

This example is the sl(2,R) Lie–Poisson system with H = (H² + 4EF)/2-free quadratic
energy and the Casimir as entropy; it is not registered.
"""

from __future__ import annotations

from rpgeom import EuclideanMetric, LiePoisson, algebras
from rpgeom.dynamics.system import MetriplecticSystem, parameter_symbols


def build(a: float = 1.0, b: float = 2.0, lam: float = 0.1) -> MetriplecticSystem:
    poisson = LiePoisson(algebras.get("sl2"))          # coordinates H, E, F
    h_, e_, f_ = poisson.coords
    a_s, b_s, lam_s = parameter_symbols(["a", "b", "lam"])   # order of the vector p
    hamiltonian = a_s * h_**2 / 2 + b_s * (e_**2 + f_**2) / 2
    casimir = h_**2 + 4 * e_ * f_                       # poisson.casimirs(2) finds it
    return MetriplecticSystem(
        name="sl2_example", poisson=poisson, metric=EuclideanMetric(3),
        hamiltonian=hamiltonian, entropy=lam_s * casimir,
        parameters={"a": a, "b": b, "lam": lam},
        casimirs={"C": casimir},
    )
