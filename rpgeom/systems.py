"""The registry of plug-in systems (``rpgeom.systems.get(name, **options)``).

Systems live outside the library, in modules registered under the entry-point
group ``rpgeom.systems`` (rpgeom's own: the ``rpgeom_systems`` package); a factory
takes keyword options and parameters and returns a
:class:`~rpgeom.dynamics.system.MetriplecticSystem`. ``register`` adds one at run time.

A system built by :func:`get` records its :class:`~rpgeom.dynamics.recipe.Recipe` (factory
and options), so it pickles by reference to its factory: a dask worker rebuilds it by
importing the plug-in module, without this registry.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rpgeom.core.registry import Registry, RegistryEntry
from rpgeom.dynamics.recipe import Recipe
from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["get", "names", "register", "entries", "REGISTRY"]

REGISTRY: Registry[MetriplecticSystem] = Registry("system", entry_point_group="rpgeom.systems")


def get(name: str, **options: Any) -> MetriplecticSystem:
    """Build the system ``name`` (e.g. ``get("heavy_top", entropy="linear", lam=0.1)``).

    The result records how it was built (``system.origin``), see the module docstring.
    """
    system = REGISTRY.get(name, **options)
    return system.with_origin(Recipe(REGISTRY.entry(name).factory, dict(options)))


def names() -> list[str]:
    return REGISTRY.names()


def entries() -> list[RegistryEntry[MetriplecticSystem]]:
    return REGISTRY.entries()


def register(name: str, factory: Callable[..., MetriplecticSystem], description: str = "") -> None:
    REGISTRY.register(name, factory, description)
