r"""Annotated template for a new rpgeom system (copy, rename, register, test).

1. Pick the geometry: a registered algebra (``algebras.get("sl2")``) or your own
   ``LieAlgebra(table)`` / ``LieAlgebra.from_matrices(mats)``; wrap it in ``LiePoisson``
   (or give a general ``PoissonTensor``). Choose a metric on 1-forms (``EuclideanMetric``,
   ``ConstantMetric``, ``KillingMetric`` or a ``MetricField``).
2. Write H (and S, a Casimir or a function of one) in ``poisson.coords`` and in the
   parameter symbols from ``parameter_symbols(names)``. The order of the CasADi parameter
   vector ``p`` (and of the generated C functions' ``p``) is the order of the
   ``parameters`` mapping given to :class:`~rpgeom.MetriplecticSystem`, not the order in
   which the symbols were created.
3. Optional declarations of :class:`~rpgeom.MetriplecticSystem`:

   * ``dissipation_scale``: the factor :math:`s` of :math:`(z^i, S)` (a number or an
     expression; the heavy top uses 4 to match its source, which drops the 1/4);
   * ``casimirs``: the Casimirs to monitor (default: the polynomial ones up to degree 2);
   * ``state_constraints`` / ``parameter_constraints``: :class:`~rpgeom.Constraint`
     ``(expression, description)``, meaning ``expression > 0`` (e.g. the domain of a
     logarithmic entropy, positive moments of inertia);
   * ``blocks``: named index blocks of the state covering every index once
     (``{"L": (0, 1, 2), "Gamma": (3, 4, 5)}``), and ``controls``: control name -> block
     (``{"torque": "L"}`` exports ``<name>_torque(L, Gamma, p)`` to C, the dissipative
     rate of that block);
   * ``families`` and ``criteria``: state families and published criteria for the stability
     maps (:mod:`rpgeom.dynamics.families`; see ``rpgeom_systems.heavy_top``).
4. Register the module's ``build`` under the ``rpgeom.systems`` entry-point group in
   your package's pyproject.toml::

       [project.entry-points."rpgeom.systems"]
       my_system = "my_package.my_module:build"

   or at run time: ``rpgeom.systems.register("my_system", build)``. Keyword arguments of
   ``build`` become the options of ``rpgeom.systems.get("my_system", ...)`` and of the
   command line (``--option NAME=VALUE``, ``--set NAME=VALUE`` for parameters).
5. Test it: an entry-point plug-in is picked up by the registry-parametrized laws of
   rpgeom's own test suite (``pytest tests/test_systems.py``: H conserved, the conserved
   Casimirs, :math:`\dot S \ge 0`, CasADi against sympy); in your own suite one call,
   ``rpgeom.testing.assert_system(build())``, runs the same laws. Add exact values you
   computed by hand, e.g. the bracket matrix at one state.

This example is the sl(2,R) Lie–Poisson system with the quadratic Hamiltonian
:math:`H = a h^2/2 + b (e^2 + f^2)/2` in the coordinates ``H, E, F`` and the Casimir
:math:`h^2 + 4ef` as the entropy; it is not registered. It shows the mechanics, not a good
model: sl(2,R) with the Euclidean metric has planes of negative sectional curvature, so the
metriplectic bracket is not semi-definite and :math:`\dot S \ge 0` fails at some states
(``rpgeom.testing.check_system(build())`` reports that law, after the law of the one gate:
the admissibility verdict is ``violated``, so simulate, batches, maps and codegen refuse it
without ``allow_indefinite=True``). For an admissible
system choose a compact algebra with its bi-invariant metric, or check the curvature
operator first (see the docs' admissibility notes).
"""

from __future__ import annotations

from rpgeom import EuclideanMetric, LiePoisson, MetriplecticSystem, algebras, parameter_symbols


def build(a: float = 1.0, b: float = 2.0, lam: float = 0.1) -> MetriplecticSystem:
    r"""The sl(2,R) example: :math:`H = a h^2/2 + b(e^2 + f^2)/2`, :math:`S = \lambda C`.

    Parameters
    ----------
    a, b : float
        Coefficients of the Hamiltonian.
    lam : float
        Coefficient :math:`\lambda` of the entropy :math:`S = \lambda (h^2 + 4ef)`.

    Returns
    -------
    MetriplecticSystem
        Named ``"sl2_example"``, state ``(H, E, F)``, parameter vector ``p = (a, b, lam)``
        (the order of the ``parameters`` mapping below), Euclidean metric, dissipation
        scale 1, the Casimir monitored as ``"C"``.
    """
    poisson = LiePoisson(algebras.get("sl2"))          # coordinates H, E, F
    h_, e_, f_ = poisson.coords
    a_s, b_s, lam_s = parameter_symbols(["a", "b", "lam"])
    hamiltonian = a_s * h_**2 / 2 + b_s * (e_**2 + f_**2) / 2
    casimir = h_**2 + 4 * e_ * f_                       # poisson.casimirs(2) finds it
    return MetriplecticSystem(
        name="sl2_example", poisson=poisson, metric=EuclideanMetric(3),
        hamiltonian=hamiltonian, entropy=lam_s * casimir,
        parameters={"a": a, "b": b, "lam": lam},       # this order is the order of p
        casimirs={"C": casimir},
    )
