"""Every resource budget of rpgeom in one place: :class:`Limits`, read with :func:`limits`.

A budget bounds work that input could make unbounded (an exponent, a dimension, a file
size, a number of steps) and is checked *before* that work starts, where the input enters.
Each is a field of the frozen dataclass :class:`Limits`; its metadata carries what it bounds
and its environment variable, ``RPGEOM_`` followed by the field name in capitals
(``max_steps`` is ``RPGEOM_MAX_STEPS``). docs/limits.rst lists them all in one table, which
a test compares with the fields.

The environment is read **once**, at the first call of :func:`limits` (not when a module is
imported): a value that is not an integer, is below the field's minimum, or an
``RPGEOM_MAX_*`` variable that names no limit is a :class:`LimitsError` naming the
variable. Later changes of ``os.environ`` are not seen; change limits in code with

>>> from rpgeom.core.limits import limits, scoped_limits
>>> with scoped_limits(max_matrix_size=8):
...     limits().max_matrix_size
8

A scope is held in a :class:`contextvars.ContextVar`: it applies to the current thread (or
asyncio task) until the ``with`` block ends, by an exception too, and a thread started
inside it sees the environment's values unless it runs in a copy of the context
(:func:`contextvars.copy_context`).
"""

from __future__ import annotations

import contextvars
import difflib
import os
import threading
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field, fields, replace
from typing import Any, final

__all__ = ["Limits", "LimitsError", "ExactWorkBudgetError", "limits", "scoped_limits",
           "limits_from_environ", "environment_variable", "check_work"]

_PREFIX = "RPGEOM_"


class LimitsError(ValueError):
    """A limit of a bad value: not an integer, or below its minimum (names the variable)."""


class ExactWorkBudgetError(ValueError):
    """Estimated exact or symbolic work above its budget, refused before it starts.

    The message is one line naming the work, the estimate, the budget and its environment
    variable (and, for an exact curvature, the operator curvature as the alternative).
    """


def _limit(default: int, meaning: str, minimum: int = 1) -> Any:
    return field(default=default, metadata={"meaning": meaning, "minimum": minimum})


@final
@dataclass(frozen=True)
class Limits:
    """The resource budgets; every field an integer with a minimum (1 unless stated).

    The meaning, default and environment variable of each field are in its metadata
    (``dataclasses.fields(Limits)``: ``f.metadata["meaning"]``, ``f.metadata["minimum"]``)
    and in the table of docs/limits.rst.

    Raises
    ------
    LimitsError
        If a field is not an ``int`` (bools refused) or is below its minimum.
    """

    # -- the expression parser (rpgeom.io.expressions) -------------------------------------
    max_expression_length: int = _limit(
        10_000, "characters of one expression")
    max_expression_nodes: int = _limit(
        5_000, "syntax nodes of one expression")
    max_expression_depth: int = _limit(
        100, "nesting depth of one expression (a chain of + - or of * / is one level)")
    max_expression_digits: int = _limit(
        100, "digits of a number literal in an expression, and the size of its decimal "
        "exponent")
    max_expression_exponent: int = _limit(
        1_000, "size of a numeric exponent k in an expression (x**k)")
    max_expression_number_bits: int = _limit(
        10_000, "bits of an exact number in an expression, literal or computed (about 3000 "
        "decimal digits)")
    max_expanded_terms: int = _limit(
        100_000, "monomials an expression would have once expanded, estimated without "
        "expanding ((L1+L2+L3+1)**1000 is refused)")
    max_function_calls: int = _limit(
        100, "calls of non-polynomial functions (sqrt, exp, ...) in one expression")
    # -- system files (rpgeom.io) and names ------------------------------------------------
    max_file_bytes: int = _limit(
        1 << 20, "bytes of a system file")
    max_casimirs: int = _limit(
        64, "[casimirs] of a system file")
    max_constraints: int = _limit(
        64, "[domain] constraints of a system file")
    max_name_length: int = _limit(
        64, "characters of a name (system, state, parameter, Casimir, block, control)")
    # -- algebras and geometry -------------------------------------------------------------
    max_algebra_dim: int = _limit(
        500, "dimension of an exact structure-constant table: a registered table family "
        "(so:n has n(n-1)/2, heisenberg:m has 2m+1) before it is built, a matrix family's "
        "table when it is materialised")
    max_matrix_size: int = _limit(
        256, "matrix size N of a matrix family (su, so, sl, u: N = n; sp: N = 2n)")
    max_number_text: int = _limit(
        100, "characters of a number in an algebra spec, --metric diag:, --z0, --set, "
        "--option")
    max_decimal_exponent: int = _limit(
        100, "size of the decimal exponent of a number made exact (an algebra parameter, a "
        "--metric diag: entry; 1e999999999 is refused)", minimum=0)
    max_exact_curvature_dim: int = _limit(
        120, "dimension up to which an operator curvature builds the exact Lie-Poisson "
        "structure and metric")
    max_exact_work: int = _limit(
        300_000_000, "estimated operations of one exact computation, checked before it "
        "starts: the products of an exact curvature's contractions (weighted by the word "
        "size of the numbers), the elimination of an algebra description")
    max_symbolic_work: int = _limit(
        50_000_000, "estimated size of a symbolic derivation, checked before it starts: "
        "the dissipation matrix M = R(., dH, ., dH) from H's polynomial degree and terms, or "
        "from the size and depth of its expression tree")
    max_cometric_dim: int = _limit(
        2048, "dimension up to which a coordinate cometric matrix g^ij (dim^2 numbers) is "
        "formed")
    # -- runs ------------------------------------------------------------------------------
    max_steps: int = _limit(
        1_000_000, "fixed steps of one trajectory: a map cell (--t-final / --dt) and an "
        "euler2d relaxation")
    max_grid_cells: int = _limit(
        1_000_000, "cells of a map grid (--a N x --b N)")
    max_samples: int = _limit(
        1_000_000, "output samples of one run (--n-out; 2 at least)")
    max_euler2d_n: int = _limit(
        256, "truncation N of rpgeom euler2d (dense N x N states, O(N^3) per field "
        "evaluation)", minimum=2)
    max_euler2d_work: int = _limit(
        2**35, "steps x N^3 of one rpgeom euler2d run (2^35: about 45 min of midpoint steps "
        "at N = 64 on one core)")
    max_wall_seconds: int = _limit(
        0, "wall-clock seconds of one rpgeom command; past it the command stops as if "
        "interrupted (what is finished is written, marked partial; exit 142); 0: no budget",
        minimum=0)
    blas_threads: int = _limit(
        1, "BLAS threads of the euler2d relaxation (its N x N products are small: more "
        "threads contend on a shared machine); 0 leaves BLAS's own setting", minimum=0)

    def __post_init__(self) -> None:
        for f in fields(self):
            value, minimum = getattr(self, f.name), f.metadata["minimum"]
            if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
                raise LimitsError(f"limit {f.name} ({environment_variable(f.name)}) must be an "
                                  f"integer >= {minimum}, got {value!r}")


