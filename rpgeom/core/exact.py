"""Exact scalars: conversion of user input to sympy, and to Fractions for fast paths.

rpgeom computes identities exactly. Floats are refused where exactness is part of
the contract (structure constants, constant metrics): ``0.1`` is not ``1/10``.
"""

from __future__ import annotations

from fractions import Fraction
from numbers import Integral
from typing import Any

import sympy

__all__ = ["to_exact", "is_rational", "to_fraction", "is_zero"]


def to_exact(value: Any, what: str = "value") -> sympy.Expr:
    """Convert ``value`` to an exact sympy expression.

    Accepts integers, :class:`fractions.Fraction`, sympy expressions, and strings
    that denote rationals ("1/4", "-2"). Floats are refused with a message
    naming ``what``: rpgeom never guesses a rational from a float.
    """
    if isinstance(value, bool):
        raise TypeError(f"{what} must be a number, got a bool {value!r}")
    if isinstance(value, sympy.Basic):
        if isinstance(value, sympy.Float) or value.atoms(sympy.Float):
            raise TypeError(f"{what} must be exact, got the float {value}; use a Rational")
        return value  # type: ignore[return-value]
    if isinstance(value, Integral):
        return sympy.Integer(int(value))
    if isinstance(value, Fraction):
        return sympy.Rational(value.numerator, value.denominator)
    if isinstance(value, str):
        try:
            return sympy.Rational(value.strip())
        except (TypeError, ValueError):
            raise ValueError(f"{what}: {value!r} is not an exact rational number") from None
    if isinstance(value, float):
        raise TypeError(
            f"{what} must be exact (int, Fraction, sympy Rational or symbol), got the float "
            f"{value!r}; write it as a fraction such as '1/10'"
        )
    raise TypeError(f"{what} has unsupported type {type(value).__name__}: {value!r}")


def is_rational(value: sympy.Expr) -> bool:
    """Whether ``value`` is a sympy rational number."""
    return isinstance(value, sympy.Rational)


def to_fraction(value: sympy.Rational) -> Fraction:
    """Exact sympy rational -> :class:`fractions.Fraction` (fast arithmetic)."""
    return Fraction(int(value.p), int(value.q))


def is_zero(expr: Any) -> bool:
    """Exact zero test of a sympy expression (rational functions decided exactly)."""
    if expr == 0:
        return True
    expr = sympy.sympify(expr)
    if expr.is_number and expr.is_Rational:
        return False
    simplified = sympy.cancel(sympy.expand(expr))
    if simplified == 0:
        return True
    if simplified.is_rational_function():
        return False
    return sympy.simplify(simplified) == 0
