r"""The ``[families.NAME]`` tables of a system file: state families for stability maps.

A family (:class:`rpgeom.dynamics.families.Family`) maps a grid of two numbers
:math:`(a, b)` to initial states and says how to judge where they end; here each part is
an expression of the file (format: :mod:`rpgeom.io.system_file`), evaluated for all grid
points at once by one mapped CasADi call. The callables are frozen dataclasses holding
sympy expressions, so a system read from a file pickles with its families (e.g. to
dask workers).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, final

import casadi as ca
import numpy as np
import sympy

from rpgeom.compile.casadi_bridge import to_casadi
from rpgeom.dynamics.declarations import parameter_symbols
from rpgeom.dynamics.families import Family
from rpgeom.io.toml_source import TomlSource, describe_type

__all__ = ["read_families", "RowFunction", "FamilyStates", "FamilySide", "FamilyAligned",
           "FAMILY_KEYS", "MAX_FAMILIES"]

FAMILY_KEYS = ("description", "a_label", "b_label", "start", "equilibrium", "side",
               "deviation", "target", "other", "options")
#: Most ``[families.NAME]`` tables a file may declare.
MAX_FAMILIES = 32


@final
@dataclass(frozen=True)
class RowFunction:
    """Expressions in ``symbols``, evaluated at many points in one mapped CasADi call.

    Parameters
    ----------
    symbols : tuple of sympy.Symbol
        The inputs, in the order of the columns passed to a call.
    outputs : tuple of sympy expressions
        In ``symbols`` only.
    """

    symbols: tuple[sympy.Symbol, ...]
    outputs: tuple[sympy.Expr, ...]

    def __call__(self, columns: Sequence[np.ndarray], n: int) -> np.ndarray:
        """``(n, len(outputs))`` values; ``columns[k]`` holds the ``n`` values of
        ``symbols[k]`` (or one value, broadcast)."""
        x = ca.SX.sym("x", len(self.symbols))
        table = {s: x[i] for i, s in enumerate(self.symbols)}
        out = ca.vertcat(*[to_casadi(e, table) for e in self.outputs])
        fun = ca.Function("family_rows", [x], [out])
        cols = np.array([np.broadcast_to(np.asarray(c, dtype=float), (n,)) for c in columns],
                        dtype=float).reshape(len(self.symbols), n)
        return np.asarray(fun.map(n)(cols), dtype=float).T.reshape(n, len(self.outputs))


@final
@dataclass(frozen=True)
class FamilyStates:
    """``states(a, b, **options) -> (z0, z_eq)`` of a file's family (see :class:`Family`)."""

    start: RowFunction
    equilibrium: RowFunction | None
    option_names: tuple[str, ...]

    def __call__(self, a: np.ndarray, b: np.ndarray, **options: float
                 ) -> tuple[np.ndarray, np.ndarray | None]:
        a, b = np.asarray(a, dtype=float).ravel(), np.asarray(b, dtype=float).ravel()
        cols = [a, b, *(np.asarray(float(options[k])) for k in self.option_names)]
        z0 = self.start(cols, a.size)
        z_eq = None if self.equilibrium is None else self.equilibrium(cols, a.size)
        return z0, z_eq


@final
@dataclass(frozen=True)
class FamilySide:
    """``side(z) -> (N,)``: the ``side`` expression of a file's family at end states."""

    value: RowFunction

    def __call__(self, z: np.ndarray) -> np.ndarray:
        z = np.atleast_2d(np.asarray(z, dtype=float))
        return self.value(list(z.T), z.shape[0])[:, 0]


@final
@dataclass(frozen=True)
class FamilyAligned:
    """``aligned(z, tol) -> (N,) bool``: the ``deviation`` expression is below ``tol``."""

    deviation: RowFunction

    def __call__(self, z: np.ndarray, tol: float) -> np.ndarray:
        z = np.atleast_2d(np.asarray(z, dtype=float))
        return self.deviation(list(z.T), z.shape[0])[:, 0] < tol


