"""rpgeom: Riemann–Poisson geometry and metriplectic dynamics.

On a Poisson manifold (tensor J) with a (pseudo-)metric g on 1-forms, rpgeom builds the
contravariant Levi-Civita connection, its curvature, the curvature 4-bracket and the
metriplectic bracket (F, G) = (F, H; G, H), and turns systems into CasADi graphs and C code.
Conventions are stated in :mod:`rpgeom.curvature` and in the docs' conventions page.
"""

from . import algebras
from .brackets import AbstractFourBracket, FourBracket, KulkarniNomizuBracket, MetriplecticBracket
from .checks import CheckResult
from .connection import ContravariantConnection, ContravariantLeviCivita
from .contraction import LiePoissonContraction
from .curvature import Curvature
from .lie_algebra import LieAlgebra, LieAlgebraError
from .metric import ConstantMetric, EuclideanMetric, KillingMetric, Metric, MetricField
from .poisson import LiePoisson, PoissonStructure, PoissonTensor
from .system import MetriplecticSystem

__version__ = "0.1.0"

__all__ = [
    "algebras", "LieAlgebra", "LieAlgebraError", "PoissonStructure", "LiePoisson",
    "PoissonTensor", "Metric", "EuclideanMetric", "ConstantMetric", "KillingMetric",
    "MetricField", "ContravariantConnection", "ContravariantLeviCivita", "Curvature",
    "AbstractFourBracket", "FourBracket", "KulkarniNomizuBracket", "MetriplecticBracket",
    "CheckResult", "LiePoissonContraction", "MetriplecticSystem",
]
