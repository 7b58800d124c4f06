r"""A running (Wilkinson) bound on the rounding error of a CasADi function in floating point.

Given an SX :class:`casadi.Function` and an input point, :func:`running_error_bound`
walks the function's own instruction list (the sequence the generated C executes, one C
statement per instruction) in double precision and carries, for every intermediate
:math:`x`, its value and a first-order bound :math:`e_x` on
:math:`|\mathrm{fl}(x) - x|` for evaluation in a format with unit roundoff :math:`u`
(:math:`u = 2^{-24}` for IEEE single precision):

* an input or a constant carries its own rounding :math:`|x - \mathrm{fl}(x)|`;
* :math:`a \pm b`: :math:`e_a + e_b + u|a \pm b|`;
* :math:`ab`: :math:`|a| e_b + |b| e_a + e_a e_b + u|ab|` (likewise :math:`a^2`);
* :math:`a/b`: :math:`(e_a + |a/b| e_b)/(|b| - e_b) + u|a/b|`, infinite when
  :math:`|b| \le e_b` (the quotient is not determined), likewise :math:`1/a`;
* :math:`\sqrt a`: :math:`e_a / (\sqrt{a - e_a} + \sqrt a) + u\sqrt a`;
* integer powers :math:`a^m` (libm ``powf``): :math:`|m| (|a| + e_a)^{m-1} e_a (1 + 2|m|u)
  + 2u|a^m|`;
* negation, doubling, assignment and :math:`|a|` are exact;
* a bound that comes out NaN (an infinite bound times a zero) is infinite: undetermined.

For a chain of depth :math:`D` this is the classical :math:`\gamma_D` bound, but evaluated
point by point, so cancellation is accounted for rather than hidden behind a global
relative tolerance. It is first order: a comparison should allow a safety factor (2 is
what rpgeom's tests use) plus ``n_instructions * 2**-149`` for gradual underflow.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

__all__ = ["running_error_bound", "SINGLE_ROUNDOFF"]

#: Unit roundoff of IEEE-754 single precision (round to nearest): :math:`2^{-24}`.
SINGLE_ROUNDOFF = 2.0 ** -24


def _rounding(x: float) -> float:
    return abs(x - float(np.float32(x)))


def _binary(op: int, a: float, ea: float, b: float, eb: float, u: float) -> tuple[float, float]:
    if op in (ca.OP_ADD, ca.OP_SUB):
        v = a + b if op == ca.OP_ADD else a - b
        return v, ea + eb + u * abs(v)
    if op == ca.OP_MUL:
        v = a * b
        return v, abs(a) * eb + abs(b) * ea + ea * eb + u * abs(v)
    if op == ca.OP_DIV:
        v = a / b
        return v, ((ea + abs(v) * eb) / (abs(b) - eb) + u * abs(v) if abs(b) > eb else np.inf)
    if op == ca.OP_CONSTPOW and float(b).is_integer() and eb == 0:
        m = int(b)
        v = a ** m
        if m < 1:
            return v, np.inf
        return v, abs(m) * (abs(a) + ea) ** (m - 1) * ea * (1 + 2 * abs(m) * u) + 2 * u * abs(v)
    raise NotImplementedError(f"running error bound: CasADi operation {op} is not covered")


def _unary(op: int, a: float, ea: float, u: float) -> tuple[float, float]:
    if op == ca.OP_ASSIGN:
        return a, ea
    if op == ca.OP_NEG:
        return -a, ea
    if op == ca.OP_TWICE:
        return 2 * a, 2 * ea
    if op == ca.OP_FABS:
        return abs(a), ea
    if op == ca.OP_SQ:
        v = a * a
        return v, 2 * abs(a) * ea + ea * ea + u * v
    if op == ca.OP_INV:
        v = 1 / a
        return v, (abs(v) * ea / (abs(a) - ea) + u * abs(v) if abs(a) > ea else np.inf)
    if op == ca.OP_SQRT:
        v = float(np.sqrt(a))
        return v, (ea / (np.sqrt(max(a - ea, 0.0)) + v) + u * v if v > 0 else float(np.sqrt(ea)))
    raise NotImplementedError(f"running error bound: CasADi operation {op} is not covered")


def running_error_bound(fun: ca.Function, args: Sequence[Sequence[float] | np.ndarray],
                        unit_roundoff: float = SINGLE_ROUNDOFF
                        ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Values (in double) and first-order rounding-error bounds of every output.

    Parameters
    ----------
    fun : casadi.Function
        An SX function (``fun.n_instructions()`` is defined).
    args : sequence of arrays
        One array per input, its nonzeros in CasADi's (column-major) order.
    unit_roundoff : float
        :math:`u` of the target format (default single precision).

    Returns
    -------
    values, bounds : lists of arrays, one per output (nonzeros)

    Raises
    ------
    NotImplementedError
        For an operation the bound does not cover (e.g. ``log``, ``exp``): the caller
        must then compare some other way, not silently pass.
    """
    ins = [np.ravel(np.asarray(a, dtype=float), order="F") for a in args]
    val: dict[int, float] = {}
    err: dict[int, float] = {}
    outs = [np.zeros(fun.nnz_out(i)) for i in range(fun.n_out())]
    bnds = [np.zeros(fun.nnz_out(i)) for i in range(fun.n_out())]
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        i, o = fun.instruction_input(k), fun.instruction_output(k)
        if op == ca.OP_INPUT:
            v = float(ins[i[0]][i[1]])
            val[o[0]], err[o[0]] = v, _rounding(v)
        elif op == ca.OP_OUTPUT:
            outs[o[0]][o[1]], bnds[o[0]][o[1]] = val[i[0]], err[i[0]]
        elif op == ca.OP_CONST:
            v = float(fun.instruction_constant(k))
            val[o[0]], err[o[0]] = v, _rounding(v)
        elif len(i) > 1:
            val[o[0]], err[o[0]] = _binary(op, val[i[0]], err[i[0]], val[i[1]], err[i[1]],
                                           unit_roundoff)
        else:
            val[o[0]], err[o[0]] = _unary(op, val[i[0]], err[i[0]], unit_roundoff)
        if op != ca.OP_OUTPUT and np.isnan(err[o[0]]):
            err[o[0]] = np.inf  # e.g. inf * 0 from an undetermined quotient: no bound
    return outs, bnds
