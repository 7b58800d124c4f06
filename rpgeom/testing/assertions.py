"""Assertion helpers for users' own test suites (and rpgeom's).

Each helper raises :class:`AssertionError` with a readable message naming the first
nonzero residual component and its value, e.g.::

    from rpgeom.testing import assert_bianchi
    assert_bianchi(connection.curvature())
"""

from __future__ import annotations

from typing import Any

from rpgeom.core.checks import CheckResult
from rpgeom.geometry.brackets import MetriplecticBracket
from rpgeom.geometry.connection import ContravariantConnection
from rpgeom.geometry.curvature import Curvature
from rpgeom.geometry.poisson import PoissonStructure

__all__ = ["assert_holds", "assert_poisson", "assert_torsion_free", "assert_metric_compatible",
           "assert_bianchi", "assert_metriplectic"]


def assert_holds(result: CheckResult) -> None:
    """Fail with the first nonzero residual of ``result`` unless it holds."""
    if not result.holds:
        raise AssertionError(result.describe())


def assert_poisson(poisson: PoissonStructure) -> None:
    """The Jacobi identity holds exactly."""
    assert_holds(poisson.check_jacobi())


def assert_torsion_free(connection: ContravariantConnection) -> None:
    assert_holds(connection.check_torsion_free())


def assert_metric_compatible(connection: ContravariantConnection) -> None:
    assert_holds(connection.check_metric_compatibility())


def assert_bianchi(curvature: Curvature, second: bool = True) -> None:
    """Bianchi I (and II unless ``second=False``), antisymmetry and pair symmetry hold."""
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
