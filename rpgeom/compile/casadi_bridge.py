"""The one place where sympy expressions become CasADi SX expressions.

Exact derivation happens in sympy; numbers, Jacobians and C come from CasADi.
:func:`to_casadi` walks a sympy expression tree (shared subexpressions converted
once) and refuses anything it cannot translate faithfully.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import casadi as ca
import sympy

__all__ = ["to_casadi"]

_FUNCS: dict[type, Any] = {
    sympy.exp: ca.exp, sympy.log: ca.log, sympy.sin: ca.sin, sympy.cos: ca.cos,
    sympy.tan: ca.tan, sympy.sinh: ca.sinh, sympy.cosh: ca.cosh, sympy.tanh: ca.tanh,
    sympy.asin: ca.asin, sympy.acos: ca.acos, sympy.atan: ca.atan, sympy.Abs: ca.fabs,
}


def to_casadi(expr: Any, symbols: Mapping[sympy.Symbol, ca.SX],
              memo: dict[sympy.Basic, ca.SX] | None = None) -> ca.SX:
    """Translate a sympy expression into CasADi SX.

    Parameters
    ----------
    expr : sympy expression
    symbols : mapping sympy Symbol -> scalar ca.SX
        Every free symbol of ``expr`` must be mapped (an unmapped one raises ValueError).
    memo : dict, optional
        Subexpressions already translated (filled in by the call): pass the same dict to
        several calls so that a subexpression they share (e.g. ``1/I1``) is one SX node.
    """
    memo = {} if memo is None else memo

    def conv(e: sympy.Basic) -> ca.SX:
        hit = memo.get(e)
        if hit is not None:
            return hit
        if e.is_Symbol:
            if e not in symbols:
                raise ValueError(f"symbol {e} has no CasADi counterpart (not a state or parameter)")
            out = symbols[e]
        elif e.is_Integer or e.is_Rational:
            out = ca.SX(float(e.p) / float(e.q)) if e.is_Rational else ca.SX(float(e))
        elif e.is_Number or e in (sympy.pi, sympy.E):
            out = ca.SX(float(e))
        elif e.is_Add:
            args = [conv(a) for a in e.args]
            out = args[0]
            for a in args[1:]:
                out = out + a
        elif e.is_Mul:
            args = [conv(a) for a in e.args]
            out = args[0]
            for a in args[1:]:
                out = out * a
        elif e.is_Pow:
            base, expo = e.args
            b = conv(base)
            if expo == sympy.Rational(1, 2):
                out = ca.sqrt(b)
            elif expo.is_Integer and int(expo) == -1:
                out = 1 / b
            elif expo.is_Integer and int(expo) == 2:
                out = b * b
            elif expo.is_Integer:
                out = ca.constpow(b, int(expo))
            else:
                out = ca.power(b, conv(expo))
        elif type(e) in _FUNCS:
            out = _FUNCS[type(e)](conv(e.args[0]))
        else:
            raise ValueError(f"cannot translate {type(e).__name__} ({e}) to CasADi")
        memo[e] = out
        return out

    return conv(sympy.sympify(expr))
