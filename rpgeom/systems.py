"""The registry of plug-in systems (``rpgeom.systems.get(name, **options)``).

Systems live outside the library, in modules registered under the entry-point
group ``rpgeom.systems`` (rpgeom's own: the ``rpgeom_systems`` package); a factory
takes keyword options and parameters and returns a
:class:`~rpgeom.dynamics.system.MetriplecticSystem`. ``register`` adds one at run time.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rpgeom.core.registry import Registry, RegistryEntry
from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["get", "names", "register", "entries", "REGISTRY"]

REGISTRY: Registry[MetriplecticSystem] = Registry("system", entry_point_group="rpgeom.systems")


def get(name: str, **options: Any) -> MetriplecticSystem:
    """Build the system ``name`` (e.g. ``get("heavy_top", entropy="linear", lam=0.1)``)."""
    return REGISTRY.get(name, **options)


def names() -> list[str]:
    return REGISTRY.names()


def entries() -> list[RegistryEntry[MetriplecticSystem]]:
    return REGISTRY.entries()


def register(name: str, factory: Callable[..., MetriplecticSystem], description: str = "") -> None:
    REGISTRY.register(name, factory, description)
