"""How a system was built, so that it can be rebuilt elsewhere (a dask worker, a pickle).

The plug-in registry (:func:`rpgeom.systems.get`) records on every system it builds a
:class:`Recipe`: the factory (a module-level function of the plug-in) and the keyword
options it was called with. Pickling such a system stores the recipe and the parameter
values, not the derived sympy and CasADi objects (which do not pickle), and unpickling
calls the factory again; pickle imports the factory's module by reference, so a worker
never consults the registry. A system without a recipe (or whose factory is not
importable by name, e.g. a lambda) pickles its fields instead and re-derives everything.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, final

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["Recipe", "rebuild"]


@final
@dataclass(frozen=True)
class Recipe:
    """A factory and the keyword options it was called with.

    Parameters
    ----------
    factory : callable ``factory(**options) -> MetriplecticSystem``
    options : mapping str -> value
        Keyword options of the call (system options and parameter values).
    """

    factory: Callable[..., MetriplecticSystem]
    options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def importable(self) -> bool:
        """Whether pickle can store the factory by reference (module + qualified name)."""
        module = getattr(self.factory, "__module__", None)
        qualname = getattr(self.factory, "__qualname__", "")
        if not module or "<" in qualname:
            return False
        try:
            obj: Any = importlib.import_module(module)
            for part in qualname.split("."):
                obj = getattr(obj, part)
        except (ImportError, AttributeError):
            return False
        return obj is self.factory


def rebuild(recipe: Recipe, parameters: Mapping[str, float]) -> MetriplecticSystem:
    """Call the recipe's factory and set the parameter values (the target of pickling)."""
    system = recipe.factory(**dict(recipe.options)).with_origin(recipe)
    return system.with_parameters(**dict(parameters))
