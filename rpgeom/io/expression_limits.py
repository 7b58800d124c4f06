"""Resource limits of the expression parser (:mod:`rpgeom.io.expressions`) and its error.

The limits themselves are the ``max_expression_*``, ``max_expanded_terms`` and
``max_function_calls`` fields of :class:`rpgeom.core.limits.Limits` (docs/limits.rst);
this module has the error and the expansion estimate.
"""

from __future__ import annotations

import sympy

__all__ = ["ExpressionError", "expanded_terms", "shorten"]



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
