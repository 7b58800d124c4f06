r"""Certified signs of exact real constants, by ball arithmetic (:class:`flint.arb`).

A witness of a violated inequality is an exact number such as
:math:`-\tfrac{375}{64}\cos(49/8)^2`: not a rational, so it cannot be compared as one, and
a float could have the wrong sign near zero. :func:`certified_sign` evaluates the sympy
expression in arb balls (midpoint and radius that contain the true value) at increasing
precision until the ball excludes zero; a ball that still contains zero at the highest
precision, or a node arb cannot evaluate, gives ``None`` (undecided), never a guess.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import flint
import sympy

__all__ = ["to_arb", "certified_sign"]

_FUNCTIONS: dict[type, Callable[[flint.arb], flint.arb]] = {
    sympy.sin: flint.arb.sin, sympy.cos: flint.arb.cos, sympy.tan: flint.arb.tan,
    sympy.exp: flint.arb.exp, sympy.log: flint.arb.log, sympy.sinh: flint.arb.sinh,
    sympy.cosh: flint.arb.cosh, sympy.tanh: flint.arb.tanh, sympy.atan: flint.arb.atan,
    sympy.asin: flint.arb.asin, sympy.acos: flint.arb.acos,
}


def _power(base: flint.arb, e: sympy.Expr) -> flint.arb:
    if isinstance(e, sympy.Integer):
        return base ** int(e)
    if isinstance(e, sympy.Rational):
        return base ** (flint.arb(int(e.p)) / int(e.q))
    return base ** to_arb(e)


def to_arb(expr: Any) -> flint.arb:
    """A ball containing the value of the constant sympy expression ``expr``.

    Uses the precision in force (``flint.ctx.prec``). Raises ``ValueError`` for a node that
    has no ball evaluation here (a free symbol, an unknown function).
    """
    stack: list[tuple[Any, bool]] = [(sympy.sympify(expr), False)]
    values: list[flint.arb] = []
    while stack:  # post-order without recursion: deep expressions are fine
        e, ready = stack.pop()
        if isinstance(e, sympy.Rational):
            values.append(flint.arb(int(e.p)) / int(e.q))
        elif e is sympy.pi:
            values.append(flint.arb.pi())
        elif e is sympy.E:
            values.append(flint.arb(1).exp())
        elif not ready:
            if not isinstance(e, (sympy.Add, sympy.Mul, sympy.Pow)) and type(e) not in _FUNCTIONS:
                raise ValueError(f"no ball evaluation of {type(e).__name__} in {expr}")
            stack.append((e, True))
            args = e.args[:1] if isinstance(e, sympy.Pow) else e.args
            stack.extend((a, False) for a in reversed(args))
        else:
            values.append(_combine(e, values))
    return values[0]


def _combine(e: sympy.Expr, values: list[flint.arb]) -> flint.arb:
    """The ball of ``e`` from the balls of its arguments (popped from ``values``)."""
    if isinstance(e, sympy.Pow):
        return _power(values.pop(), e.exp)
    args = [values.pop() for _ in e.args][::-1]
    if isinstance(e, sympy.Add):
        out = args[0]
        for a in args[1:]:
            out = out + a
        return out
    if isinstance(e, sympy.Mul):
        out = args[0]
        for a in args[1:]:
            out = out * a
        return out
    return _FUNCTIONS[type(e)](args[0])


def certified_sign(expr: Any, max_precision: int = 4096) -> int | None:
    """The sign (-1, 0 or 1) of the real constant ``expr``, certified; None if undecided.

    0 only for an exact zero (sympy's own structural zero); otherwise the ball must
    exclude 0 at some precision up to ``max_precision`` bits.
    """
    e = sympy.sympify(expr)
    if e.is_zero is True and e.is_Number:
        return 0
    if isinstance(e, sympy.Rational):
        return int(sympy.sign(e))
    old = flint.ctx.prec
    try:
        prec = 64
        while prec <= max_precision:
            flint.ctx.prec = prec
            try:
                ball = to_arb(e)
            except (ValueError, ZeroDivisionError):
                return None
            if ball > 0:
                return 1
            if ball < 0:
                return -1
            prec *= 4
        return None
    finally:
        flint.ctx.prec = old
