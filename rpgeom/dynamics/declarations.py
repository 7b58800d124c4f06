"""What a system declares besides its geometry: parameters, constraints, state blocks, controls.

:class:`~rpgeom.dynamics.system.MetriplecticSystem` takes its Hamiltonian, entropy,
scale, Casimirs and constraints as expressions in named states and parameters; this
module holds the declared types (:class:`Constraint`, :func:`parameter_symbols`) and the
checks that turn the declarations into canonical form (one sympy symbol per name, state
blocks covering the state once, controls naming a block).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, final

import numpy as np
import sympy

from rpgeom.compile.identifiers import check_system_names

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["Constraint", "parameter_symbols", "updated_parameters", "parameter_number",
           "canonicalizer",
           "check_blocks", "check_controls", "check_parameter_values", "check_state_values"]


def parameter_symbols(names: Sequence[str]) -> tuple[sympy.Symbol, ...]:
    """The sympy symbols rpgeom uses for parameters (real), by name.

    Parameters
    ----------
    names : sequence of str
        Parameter names; the order of the CasADi vector ``p`` is the order of the
        system's ``parameters`` mapping, not of this call.

    Returns
    -------
    tuple of sympy.Symbol
        ``Symbol(name, real=True)`` for each name: the symbols a system matches
        expressions against.
    """
    return tuple(sympy.Symbol(n, real=True) for n in names)


@final
@dataclass(frozen=True)
class Constraint:
    """A strict inequality ``expression > 0`` that states (or parameters) must satisfy.

    Parameters
    ----------
    expression : sympy expression
        In the state coordinates and parameters (state constraints) or in the parameters
        only (parameter constraints).
    description : str
        Shown when a value violates it, e.g. ``"I1 > 0 (a moment of inertia)"``.
    """

    expression: Any
    description: str


def parameter_number(name: str, value: Any) -> float:
    """The float value of parameter ``name``: a real number (int, float, numpy or exact
    rational), finite; a bool, a string or anything else is refused naming the parameter.

    ``True`` is not 1.0 here: ``--option I1=true`` is a mistake, not a moment of inertia.
    """
    if isinstance(value, (bool, np.bool_)) or isinstance(value, (str, bytes)):
        raise ValueError(f"parameter {name!r} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"parameter {name!r} must be a real number, got "
                         f"{type(value).__name__} {str(value)[:40]!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"parameter {name} = {number} is not a finite number")
    return number


def updated_parameters(name: str, parameters: Mapping[str, float],
                       values: Mapping[str, float]) -> dict[str, float]:
    """``parameters`` with ``values`` changed (as floats), refusing names it does not have.

    Raises
    ------
    KeyError
        Naming the unknown parameter and the model's parameters.
    """
    unknown = [k for k in values if k not in parameters]
    if unknown:
        raise KeyError(f"system {name!r} has no parameter {unknown[0]!r} "
                       f"(parameters: {', '.join(parameters) or 'none'})")
    return {**parameters, **{k: parameter_number(k, v) for k, v in values.items()}}


def canonicalizer(system_name: str, coords: Sequence[sympy.Symbol],
                  parameter_names: Sequence[str]) -> Callable[[Any, str], sympy.Expr]:
    """A function ``fix(expr, what)`` mapping every free symbol to the system's own symbol.

    Symbols are matched by name (a user's ``Symbol("I1")`` and rpgeom's real
    ``Symbol("I1", real=True)`` are the same parameter); an unknown name is refused with a
    message naming ``what`` and listing the states and parameters.
    """
    names = {str(z) for z in coords}
    params = list(parameter_names)
    canon = {**{str(z): z for z in coords},
             **dict(zip(params, parameter_symbols(params), strict=True))}

    def fix(e: Any, what: str) -> sympy.Expr:
        e = sympy.sympify(e)
        unknown = sorted(str(s) for s in e.free_symbols if str(s) not in canon)
        if unknown:
            raise ValueError(f"{what} of system {system_name!r} uses undeclared symbol(s) "
                             f"{', '.join(unknown)} (states: {', '.join(sorted(names))}; "
                             f"parameters: {', '.join(params) or 'none'})")
        return e.xreplace({s: canon[str(s)] for s in e.free_symbols})

    return fix


def check_blocks(blocks: Mapping[str, Sequence[int]], dim: int) -> dict[str, tuple[int, ...]]:
    """Blocks as ``name -> index tuple``, refusing blocks that do not cover ``0..dim-1`` once."""
    out = {str(k): tuple(int(i) for i in v) for k, v in dict(blocks).items()}
    covered = sorted(i for v in out.values() for i in v)
    if out and covered != list(range(dim)):
        raise ValueError(f"state blocks {out} must cover the indices 0..{dim - 1} exactly once")
    return out


def check_controls(controls: Mapping[str, str], blocks: Mapping[str, Any],
                   system: MetriplecticSystem | None = None) -> dict[str, str]:
    """Controls as ``name -> block name``, refusing unknown blocks.

    Given the ``system`` being built, also every name of it that reaches generated C
    (:func:`rpgeom.compile.identifiers.check_system_names`: system, states, parameters,
    Casimirs, blocks, controls).
    """
    out = {str(k): str(v) for k, v in dict(controls).items()}
    for k, v in out.items():
        if v not in blocks:
            raise ValueError(f"control {k!r} refers to an unknown state block {v!r} "
                             f"(blocks: {', '.join(blocks) or 'none'})")
    if system is not None:
        check_system_names(system.name, [str(z) for z in system.poisson.coords],
                           list(system.parameters), list(system.casimirs or {}), list(blocks),
                           list(out))
    return out


def check_parameter_values(system: MetriplecticSystem, values: Mapping[str, float]) -> None:
    """Refuse non-finite parameter values and values violating the parameter constraints."""
    for k, v in values.items():
        if not math.isfinite(v):
            raise ValueError(f"parameter {k} = {v} is not a finite number")
    subs = dict(zip(system.parameter_symbols, [values[n] for n in system.parameter_names],
                    strict=True))
    for c in system.parameter_constraints:
        exact = sympy.sympify(c.expression).subs(subs)
        # a value that is not real (sqrt(I1) at I1 < 0) is outside the domain too
        val = float(exact) if exact.is_real else math.nan
        if not val > 0:
            raise ValueError(f"invalid parameters for {system.name}: {c.description} "
                             f"(got {c.expression} = {val:g})")


def check_state_values(system: MetriplecticSystem, z: Sequence[float] | np.ndarray
                       ) -> np.ndarray:
    """Validate a state (length, finiteness, domain constraints); return it as an array."""
    arr = np.asarray(z, dtype=float).reshape(-1)
    if arr.size != system.dim:
        raise ValueError(f"state of {system.name} has {system.dim} entries "
                         f"({', '.join(system.state_names)}), got {arr.size}")
    bad = [n for n, v in zip(system.state_names, arr, strict=True) if not math.isfinite(v)]
    if bad:
        raise ValueError(f"state entry {bad[0]} is not finite")
    for c, f in zip(system.state_constraints, system.constraint_functions, strict=True):
        val = float(f(arr, system.parameter_vector))
        if not val > 0:
            raise ValueError(f"state outside the domain of {system.name}: {c.description} "
                             f"(got {val:g})")
    return arr
