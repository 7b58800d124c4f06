r"""Cancellation-prone forms rewritten before export: :func:`cancellation_rewrites`.

In floating point :math:`\log(1 + x)` for small :math:`|x|` loses the small term: the sum
:math:`1 + x` keeps only about :math:`\log_2(1/|x|)` fewer bits of :math:`x`, so in single
precision :math:`x \approx 10^{-3}` gives a relative error near :math:`10^{-4}` and
:math:`x < 2^{-24}` gives 0. ``log1p(x)`` is accurate to an ulp for every :math:`x`;
likewise :math:`e^x - 1` and ``expm1(x)``. The rewrite finds these forms in the
instruction list of an SX function, including a 1 buried in a longer sum
(:math:`\log(1 + a + b)` as CasADi builds it, :math:`((1 + a) + b)`), and rebuilds the
function with ``log1p``/``expm1``. Reassociating the rest of the sum changes its rounding
by at most the usual :math:`\gamma_n` of a sum, far below what the rewrite removes.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

__all__ = ["cancellation_rewrites"]


def _is_one(x: Any) -> bool:
    return bool(x.is_constant()) and float(x) == 1.0


def _without_one(terms: list[Any]) -> Any | None:
    """The sum of ``terms`` less one exact constant 1, or None if there is none."""
    for k, t in enumerate(terms):
        if _is_one(t):
            rest = terms[:k] + terms[k + 1:]
            return sum(rest[1:], rest[0]) if rest else ca.SX(0)
    return None


def cancellation_rewrites(fun: ca.Function) -> tuple[ca.Function, dict[str, int]]:
    """``fun`` with ``log(1 + x)`` -> ``log1p(x)`` and ``exp(x) - 1`` -> ``expm1(x)``.

    Returns the rebuilt function (same inputs, outputs and names; ``fun`` itself when
    nothing matched or ``fun`` is not an SX function) and the number of each rewrite,
    ``{"log(1+x) -> log1p(x)": n, "exp(x)-1 -> expm1(x)": m}`` (only nonzero counts).
    """
    if not fun.is_a("SXFunction"):
        return fun, {}
    ins = [ca.SX.sym(fun.name_in(i), fun.sparsity_in(i)) for i in range(fun.n_in())]
    outs = [ca.SX(fun.sparsity_out(i)) for i in range(fun.n_out())]
    work: dict[int, Any] = {}
    terms: dict[int, list[Any]] = {}  # the flattened summands of a sum
    exps: dict[int, Any] = {}  # the argument x of exp(x)
    counts = {"log(1+x) -> log1p(x)": 0, "exp(x)-1 -> expm1(x)": 0}
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        i, o = fun.instruction_input(k), fun.instruction_output(k)
        # read the operands' sums before the output slot (often an operand's) is reused
        ta = terms.get(i[0], []) if len(i) else []
        tb = terms.get(i[1], []) if len(i) > 1 else []
        ex = exps.get(i[0]) if len(i) else None
        terms.pop(o[0], None), exps.pop(o[0], None)
        if op == ca.OP_INPUT:
            work[o[0]] = ins[i[0]].nz[i[1]]
        elif op == ca.OP_OUTPUT:
            outs[o[0]].nz[o[1]] = work[i[0]]
        elif op == ca.OP_CONST:
            work[o[0]] = ca.SX(fun.instruction_constant(k))
        elif op == ca.OP_LOG and (x := _without_one(ta)) is not None:
            work[o[0]] = ca.log1p(x)
            counts["log(1+x) -> log1p(x)"] += 1
        elif op == ca.OP_SUB and ex is not None and _is_one(work[i[1]]):
            work[o[0]] = ca.expm1(ex)
            counts["exp(x)-1 -> expm1(x)"] += 1
        elif len(i) > 1:
            a, b = work[i[0]], work[i[1]]
            work[o[0]] = ca.SX.binary(op, a, b)
            if op == ca.OP_ADD:
                terms[o[0]] = (ta or [a]) + (tb or [b])
        else:
            work[o[0]] = ca.SX.unary(op, work[i[0]])
            if op == ca.OP_EXP:
                exps[o[0]] = work[i[0]]
    done = {k: v for k, v in counts.items() if v}
    if not done:
        return fun, {}
    return ca.Function(fun.name(), ins, outs, fun.name_in(), fun.name_out()), done
