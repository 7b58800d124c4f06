"""The result of an identity check: a boolean and the residual components.

Every identity rpgeom verifies (Jacobi, torsion, metric compatibility, Bianchi,
pair symmetry, ...) returns a :class:`CheckResult`. ``holds`` is decided exactly
(sympy) unless ``tolerance`` says otherwise; ``residuals`` holds the nonzero
residual components keyed by their (zero-based) index tuple.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, final

import sympy

from rpgeom.core import display

__all__ = ["CheckResult"]


@final
@dataclass(frozen=True)
class CheckResult:
    """Outcome of an identity check.

    Attributes
    ----------
    name : str
        The identity ("torsion-free", "Bianchi I", ...).
    residuals : dict
        ``{index tuple: residual}`` of the components that do not vanish.
    formula : str
        The residual's definition, with index placement.
    tolerance : float or None
        ``None`` for an exact check; otherwise the absolute tolerance used.
    """

    name: str
    residuals: dict[Any, Any] = field(default_factory=dict)  # index tuple -> residual
    formula: str = ""
    tolerance: float | None = None

    @property
    def holds(self) -> bool:
        return not self.residuals

    def __bool__(self) -> bool:
        return self.holds

    def _repr_html_(self) -> str:
        verdict = "holds" if self.holds else f"fails at {len(self.residuals)} components"
        caption = f"{self.name}: {verdict}" + (f" ({self.formula})" if self.formula else "")
        rows = [("".join(str(i + 1) for i in k) if isinstance(k, tuple) else k, v)
                for k, v in sorted(self.residuals.items(), key=lambda kv: str(kv[0]))]
        return display.html_table(caption, ["index (1-based)", "residual"], rows)

    def first(self) -> tuple[tuple[int, ...], Any] | None:
        """The first (lowest-index) nonzero residual, or ``None``."""
        if not self.residuals:
            return None
        key = min(self.residuals)
        return key, self.residuals[key]

    def norm(self) -> float | None:
        """Euclidean norm of the residuals if they are numbers, else ``None`` (symbolic)."""
        total = 0.0
        for v in self.residuals.values():
            v = sympy.sympify(v)
            if not v.is_number:
                return None
            total += float(abs(complex(v))) ** 2
        return math.sqrt(total)

    def describe(self) -> str:
        """One line: the identity and either 'holds' or the first failing component."""
        if self.holds:
            return f"{self.name}: holds" + (" (exact)" if self.tolerance is None else
                                            f" (|residual| <= {self.tolerance:g})")
        key, value = self.first()  # type: ignore[misc]
        return (f"{self.name}: fails at index {key} (zero-based) with residual {value} "
                f"[{len(self.residuals)} nonzero components; residual = {self.formula}]")
