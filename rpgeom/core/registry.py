"""A small generic name -> factory registry, shared by algebras and systems.

One mechanism serves every registry in rpgeom: names are unique (a second
registration of a name is refused), lookups of unknown names fail with a
"did you mean" suggestion, and plug-ins can be discovered lazily through a
Python entry-point group, so that rpgeom never imports a plug-in by name.
"""

from __future__ import annotations

import difflib
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, Generic, TypeVar

__all__ = ["Registry", "RegistryEntry"]

T = TypeVar("T")


@dataclass(frozen=True)
class RegistryEntry(Generic[T]):
    """One registered factory with its description and parameter names."""

    name: str
    factory: Callable[..., T]
    description: str = ""

    @property
    def parameters(self) -> dict[str, Any]:
        """Keyword parameters of the factory with their defaults (``None`` if required)."""
        out: dict[str, Any] = {}
        for p in inspect.signature(self.factory).parameters.values():
            if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD):
                out[p.name] = None if p.default is p.empty else p.default
        return out


@dataclass
class Registry(Generic[T]):
    """Registry of named factories.

    Parameters
    ----------
    kind : str
        What is registered ("algebra", "system"), used in error messages.
    entry_point_group : str, optional
        Entry-point group searched (once, lazily) for further factories.
    """

    kind: str
    entry_point_group: str | None = None
    _entries: dict[str, RegistryEntry[T]] = field(default_factory=dict)
    _loaded_entry_points: bool = False

    def register(self, name: str, factory: Callable[..., T], description: str = "") -> None:
        """Register ``factory`` under ``name``; a name already taken is refused."""
        if not isinstance(name, str) or not name:
            raise ValueError(f"{self.kind} name must be a non-empty string, got {name!r}")
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        if not callable(factory):
            raise TypeError(f"factory for {self.kind} {name!r} is not callable")
        doc = description or (inspect.getdoc(factory) or "").split("\n")[0]
        self._entries[name] = RegistryEntry(name, factory, doc)

    def _load_entry_points(self) -> None:
        if self._loaded_entry_points or self.entry_point_group is None:
            return
        self._loaded_entry_points = True
        for ep in metadata.entry_points(group=self.entry_point_group):
            if ep.name in self._entries:
                continue
            factory = ep.load()
            self.register(ep.name, factory)

    def entry(self, name: str) -> RegistryEntry[T]:
        """The entry registered under ``name`` (unknown names get a suggestion)."""
        self._load_entry_points()
        try:
            return self._entries[name]
        except KeyError:
            close = difflib.get_close_matches(name, list(self._entries), n=3)
            hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
            known = ", ".join(sorted(self._entries))
            raise KeyError(f"unknown {self.kind} {name!r}{hint} (known: {known})") from None

    def get(self, name: str, **params: Any) -> T:
        """Build the registered object ``name`` with keyword parameters ``params``."""
        entry = self.entry(name)
        accepted = entry.parameters
        takes_kwargs = any(
            p.kind == p.VAR_KEYWORD for p in inspect.signature(entry.factory).parameters.values()
        )
        unknown = [k for k in params if k not in accepted]
        if unknown and not takes_kwargs:
            raise TypeError(
                f"{self.kind} {name!r} has no parameter {unknown[0]!r} "
                f"(parameters: {', '.join(accepted) or 'none'})"
            )
        return entry.factory(**params)

    def names(self) -> list[str]:
        """Sorted names of everything registered (entry points included)."""
        self._load_entry_points()
        return sorted(self._entries)

    def entries(self) -> list[RegistryEntry[T]]:
        """All entries, sorted by name."""
        return [self._entries[n] for n in self.names()]

    def __contains__(self, name: object) -> bool:
        self._load_entry_points()
        return name in self._entries
