r"""sympy expressions evaluated in certified ball arithmetic (python-flint ``arb``).

Every operation of an ``arb`` ball returns a ball that contains the exact result for every
point of its inputs, so an expression compiled here and evaluated on boxes gives certified
enclosures (the basis of the root isolation and path certificates of :mod:`.basin`).
Rationals become exact balls (``1/3`` is not rounded to a float first); floats are refused,
because their rounding would already be an uncertified step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from fractions import Fraction
from typing import Any

import flint
import sympy

__all__ = ["to_arb", "to_fraction_or_arb", "compile_arb", "PRECISION"]

#: Working precision in bits of the balls (python-flint's context).
PRECISION = 128

_FUNCTIONS: dict[Any, Callable[[flint.arb], flint.arb]] = {
    sympy.log: lambda x: x.log(), sympy.exp: lambda x: x.exp(), sympy.sin: lambda x: x.sin(),
    sympy.cos: lambda x: x.cos(), sympy.sqrt: lambda x: x.sqrt(),
}


def _rational(x: sympy.Rational) -> flint.arb:
    return flint.arb(flint.fmpq(int(x.p), int(x.q)))


def compile_arb(expr: Any, symbols: Sequence[sympy.Symbol]) -> Callable[..., flint.arb]:
    """``f(*balls) -> ball`` enclosing ``expr`` at every point of the balls.

    Supports sums, products, integer and rational powers, ``log``, ``exp``, ``sin``, ``cos``,
    ``sqrt`` and exact numbers; anything else is refused with its name.
    """
    index = {s: i for i, s in enumerate(symbols)}

    def build(e: sympy.Basic) -> Callable[[Sequence[flint.arb]], flint.arb]:
        if e.is_Rational:
            c = _rational(e)  # type: ignore[arg-type]
            return lambda x: c
        if e.is_Symbol:
            if e not in index:
                raise ValueError(f"unknown symbol {e} in {expr}")
            i = index[e]  # type: ignore[index]
            return lambda x: x[i]
        if e.is_Add or e.is_Mul:
            parts = [build(a) for a in e.args]
            add = e.is_Add

            def fold(x: Sequence[flint.arb]) -> flint.arb:
                acc = parts[0](x)
                for p in parts[1:]:
                    acc = acc + p(x) if add else acc * p(x)
                return acc
            return fold
        if e.is_Pow:
            base, ex = build(e.args[0]), e.args[1]
            if ex.is_Integer:
                k = int(ex)  # type: ignore[arg-type]
                return lambda x: base(x) ** k if k >= 0 else 1 / base(x) ** (-k)
            if ex.is_Rational:
                q = _rational(ex)  # type: ignore[arg-type]
                return lambda x: base(x) ** q
        if isinstance(e, sympy.Function) and e.func in _FUNCTIONS:
            fn, arg = _FUNCTIONS[e.func], build(e.args[0])
            return lambda x: fn(arg(x))
        raise ValueError(f"cannot evaluate {type(e).__name__} ({e}) in ball arithmetic")

    root = build(sympy.sympify(expr))

    def evaluate(*balls: flint.arb) -> flint.arb:
        flint.ctx.prec = max(flint.ctx.prec, PRECISION)
        return root(balls)
    return evaluate


def to_arb(value: Any) -> flint.arb:
    """An exact-number sympy expression (rationals, log, sqrt, ...) as a certified ball."""
    return compile_arb(sympy.sympify(value), ())()


def to_fraction_or_arb(value: Any) -> Fraction | flint.arb:
    """A sympy number as a Fraction when rational, else as a certified ball."""
    v = sympy.sympify(value)
    if v.is_Rational:
        return Fraction(int(v.p), int(v.q))  # type: ignore[union-attr]
    return to_arb(v)
