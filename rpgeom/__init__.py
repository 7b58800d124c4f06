"""rpgeom: Riemann–Poisson geometry and metriplectic dynamics.

On a Poisson manifold (tensor J) with a (pseudo-)metric g on 1-forms, rpgeom builds the
contravariant Levi-Civita connection, its curvature, the curvature 4-bracket and the
metriplectic bracket (F, G) = (F, H; G, H), and turns systems into CasADi graphs and C code.
Conventions are stated in :mod:`rpgeom.geometry.curvature` and in the docs' conventions page.

The names below are loaded on first use (PEP 562): ``import rpgeom`` costs milliseconds, so
the ``rpgeom`` command installs its signal handling before any heavy import, and a script
that needs one module does not pay for sympy, CasADi and the plug-in registry.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: Each public name and the module that defines it (one table: ``__all__`` is its keys).
_EXPORTS: dict[str, str] = {
    "algebras": "rpgeom.algebras",
    "systems": "rpgeom.systems",
    "LieAlgebra": "rpgeom.algebras.lie_algebra",
    "LieAlgebraError": "rpgeom.algebras.lie_algebra",
    "PoissonStructure": "rpgeom.geometry.poisson",
    "LiePoisson": "rpgeom.geometry.poisson",
    "PoissonTensor": "rpgeom.geometry.poisson",
    "Metric": "rpgeom.geometry.metric",
    "EuclideanMetric": "rpgeom.geometry.metric",
    "ConstantMetric": "rpgeom.geometry.metric",
    "KillingMetric": "rpgeom.geometry.metric",
    "MetricField": "rpgeom.geometry.metric",
    "ContravariantConnection": "rpgeom.geometry.connection",
    "ContravariantLeviCivita": "rpgeom.geometry.connection",
    "Curvature": "rpgeom.geometry.curvature",
    "TensorCurvature": "rpgeom.geometry.tensor_curvature",
    "OperatorCurvature": "rpgeom.geometry.operator_curvature",
    # a constant Metric's float form on a matrix algebra is metric.operator(representation);
    # the operators without an exact counterpart are these
    "MetricOperator": "rpgeom.geometry.metric_operator",
    "TraceForm": "rpgeom.geometry.metric_operator",
    "BasisWeight": "rpgeom.geometry.metric_operator",
    "CallableMetric": "rpgeom.geometry.metric_operator",
    "FourBracket": "rpgeom.geometry.brackets",
    "CurvatureFourBracket": "rpgeom.geometry.brackets",
    "KulkarniNomizuBracket": "rpgeom.geometry.brackets",
    "MetriplecticBracket": "rpgeom.geometry.brackets",
    "CheckResult": "rpgeom.core.checks",
    "MetriplecticSystem": "rpgeom.dynamics.system",
    "OperatorSystem": "rpgeom.dynamics.operator_system",
    "Constraint": "rpgeom.dynamics.declarations",
    "parameter_symbols": "rpgeom.dynamics.declarations",
    "Family": "rpgeom.dynamics.families",
    "simulate_batch": "rpgeom.batch.run",
    "BatchSettings": "rpgeom.batch.settings",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'rpgeom' has no attribute {name!r}")
    loaded = importlib.import_module(module)
    value = loaded if module == f"rpgeom.{name}" else getattr(loaded, name)
    globals()[name] = value  # the next lookup is an ordinary attribute
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


if TYPE_CHECKING:  # the static view: every name above, imported eagerly
    from rpgeom import algebras, systems
    from rpgeom.algebras.lie_algebra import LieAlgebra, LieAlgebraError
    from rpgeom.batch.run import simulate_batch
    from rpgeom.batch.settings import BatchSettings
    from rpgeom.core.checks import CheckResult
    from rpgeom.dynamics.declarations import Constraint, parameter_symbols
    from rpgeom.dynamics.families import Family
    from rpgeom.dynamics.operator_system import OperatorSystem
    from rpgeom.dynamics.system import MetriplecticSystem
    from rpgeom.geometry.brackets import (
        CurvatureFourBracket,
        FourBracket,
        KulkarniNomizuBracket,
        MetriplecticBracket,
    )
    from rpgeom.geometry.connection import ContravariantConnection, ContravariantLeviCivita
    from rpgeom.geometry.curvature import Curvature
    from rpgeom.geometry.metric import (
        ConstantMetric,
        EuclideanMetric,
        KillingMetric,
        Metric,
        MetricField,
    )
    from rpgeom.geometry.metric_operator import (
        BasisWeight,
        CallableMetric,
        MetricOperator,
        TraceForm,
    )
    from rpgeom.geometry.operator_curvature import OperatorCurvature
    from rpgeom.geometry.poisson import LiePoisson, PoissonStructure, PoissonTensor
    from rpgeom.geometry.tensor_curvature import TensorCurvature
