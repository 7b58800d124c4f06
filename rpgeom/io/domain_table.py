r"""The ``[domain]`` table of a system file: named constraints ``expression > 0``.

Each entry becomes a :class:`~rpgeom.dynamics.declarations.Constraint`: a state constraint
if its expression involves a coordinate, else a parameter constraint (format and meaning:
:mod:`rpgeom.io.system_file`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import sympy

from rpgeom.compile.identifiers import check_name
from rpgeom.core.limits import limits
from rpgeom.dynamics.declarations import Constraint
from rpgeom.io.toml_source import TomlSource, describe_type

__all__ = ["read_domain", "DOMAIN_KEYS"]

#: The keys of a constraint written as a table.
DOMAIN_KEYS = ("expression", "message")


def _entry(src: TomlSource, name: str, spec: Any) -> tuple[Any, str | None]:
    """``(expression text, message or None)`` of one entry, in either of its forms."""
    if not isinstance(spec, dict):
        return spec, None
    src.unknown(spec, DOMAIN_KEYS, f"domain.{name}")
    if "expression" not in spec:
        raise src.fail(f"domain constraint {name!r} needs 'expression' (a string that must "
                       "be > 0 inside the domain)", name, "domain")
    message = spec.get("message")
    if message is not None and not isinstance(message, str):
        raise src.fail(f"'domain.{name}.message' must be a string, got "
                       f"{describe_type(message)}", name, "domain")
    return spec["expression"], message


def read_domain(src: TomlSource, names: Mapping[str, sympy.Expr],
                coords: tuple[sympy.Symbol, ...]
                ) -> tuple[tuple[Constraint, ...], tuple[Constraint, ...]]:
    """``(state constraints, parameter constraints)`` of the ``[domain]`` table.

    The description of each constraint is ``"<name>: <message>"``, the message defaulting
    to ``"<expression> > 0"``: it is what a refusal or a ``left_domain`` status shows.
    """
    table = src.table("domain", (), required=False)
    if table is None:
        return (), ()
    most = limits().max_constraints
    if len(table) > most:
        raise src.fail(f"{len(table)} domain constraints (limit {most}, "
                       "RPGEOM_MAX_CONSTRAINTS)", "domain")
    states: list[Constraint] = []
    params: list[Constraint] = []
    for name, spec in table.items():
        try:
            check_name(name, "domain constraint", display=True)
        except ValueError as exc:
            raise src.fail(str(exc), name, "domain") from None
        text, message = _entry(src, name, spec)
        expr = src.expression(text, names, name, "domain")
        free = expr.free_symbols
        if not free:
            raise src.fail(f"domain constraint {name!r} = {text!r} involves no coordinate or "
                           "parameter (a constant constraint is always or never met)", name,
                           "domain")
        shown = message if message is not None else f"{' '.join(str(text).split())} > 0"
        constraint = Constraint(expr, f"{name}: {shown}")
        (states if free & set(coords) else params).append(constraint)
    return tuple(states), tuple(params)
