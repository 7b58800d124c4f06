"""Divisions by run-time parameters, computed once: :func:`parametric_reciprocals`.

A division is the slowest operation of a generated step, and CSE cannot remove a
division by a parameter.  The rewrite here turns ``a / b(p)`` into ``a * r`` with
``r = 1 / b(p)`` a new input, so a caller computes the reciprocals once (per
trajectory, per parameter set) and the per-step code only multiplies.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

__all__ = ["parametric_reciprocals"]


def parametric_reciprocals(fun: ca.Function) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Rewrite the SX function ``fun(z, p)`` so that no division by a purely parametric
    quantity is left: ``a / b(p)`` becomes ``a * r`` with a new symbol ``r = 1 / b(p)``.

    Returns ``(expr, r, r_values)``: the output in ``fun.sx_in()`` and the symbols
    ``r``, and ``r`` as expressions of ``p``. Substituting ``r_values`` back gives the
    original function (up to an ulp per rewritten division). CasADi folds ``a * (1/b)``
    back to ``a / b`` when built directly, hence the symbols. Divisions are the
    slowest operations of a step; with the reciprocals extracted (computed once per
    trajectory) the per-step code only multiplies. This is ``-freciprocal-math``
    done explicitly and only for parameters.
    """
    zs, ps = fun.sx_in()
    inputs = [ca.vertsplit(zs), ca.vertsplit(ps)]
    work: dict[int, tuple[Any, bool]] = {}
    out: list[Any] = [None] * fun.nnz_out(0)
    recips: dict[int, tuple[Any, Any]] = {}
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        i, o = fun.instruction_input(k), fun.instruction_output(k)
        if op == ca.OP_INPUT:
            work[o[0]] = (inputs[i[0]][i[1]], i[0] == 1)
        elif op == ca.OP_OUTPUT:
            out[o[1]] = work[i[0]][0]
        elif op == ca.OP_CONST:
            work[o[0]] = (ca.SX(fun.instruction_constant(k)), True)
        elif op == ca.OP_DIV and work[i[1]][1] and not work[i[0]][1]:
            den = work[i[1]][0]
            key = den.element_hash()
            if key not in recips:
                recips[key] = (ca.SX.sym(f"r{len(recips)}"), 1 / den)
            work[o[0]] = (work[i[0]][0] * recips[key][0], False)
        elif len(i) == 1:
            work[o[0]] = (ca.SX.unary(op, work[i[0]][0]), work[i[0]][1])
        elif len(i) == 2:
            work[o[0]] = (ca.SX.binary(op, work[i[0]][0], work[i[1]][0]),
                          work[i[0]][1] and work[i[1]][1])
        else:  # an operation this rewrite does not know: keep the function as it is
            return fun(zs, ps), ca.SX(0, 1), ca.SX(0, 1)
    expr = ca.vertcat(*[ca.SX(0) if e is None else e for e in out])
    r = ca.vertcat(*[v[0] for v in recips.values()]) if recips else ca.SX(0, 1)
    rv = ca.vertcat(*[v[1] for v in recips.values()]) if recips else ca.SX(0, 1)
    return expr, r, rv