_NAMES = tuple(f.name for f in fields(Limits))


def environment_variable(name: str) -> str:
    """The environment variable of the limit ``name``: ``RPGEOM_`` + ``name`` in capitals."""
    return _PREFIX + name.upper()


def limits_from_environ(environ: Mapping[str, str]) -> Limits:
    """The defaults, changed by the ``RPGEOM_*`` variables of ``environ`` that name a limit.

    Raises
    ------
    LimitsError
        Naming the variable: a value that is not an integer (``1_000`` and surrounding
        blanks are fine) or is below the minimum, or an ``RPGEOM_MAX_*`` variable that
        names no limit (with the closest names).
    """
    known = {environment_variable(n): n for n in _NAMES}
    head = _PREFIX + "MAX_"
    for var in sorted(environ):
        if var.startswith(head) and var not in known:
            # compared without the common head, which would make every name look close
            tails = {k[len(head):]: k for k in known if k.startswith(head)}
            close = difflib.get_close_matches(var[len(head):], list(tails), n=1)
            hint = f"; did you mean {tails[close[0]]}?" if close else ""
            raise LimitsError(f"environment variable {var} names no limit{hint} (see "
                              "docs/limits.rst)")
    changes: dict[str, int] = {}
    for var, name in known.items():
        if var in environ:
            text = environ[var]
            try:
                changes[name] = int(text)
            except ValueError:
                raise LimitsError(f"environment variable {var}={text[:40]!r} is not an "
                                  "integer") from None
    try:
        return Limits(**changes)
    except LimitsError as err:
        raise LimitsError(f"environment variable: {err}") from None


# The environment's limits, read at the first call of limits(); the lock makes that once
# even when threads start together.
_from_environment: list[Limits] = []
_lock = threading.Lock()
_scoped: contextvars.ContextVar[Limits | None] = contextvars.ContextVar("rpgeom_limits",
                                                                        default=None)


def _environment_limits() -> Limits:
    if not _from_environment:
        with _lock:
            if not _from_environment:
                _from_environment.append(limits_from_environ(os.environ))
    return _from_environment[0]


def limits() -> Limits:
    """The limits in force: the innermost :func:`scoped_limits`, else the environment's.

    Raises
    ------
    LimitsError
        On a bad ``RPGEOM_*`` variable (see :func:`limits_from_environ`); raised again by
        every call, since nothing was read.
    """
    scoped = _scoped.get()
    return _environment_limits() if scoped is None else scoped


def check_work(name: str, estimate: int, what: str, alternative: str = "") -> None:
    """Refuse ``what`` if its ``estimate`` exceeds the limit ``name`` (one line).

    Raises
    ------
    ExactWorkBudgetError
        Naming ``what``, the estimate, the budget, its environment variable and the
        ``alternative`` (if given).
    """
    budget = getattr(limits(), name)
    if estimate > budget:
        tail = f"; {alternative}" if alternative else ""
        raise ExactWorkBudgetError(
            f"{what}: estimated {estimate:.3g} operations, above the budget {name} = "
            f"{budget:.3g} (raise it with {environment_variable(name)}){tail}")


@contextmanager
def scoped_limits(**changes: int) -> Iterator[Limits]:
    """Change some limits inside a ``with`` block (this thread or task); restored on exit.

    ``with scoped_limits(max_steps=10): ...`` -- the other limits stay as they are in force
    (scopes nest). Yields the :class:`Limits` in force inside.

    Raises
    ------
    TypeError
        For a name that is not a limit.
    LimitsError
        For a bad value (not an integer, below the minimum).
    """
    unknown = [k for k in changes if k not in _NAMES]
    if unknown:
        close = difflib.get_close_matches(unknown[0], _NAMES, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise TypeError(f"{unknown[0]!r} is not a limit{hint} (see docs/limits.rst)")
    inside = replace(limits(), **changes)
    token = _scoped.set(inside)
    try:
        yield inside
    finally:
        _scoped.reset(token)
