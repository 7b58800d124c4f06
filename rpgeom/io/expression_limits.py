"""Resource limits of the expression parser (:mod:`rpgeom.io.expressions`) and its error.

Every limit is a module constant; the expansion and call budgets can be set with the
environment variables named beside them (read at import). See docs/validation.rst.
"""

from __future__ import annotations

import os

import sympy

__all__ = ["MAX_DEPTH", "MAX_DIGITS", "MAX_EXPANDED_TERMS", "MAX_EXPONENT",
           "MAX_FUNCTION_CALLS", "MAX_LENGTH", "MAX_NODES", "MAX_NUMBER_BITS",
           "ExpressionError", "expanded_terms", "shorten"]

MAX_LENGTH = 10_000
MAX_NODES = 5_000
MAX_DEPTH = 100
MAX_DIGITS = 100
MAX_EXPONENT = 1_000
MAX_NUMBER_BITS = 10_000  # about 3000 decimal digits (printable: Python limits str(int) to 4300)
#: Most monomials the expression may have once expanded (``(a+b+c+1)**1000`` or a product of
#: 400 sums is refused); adjustable with ``RPGEOM_MAX_EXPANDED_TERMS``.
MAX_EXPANDED_TERMS = int(os.environ.get("RPGEOM_MAX_EXPANDED_TERMS", "100000"))
#: Most calls of non-polynomial functions (``sqrt``, ``exp``, ...) in one expression.
MAX_FUNCTION_CALLS = int(os.environ.get("RPGEOM_MAX_FUNCTION_CALLS", "100"))



def shorten(text: str, width: int = 80) -> str:
    return repr(text if len(text) <= width else text[: width - 3] + "...")


class ExpressionError(ValueError):
    """An expression string was rejected.

    The message reads ``"<source>:<line>: <reason> in <expression>"``
    (``":<line>"`` is left out when the line is unknown).

    Attributes
    ----------
    source : str
        Where the expression came from, e.g. a file name.
    line : int or None
        Line in ``source``, if known.
    column : int or None
        1-based column of the offending part inside the expression.
    expression : str
        The full expression text.
    reason : str
        What is wrong, including the column where known.
    """

    def __init__(self, reason: str, expression: str, source: str = "<string>",
                 line: int | None = None, column: int | None = None):
        self.reason, self.expression = reason, expression
        self.source, self.line, self.column = source, line, column
        where = source if line is None else f"{source}:{line}"
        super().__init__(f"{where}: {reason} in {shorten(expression)}")

    def __reduce__(self):
        return type(self), (self.reason, self.expression, self.source, self.line, self.column)


def expanded_terms(expr: sympy.Basic, limit: int) -> int:
    """An upper bound on the number of monomials of ``expand(expr)``, capped at ``limit + 1``.

    Sums add, products multiply, a power ``b**k`` (integer ``k > 0``) of a ``t``-term
    ``b`` gives ``C(t + k - 1, k)``; anything else (a symbol, a number, a function call, a
    negative or symbolic power) counts as one term of its own, whose arguments are
    bounded the same way.
    """
    cap = limit + 1

    def bound(e: sympy.Basic) -> int:
        if e.is_Add:
            return min(cap, sum(bound(a) for a in e.args))
        if e.is_Mul:
            n = 1
            for a in e.args:
                n = min(cap, n * bound(a))
            return n
        if e.is_Pow and e.exp.is_Integer and e.exp > 0:
            t = bound(e.base)
            if t <= 1:
                return 1
            k = int(e.exp)
            n = 1
            for i in range(1, min(k, t - 1) + 1):  # C(t + k - 1, k) = C(t + k - 1, t - 1)
                n = n * (k + i) // i
                if n > cap:
                    return cap
            return n
        for a in e.args:
            if bound(a) > limit:
                return cap
        return 1

    return bound(expr)
