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
* a libm function :math:`f` (``sinf``, ``expf``, ``logf``, ``log1pf``, ``powf``, ...):
  :math:`|f'(a)| e_a + 4u|f(a)|`, i.e. the propagated input error plus
  :data:`LIBM_ULPS` = 2 ulps of the library's own rounding (newlib's single-precision
  functions, from fdlibm, are documented within 1 ulp; the factor 2 is margin), infinite
  where the interval :math:`[a - e_a, a + e_a]` meets a singularity or leaves the domain
  (``log`` at 0, ``tan`` at a pole, ``acos`` outside :math:`[-1, 1]`); likewise
  :math:`a^b` and ``atan2``; ``fmin``/``fmax`` carry the larger input error;
* negation, doubling, assignment and :math:`|a|` are exact;
* a bound that comes out NaN (an infinite bound times a zero) is infinite: undetermined.

For a chain of depth :math:`D` this is the classical :math:`\gamma_D` bound, but evaluated
point by point, so cancellation is accounted for rather than hidden behind a global
relative tolerance. It is first order: a comparison should allow a safety factor (2 is
what rpgeom's tests use) plus ``n_instructions * 2**-149`` for gradual underflow.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["running_error_bound", "uncovered_outputs", "SINGLE_ROUNDOFF", "LIBM_ULPS"]

#: Unit roundoff of IEEE-754 single precision (round to nearest): :math:`2^{-24}`.
SINGLE_ROUNDOFF = 2.0 ** -24
#: Accuracy assumed of each libm call, in ulps of its result (an ulp is at most
#: :math:`2u|v|`).
LIBM_ULPS = 2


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
    return _libm_binary(op, a, ea, b, eb, u)


def _libm_binary(op: int, a: float, ea: float, b: float, eb: float,
                 u: float) -> tuple[float, float]:
    lib = 2 * LIBM_ULPS * u
    if op in (ca.OP_POW, ca.OP_CONSTPOW):
        if a - ea <= 0:  # a real power of a possibly non-positive base: not determined
            return float(a ** b) if a > 0 else np.nan, np.inf
        v = float(a ** b)
        return v, abs(b * v / a) * ea + abs(v * np.log(a)) * eb + lib * abs(v)
    if op in (ca.OP_FMIN, ca.OP_FMAX):
        return (min(a, b) if op == ca.OP_FMIN else max(a, b)), max(ea, eb)
    if op == ca.OP_ATAN2:  # d atan2(a, b) = (b da - a db) / (a^2 + b^2)
        r2 = a * a + b * b
        if np.sqrt(r2) <= ea + eb:
            return float(np.arctan2(a, b)), np.inf
        v = float(np.arctan2(a, b))
        return v, (abs(b) * ea + abs(a) * eb) / (np.sqrt(r2) - ea - eb) ** 2 + lib * abs(v)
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
    if op in _LIBM_UNARY:
        f, df, domain = _LIBM_UNARY[op]
        v = float(f(a))
        if not domain(a - ea, a + ea):
            return v, np.inf
        # |f'| at the far end of the interval: first order, like the rest of the bound
        slope = max(abs(float(df(a - ea))), abs(float(df(a + ea))))
        return v, slope * ea + 2 * LIBM_ULPS * u * abs(v)
    raise NotImplementedError(f"running error bound: CasADi operation {op} is not covered")


def _everywhere(lo: float, hi: float) -> bool:
    return True


def _no_pole(lo: float, hi: float) -> bool:  # tan: no odd multiple of pi/2 in [lo, hi]
    return bool(np.floor(lo / np.pi - 0.5) == np.floor(hi / np.pi - 0.5))


#: ``op: (f, f', domain check of the interval)`` for the covered libm functions.
_LIBM_UNARY: dict[int, tuple[Callable[[float], Any], Callable[[float], Any],
                             Callable[[float, float], bool]]] = {
    ca.OP_SIN: (np.sin, np.cos, _everywhere),
    ca.OP_COS: (np.cos, lambda x: -np.sin(x), _everywhere),
    ca.OP_TAN: (np.tan, lambda x: 1 / np.cos(x) ** 2, _no_pole),
    ca.OP_EXP: (np.exp, np.exp, _everywhere),
    ca.OP_EXPM1: (np.expm1, np.exp, _everywhere),
    ca.OP_LOG: (np.log, lambda x: 1 / x, lambda lo, hi: lo > 0),
    ca.OP_LOG1P: (np.log1p, lambda x: 1 / (1 + x), lambda lo, hi: lo > -1),
    ca.OP_SINH: (np.sinh, np.cosh, _everywhere),
    ca.OP_COSH: (np.cosh, np.sinh, _everywhere),
    ca.OP_TANH: (np.tanh, lambda x: 1 / np.cosh(x) ** 2, _everywhere),
    ca.OP_ATAN: (np.arctan, lambda x: 1 / (1 + x * x), _everywhere),
    ca.OP_ASIN: (np.arcsin, lambda x: 1 / np.sqrt(1 - x * x), lambda lo, hi: -1 < lo and hi < 1),
    ca.OP_ACOS: (np.arccos, lambda x: -1 / np.sqrt(1 - x * x), lambda lo, hi: -1 < lo and hi < 1),
}
_COVERED = frozenset({ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_ADD, ca.OP_SUB, ca.OP_MUL,
                      ca.OP_DIV, ca.OP_CONSTPOW, ca.OP_POW, ca.OP_FMIN, ca.OP_FMAX, ca.OP_ATAN2,
                      ca.OP_ASSIGN, ca.OP_NEG, ca.OP_TWICE, ca.OP_FABS, ca.OP_SQ, ca.OP_INV,
                      ca.OP_SQRT, *_LIBM_UNARY})
_OP_NAMES = {getattr(ca, n): n[3:].lower() for n in dir(ca) if n.startswith("OP_")}


def uncovered_outputs(fun: ca.Function) -> dict[str, list[str]]:
    """``{output name: [operations]}`` for the outputs the bound does not cover.

    An output is not covered when it depends on an operation the running bound has no
    rule for (``erf``, ``floor``...); every other output is. Empty when all are covered.
    """
    taint: dict[int, frozenset[str]] = {}
    found: dict[str, set[str]] = {}
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        i, o = fun.instruction_input(k), fun.instruction_output(k)
        if op == ca.OP_OUTPUT:
            if taint.get(i[0]):
                found.setdefault(fun.name_out(o[0]), set()).update(taint[i[0]])
            continue
        deps = frozenset() if op in (ca.OP_INPUT, ca.OP_CONST) else frozenset().union(
            *(taint.get(j, frozenset()) for j in i))
        taint[o[0]] = deps if op in _COVERED else deps | {_OP_NAMES.get(op, str(op))}
    return {name: sorted(ops) for name, ops in sorted(found.items())}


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
        For an operation the bound does not cover (see :func:`uncovered_outputs`, e.g.
        ``erf``): the caller must then compare some other way, not silently pass.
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