def _text(src: TomlSource, table: Mapping[str, Any], key: str, default: str, sec: str) -> str:
    value = table.get(key, default)
    if not isinstance(value, str):
        raise src.fail(f"'{sec}.{key}' must be a string, got {describe_type(value)}", key, sec)
    return value


def _options(src: TomlSource, table: Mapping[str, Any], sec: str) -> dict[str, float]:
    raw = table.get("options", {})
    if not isinstance(raw, dict):
        raise src.fail(f"'{sec}.options' must be a table of numbers, got {describe_type(raw)}",
                       "options", sec)
    out: dict[str, float] = {}
    for k, v in raw.items():
        src.identifier(k, "family option", k, sec)
        if k in ("a", "b"):
            raise src.fail(f"family option {k!r} clashes with the family variable {k}", k, sec)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise src.fail(f"family option {k} must be a finite number, got {v!r}", k, sec)
        out[k] = float(v)
    return out


def _row(src: TomlSource, table: Mapping[str, Any], key: str, names: dict[str, sympy.Expr],
         symbols: tuple[sympy.Symbol, ...], size: int | None, sec: str) -> RowFunction:
    raw = table[key]
    if size is not None:  # a state: one expression per coordinate
        if not isinstance(raw, list) or len(raw) != size:
            got = f"{len(raw)} entries" if isinstance(raw, list) else describe_type(raw)
            raise src.fail(f"'{sec}.{key}' must be an array of {size} expressions (one per "
                           f"coordinate), got {got}", key, sec)
        exprs = tuple(src.expression(v, names, key, sec) for v in raw)
    else:
        exprs = (src.expression(raw, names, key, sec),)
    return RowFunction(symbols, exprs)


def _family(src: TomlSource, name: str, table: Any, coords: tuple[sympy.Symbol, ...]) -> Family:
    sec = f"families.{name}"
    if not isinstance(table, dict):
        raise src.fail(f"family {name!r} must be a table ([{sec}]), got {describe_type(table)}",
                       name, "families")
    src.unknown(table, FAMILY_KEYS, sec)
    if "start" not in table:
        raise src.fail(f"[{sec}] needs 'start' (the initial state: one expression in a, b "
                       "and the options per coordinate)", name, "families")
    options = _options(src, table, sec)
    variables = ["a", "b", *options]
    symbols = parameter_symbols(variables)
    names = dict(zip(variables, symbols, strict=True))
    start = _row(src, table, "start", names, symbols, len(coords), sec)
    equilibrium = (_row(src, table, "equilibrium", names, symbols, len(coords), sec)
                   if "equilibrium" in table else None)
    on_states = {str(z): z for z in coords}
    side = _row(src, {"side": table.get("side", 1)}, "side", on_states, coords, None, sec)
    deviation = _row(src, {"deviation": table.get("deviation", 0)}, "deviation", on_states,
                     coords, None, sec)
    return Family(
        name=name, a_label=_text(src, table, "a_label", "a", sec),
        b_label=_text(src, table, "b_label", "b", sec),
        states=FamilyStates(start, equilibrium, tuple(options)),
        description=_text(src, table, "description", "", sec),
        aligned=FamilyAligned(deviation), side=FamilySide(side), defaults=options,
        target=_text(src, table, "target", "on_target", sec),
        other=_text(src, table, "other", "other", sec))


def read_families(src: TomlSource, coords: tuple[sympy.Symbol, ...]) -> dict[str, Family]:
    """The ``[families.NAME]`` tables as ``name -> Family`` (empty without any)."""
    table = src.table("families", (), required=False)
    if table is None:
        return {}
    if len(table) > MAX_FAMILIES:
        raise src.fail(f"{len(table)} families (limit {MAX_FAMILIES})", "families")
    out = {}
    for name, spec in table.items():
        src.identifier(name, "family name", name, "families")
        out[name] = _family(src, name, spec, coords)
    return out
