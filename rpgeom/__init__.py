"""rpgeom: Riemann–Poisson geometry and metriplectic dynamics.

On a Poisson manifold (tensor J) with a (pseudo-)metric g on 1-forms, rpgeom builds the
contravariant Levi-Civita connection, its curvature, the curvature 4-bracket and the
metriplectic bracket (F, G) = (F, H; G, H), and turns systems into CasADi graphs and C code.
Conventions are stated in :mod:`rpgeom.geometry.curvature` and in the docs' conventions page.
"""

from rpgeom import (
    algebras,
    systems,  # noqa: E402  (the plug-in registry; needs MetriplecticSystem)
)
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

# a constant Metric's float form on a matrix algebra is metric.operator(representation);
# the operators without an exact counterpart are these
from rpgeom.geometry.metric_operator import BasisWeight, CallableMetric, MetricOperator, TraceForm
from rpgeom.geometry.operator_curvature import OperatorCurvature
from rpgeom.geometry.poisson import LiePoisson, PoissonStructure, PoissonTensor
from rpgeom.geometry.tensor_curvature import TensorCurvature

__version__ = "0.1.0"

__all__ = [
    "algebras", "systems", "LieAlgebra", "LieAlgebraError", "PoissonStructure", "LiePoisson",
    "PoissonTensor", "Metric", "EuclideanMetric", "ConstantMetric", "KillingMetric",
    "MetricField", "ContravariantConnection", "ContravariantLeviCivita", "Curvature",
    "TensorCurvature", "OperatorCurvature", "MetricOperator", "TraceForm", "BasisWeight",
    "CallableMetric", "FourBracket", "CurvatureFourBracket",
    "KulkarniNomizuBracket", "MetriplecticBracket",
    "CheckResult", "MetriplecticSystem", "OperatorSystem", "Constraint",
    "parameter_symbols", "Family", "simulate_batch", "BatchSettings",
]
