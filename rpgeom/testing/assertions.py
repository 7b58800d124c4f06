"""``assert_*`` wrappers: raise :class:`AssertionError` naming the first nonzero residual."""

from __future__ import annotations

from typing import Any

from rpgeom.core.checks import CheckResult
from rpgeom.geometry.brackets import MetriplecticBracket
from rpgeom.geometry.connection import ContravariantConnection
from rpgeom.geometry.curvature import Curvature
from rpgeom.geometry.poisson import PoissonStructure
from rpgeom.testing.geometry_laws import (
    check_algebra,
    check_connection,
    check_curvature,
)
from rpgeom.testing.report import assert_report
from rpgeom.testing.system_laws import check_system

__all__ = ["assert_holds", "assert_algebra", "assert_poisson", "assert_connection",
           "assert_torsion_free", "assert_metric_compatible", "assert_curvature",
           "assert_bianchi", "assert_metriplectic", "assert_system"]


def assert_holds(result: CheckResult) -> None:
    """Fail with the first nonzero residual of ``result`` unless it holds."""
    if not result.holds:
        raise AssertionError(result.describe())


def assert_algebra(algebra: Any, poisson: bool = True) -> None:
    """:func:`~rpgeom.testing.check_algebra` holds."""
    assert_report(check_algebra(algebra, poisson))


def assert_poisson(poisson: PoissonStructure) -> None:
    """The Jacobi identity holds exactly."""
    assert_holds(poisson.check_jacobi())


def assert_connection(connection: ContravariantConnection) -> None:
    """Torsion-free and metric-compatible (:func:`~rpgeom.testing.check_connection`)."""
    assert_report(check_connection(connection))


def assert_torsion_free(connection: ContravariantConnection) -> None:
    assert_holds(connection.check_torsion_free())


def assert_metric_compatible(connection: ContravariantConnection) -> None:
    assert_holds(connection.check_metric_compatibility())


def assert_curvature(curvature: Curvature, tolerance: float | None = None) -> None:
    """:func:`~rpgeom.testing.check_curvature` holds."""
    assert_report(check_curvature(curvature, tolerance))


def assert_bianchi(curvature: Any, second: bool = True) -> None:
    """The exact-tensor curvature's own identity checks: antisymmetry, pair symmetry,
    Bianchi I and (unless ``second=False``) Bianchi II, which needs :math:`DR`.

    For any :class:`~rpgeom.geometry.curvature.Curvature` (also a user's, or the operator
    one) use :func:`assert_curvature`, which works from the action alone."""
    assert_holds(curvature.check_antisymmetry())
    assert_holds(curvature.check_pair_symmetry())
    assert_holds(curvature.check_bianchi_first())
    if second:
        assert_holds(curvature.check_bianchi_second())


def assert_metriplectic(bracket: MetriplecticBracket, points: Any = None,
                        parameters: Any = None) -> None:
    """Symmetric, H in the kernel, and (at ``points``, if given) positive semi-definite."""
    assert_holds(bracket.check_symmetric())
    assert_holds(bracket.check_kernel())
    if points is not None:
        assert_holds(bracket.check_positive_semidefinite(points, parameters))


def assert_system(system: Any, samples: Any = 8, **options: Any) -> None:
    """:func:`~rpgeom.testing.check_system` holds (same options)."""
    assert_report(check_system(system, samples, **options))
