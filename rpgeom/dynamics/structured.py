r"""The vector field as CasADi builds it: the bracket's structure kept, :math:`\omega` first.

The exact equations (:attr:`~rpgeom.dynamics.system.MetriplecticSystem.equations`) are
rational functions that sympy brings to a common denominator (``lam*(...)/(I1**2*I3**2)``);
evaluating that form costs many more multiplications and divisions than the bracket does.
Here the numbers are computed the way the bracket is built:

.. math:: \omega_j = \partial_j H, \qquad \sigma_k = \partial_k S, \qquad
          \dot z^i = J^{ij}(z)\,\omega_j + \sum_{k} \Big(\sum_{j \le l} c^{ik}_{jl}(z)\,
          \omega_j\omega_l\Big)\,\sigma_k,

with :math:`\omega, \sigma` CasADi intermediate values, :math:`J` the sparse Poisson tensor,
and :math:`c^{ik}_{jl} = s\,(T^{ijkl} + T^{ilkj})` (:math:`j < l`; :math:`s\,T^{ijjk}` for
:math:`j = l`) the sparse coefficients of :math:`s M^{ik} = s T^{ijkl}\omega_j\omega_l`
from the 4-bracket's components and the dissipation scale :math:`s` (exact, simplified by
sympy, so the heavy top's :math:`4 \cdot \tfrac14` is 1). Coefficients :math:`\pm 1`
become additions and subtractions, products :math:`\omega_j\omega_l` are shared. The result
equals :attr:`equations` up to round-off (it is the same sum in another order) and is the
one expression behind ``rhs``, ``jac``, the export, ``simulate``, batches and maps.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, Any

import casadi as ca
import sympy

from rpgeom.compile.casadi_bridge import to_casadi

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["structured_fields", "linear_combination"]

Term = tuple[sympy.Expr, Any]  # (exact coefficient, SX value)


def linear_combination(terms: list[Term], table: dict, memo: dict) -> ca.SX:
    r""":math:`\sum_t c_t x_t` for ``terms = [(c_t, x_t)]``: the rational factor of each
    :math:`c_t` as a sign (:math:`\pm 1`: no multiplication) or a constant factor, the rest
    of :math:`c_t` (parameters, states) translated to SX and multiplied in."""
    out: Any = None
    for coeff, x in terms:
        num, rest = sympy.sympify(coeff).as_coeff_Mul()
        if rest != 1:
            x = to_casadi(rest, table, memo) * x
        neg = num < 0
        mag = -num if neg else num
        if mag != 1:
            x = ca.SX(float(mag)) * x
        if out is None:
            out = -x if neg else x
        else:
            out = out - x if neg else out + x
    return ca.SX(0) if out is None else out


def _quotient(e: sympy.Expr, table: dict, memo: dict) -> ca.SX:
    """``e = a / b`` as ``a * r`` with ``r = 2 / (2 b)`` one shared node per denominator
    ``b`` (CasADi folds ``a * (1 / b)`` back into ``a / b``, one division per numerator;
    ``2 / (2 b)`` is the same number as ``1 / b`` in IEEE arithmetic short of overflow)."""
    num, den = sympy.fraction(sympy.together(e))
    if den == 1:
        return to_casadi(e, table, memo)
    key = ("reciprocal", den)
    if key not in memo:
        memo[key] = 2 / (2 * to_casadi(den, table, memo))
    return to_casadi(num, table, memo) * memo[key]


def _bilinear_coefficients(system: MetriplecticSystem) -> dict[tuple[int, int], dict]:
    r"""``{(i, j): {(k, l): (a, b)}}`` with :math:`k \le l`: :math:`a = s\,T^{ijkl}`,
    :math:`b = s\,T^{ijlk}` (:math:`b = 0` for :math:`k = l`), exact and simplified, so that
    :math:`A^{ij} = s\,T^{ijkl}\sigma_k\omega_l = \sum_{k \le l} a\,\sigma_k\omega_l
    + b\,\sigma_l\omega_k`."""
    acc: dict[tuple[int, int], dict[tuple[int, int], list[Any]]] = {}
    for (i, j, k, l), v in system.bracket.bracket.components().items():
        slot = acc.setdefault((i, j), {}).setdefault((min(k, l), max(k, l)),
                                                     [sympy.Integer(0), sympy.Integer(0)])
        slot[0 if k <= l else 1] += v
    scale = system.dissipation_scale

    def simplified(c: Any) -> Any:
        v = scale * c
        return v if v.is_Number else sympy.factor(sympy.cancel(v))

    return {ij: {kl: (simplified(a), simplified(b)) for kl, (a, b) in form.items()}
            for ij, form in acc.items()}


def _dissipative(system: MetriplecticSystem, omega: list[Any], dh_zero: list[bool],
                 table: dict, memo: dict) -> list[Any]:
    r""":math:`s\,T^{ijkl}\omega_j\sigma_k\omega_l`, :math:`\sigma = \nabla S`, contracted as
    :math:`A^{ij}\omega_j` with :math:`A^{ij} = s\,T^{ijkl}\sigma_k\omega_l`: where
    :math:`T` is antisymmetric in :math:`(k, l)` (every curvature and Kulkarni–Nomizu
    bracket) a pair costs one wedge :math:`\sigma_k\omega_l - \sigma_l\omega_k`, shared
    by every :math:`(i, j)`. For the heavy top this is :math:`\omega\times(\sigma\times\omega)`
    term by term."""
    n = system.dim
    ds = [sympy.diff(system.entropy, x) for x in system.coords]
    sigma: list[Any] = [None if d == 0 else _quotient(d, table, memo) for d in ds]
    omg: list[Any] = [None if zero else w for w, zero in zip(omega, dh_zero, strict=True)]
    pairs: dict[tuple[int, int], Any] = {}

    def pair(k: int, l: int) -> Any:  # sigma_k omega_l, or None if a factor is zero
        if (k, l) not in pairs:
            pairs[(k, l)] = None if sigma[k] is None or omg[l] is None else sigma[k] * omg[l]
        return pairs[(k, l)]

    wedges: dict[tuple[int, int], Any] = {}

    def wedge(k: int, l: int) -> Any:
        if (k, l) not in wedges:
            terms = [(c, x) for c, x in ((sympy.Integer(1), pair(k, l)),
                                         (sympy.Integer(-1), pair(l, k))) if x is not None]
            wedges[(k, l)] = linear_combination(terms, table, memo) if terms else None
        return wedges[(k, l)]

    rows: list[list[Term]] = [[] for _ in range(n)]
    for (i, j), form in _bilinear_coefficients(system).items():
        if omg[j] is None:
            continue
        terms: list[Term] = []
        for (k, l), (a, b) in form.items():
            if k < l and a != 0 and sympy.expand(a + b) == 0:
                terms.append((a, wedge(k, l)))
            else:
                terms += [(a, pair(k, l)), (b, pair(l, k))]
        terms = [(c, x) for c, x in terms if c != 0 and x is not None]
        if len(terms) == 1:  # one term: its coefficient joins the outer sum
            rows[i].append((terms[0][0], terms[0][1] * omg[j]))
        elif terms:
            rows[i].append((sympy.Integer(1), linear_combination(terms, table, memo) * omg[j]))
    return [linear_combination(r, table, memo) for r in rows]


_BUILT: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def structured_fields(system: MetriplecticSystem) -> tuple[ca.SX, ca.SX]:
    r"""``(zdot_H, zdot_D)`` as SX columns in ``system.sx_symbols``: :math:`J\omega` and
    :math:`s\,T(\cdot, \omega, \nabla S, \omega)` built from :math:`\omega = \nabla H`
    (see the module). Built once per system (``rhs`` and both fields share it)."""
    if system not in _BUILT:
        _BUILT[system] = _build(system)
    return _BUILT[system]


def _build(system: MetriplecticSystem) -> tuple[ca.SX, ca.SX]:
    z, p, table = system.sx_symbols
    memo: dict = {}
    n = system.dim
    dh = [sympy.diff(system.hamiltonian, x) for x in system.coords]
    dh_zero = [d == 0 for d in dh]
    omega = [to_casadi(d, table, memo) for d in dh]
    j = system.poisson.matrix()
    ham = [linear_combination([(j[i, b], omega[b]) for b in range(n)
                               if j[i, b] != 0 and not dh_zero[b]], table, memo)
           for i in range(n)]
    if system.entropy is None:
        return ca.vertcat(*ham), ca.SX.zeros(n)
    return ca.vertcat(*ham), ca.vertcat(*_dissipative(system, omega, dh_zero, table, memo))
