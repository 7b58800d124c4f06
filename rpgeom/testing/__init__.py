"""Law checks and assertion helpers for users' own test suites (and rpgeom's).

One call checks everything an object of a kind must satisfy and returns a
:class:`LawReport` of :class:`~rpgeom.core.checks.CheckResult` s; the ``assert_*``
wrappers raise :class:`AssertionError` naming the first failing law, the index of its
first nonzero residual and the residual's value::

    from rpgeom.testing import assert_system, check_algebra
    assert check_algebra(my_algebra).holds
    assert_system(my_system, samples=16)

========================  ==================================================================
:func:`check_algebra`     antisymmetry, Jacobi (also of a raw table), Lie–Poisson Jacobi
:func:`check_poisson`     antisymmetry of J, Jacobi identity
:func:`check_connection`  torsion-free, metric-compatible
:func:`check_curvature`   antisymmetries, pair symmetry, Bianchi I (through ``action``)
:func:`check_system`      exact conservation laws and the split of the field; sampled
                          entropy production and CasADi-vs-sympy agreement
========================  ==================================================================
"""

from rpgeom.testing.assertions import (
    assert_algebra,
    assert_bianchi,
    assert_connection,
    assert_curvature,
    assert_holds,
    assert_metric_compatible,
    assert_metriplectic,
    assert_poisson,
    assert_system,
    assert_torsion_free,
)
from rpgeom.testing.geometry_laws import (
    check_algebra,
    check_connection,
    check_curvature,
    check_poisson,
    structure_table,
)
from rpgeom.testing.report import LawReport, assert_report
from rpgeom.testing.system_laws import check_system, sample_states

__all__ = ["LawReport", "assert_report", "check_algebra", "check_poisson", "check_connection",
           "check_curvature", "check_system", "sample_states", "structure_table",
           "assert_holds", "assert_algebra", "assert_poisson", "assert_connection",
           "assert_torsion_free", "assert_metric_compatible", "assert_curvature",
           "assert_bianchi", "assert_metriplectic", "assert_system"]
