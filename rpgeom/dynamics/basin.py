r"""Certified basins of a stable relaxed equilibrium on its level set.

Let :math:`z^*` be certified stable (:mod:`.certificate`) and :math:`\Sigma` its level set of
the conserved invariants. Write :math:`S = \varphi(p)` with :math:`p` polynomial and
:math:`\varphi` increasing (:math:`p = S` for a polynomial entropy, :math:`p = q` for
:math:`S = \lambda\log q`, :math:`\lambda > 0`), so the critical points of :math:`S|_\Sigma`
are those of :math:`p|_\Sigma` and are ordered alike.

1. **Critical values, all of them.** The Lagrange system
   :math:`\nabla p = \sum_a\mu_a\nabla G_a,\ G_a = g_a` together with :math:`t = p(z)` is
   polynomial; a lex Gröbner basis eliminates everything but :math:`t` and leaves a
   univariate eliminant :math:`E(t)` whose roots contain every critical value (of real and of
   complex critical points: a superset, which only makes the basin smaller). Its real roots are
   isolated exactly (rational intervals, Sturm/Vincent). Positive-dimensional critical sets
   (the circles of tilted heavy tops) are covered: :math:`p` is constant on them.
2. **Regularity.** :math:`\Sigma` is a compact manifold: bounded because invariants bound the
   variables in turn (``_compact``: for the heavy top :math:`|\Gamma|^2 = c` bounds
   :math:`\Gamma` and then :math:`H = h` bounds :math:`L`), a manifold because the gradients
   are independent on all of it (a Gröbner basis ``[1]`` of
   :math:`\{\sum\beta_a\nabla G_a = 0, G = g, |\beta|^2 = 1\}`).
3. **The basin.** With :math:`p_c` the largest candidate value below :math:`p^* = p(z^*)`
   (for a logarithm at least 0, the domain's edge), the component :math:`U` of
   :math:`\{z\in\Sigma : p(z) > p_c\}` containing :math:`z^*` is forward invariant
   (:math:`S` never decreases). :math:`U` contains no critical point but :math:`z^*`: none has
   a value in :math:`(p_c, p^*)`, and one at a level :math:`\ge p^*` would give, by the
   mountain-pass theorem on the compact manifold (for the strict nondegenerate maximum
   :math:`z^*`), a critical value in :math:`(p_c, p^*)`.
4. **Membership** (:meth:`Basin.contains`): :math:`z_0` within ``tol`` of :math:`\Sigma`, and a
   certified path in :math:`\{p > p_c\}\cap\Sigma` from (the lift of) :math:`z_0` to
   :math:`z^*` (:mod:`.level_path`; the polyline is a simulated trajectory, used only as a
   guide) proves :math:`z_0 \in U`.

**What follows.** By LaSalle, the trajectory from :math:`z_0 \in U` stays in a compact subset
of :math:`U` and tends to the largest invariant set in :math:`\{\dot S = 0\}\cap U`. Where
:math:`M \succeq 0`, :math:`\dot S = 0` means :math:`M\nabla S = 0`: the flow there is
Hamiltonian. For the heavy top (docs: certified stability) such invariant sets are equilibria,
and the equilibria in :math:`U` are critical points of :math:`S|_\Sigma`, so the trajectory tends
to :math:`z^*`; for other systems this is the stated hypothesis ``HYPOTHESIS``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, final

import flint
import numpy as np
import sympy

from rpgeom.core import display
from rpgeom.dynamics import energy_casimir as ec
from rpgeom.dynamics.certificate import STABLE, Certificate, certify
from rpgeom.dynamics.integrate import simulate
from rpgeom.dynamics.level_path import LevelFunctions, certify_path
from rpgeom.dynamics.sympy_arb import compile_arb

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["Basin", "Membership", "basin", "HYPOTHESIS"]

#: What "relaxes to z*" assumes beyond the certificate (proved for the heavy top, docs).
HYPOTHESIS = ("the invariant sets of the flow inside {dS/dt = 0} are equilibria (true for the "
              "heavy top and the rigid body)")


@final
@dataclass(frozen=True)
class Membership:
    """Whether :math:`z_0` is certified to lie in the basin, and why (or why not)."""

    certified: bool
    reason: str

    def __bool__(self) -> bool:
        return self.certified


@final
@dataclass(frozen=True, eq=False)
class Basin:
    """The certified basin of ``certificate.state`` on its level set (module docstring).

    ``levels``: the exact values :math:`g_a` of the conserved invariants; ``p``: the
    polynomial ordering the entropy; ``p_star``, ``p_crit``: its value at :math:`z^*` and the
    threshold (exact, or an isolating interval's upper end); ``critical_values``: isolating
    intervals of every real candidate critical value; ``eliminant``: :math:`E(t)`.
    """

    system: MetriplecticSystem
    certificate: Certificate
    levels: dict[str, sympy.Expr]
    p: sympy.Expr
    p_star: sympy.Expr
    p_crit: sympy.Expr
    s_crit: float
    critical_values: tuple[tuple[sympy.Rational, sympy.Rational], ...]
    eliminant: sympy.Expr

    def contains(self, z0: Sequence[float], *, tol: float = 1e-8, t_final: float = 200.0,
                 n_out: int = 400) -> Membership:
        """Certify :math:`z_0 \\in U` (module docstring, step 4); ``tol`` is the largest
        relative distance of the invariants of ``z0`` from the level set."""
        sysm, z = self.system, np.asarray(z0, float)
        values = dict(zip(sysm.conserved, np.asarray(sysm.conserved_function(
            z, sysm.parameter_vector)).reshape(-1), strict=True))
        for name, g in self.levels.items():
            if abs(values[name] - float(g)) > tol * max(1.0, abs(float(g))):
                return Membership(False, f"z0 is not on the level set: {name}(z0) = "
                                  f"{values[name]:.10g}, the level is {float(g):.10g}")
        fns = _level_functions(self)
        if not fns.p(*(flint.arb(float(v)) for v in z)) > _ball(self.p_crit):
            return Membership(False, "S(z0) <= S_crit: outside the certified superlevel set")
        traj = simulate(sysm, z, t_final, n_out=n_out)
        zs = np.array([float(x) for x in self.certificate.state])
        far = np.linalg.norm(traj.z - zs, axis=1)
        stop = int(np.argmax(far < 1e-3)) if np.any(far < 1e-3) else None
        guide = traj.z[: (stop + 1 if stop is not None else len(traj.z))]
        path = certify_path(fns, np.vstack([guide, zs]), _ball(self.p_crit))
        if not path.ok:
            return Membership(False, f"no certified path to z* in {{S > S_crit}}: "
                              f"{path.reason}")
        return Membership(True, f"certified: a path of {path.pieces} certified pieces joins z0 "
                          f"(its lift to the level set) to z* inside {{S > S_crit}}, so z0 is "
                          f"in the basin and relaxes to z*, assuming {HYPOTHESIS}")

    def summary(self) -> str:
        return (f"{self.system.name}: basin of z* = {tuple(self.certificate.state)} on "
                f"{', '.join(f'{k} = {v}' for k, v in self.levels.items())}: S_crit = "
                f"{self.s_crit:.10g} (p_c = {float(self.p_crit):.10g}, p* = "
                f"{float(self.p_star):.10g}); {len(self.critical_values)} real candidate "
                f"critical values")

    def _repr_html_(self) -> str:
        rows = [("level set", ", ".join(f"{k} = {v}" for k, v in self.levels.items())),
                ("S_crit", f"{self.s_crit:.10g}"), ("p*", str(self.p_star)),
                ("critical values", ", ".join(f"[{float(a):.6g}, {float(b):.6g}]"
                                              for a, b in self.critical_values))]
        return display.html_table("Certified basin", ["", ""], rows)


def _ball(x: sympy.Expr) -> flint.arb:
    r = sympy.Rational(x)
    return flint.arb(flint.fmpq(int(r.p), int(r.q)))


def _level_functions(b: Basin) -> LevelFunctions:
    d = ec.derivatives(b.system)
    subs = ec.parameter_values(b.system)
    z = list(d.coords)
    gs = [sympy.sympify(g).subs(subs) for g in d.invariants]
    return LevelFunctions(
        g=tuple(compile_arb(g, z) for g in gs),
        grad=tuple(tuple(compile_arb(sympy.diff(g, v), z) for v in z) for g in gs),
        p=compile_arb(b.p, z), levels=tuple(_ball(v) for v in b.levels.values()))


def _ordering(system: MetriplecticSystem, s: sympy.Expr) -> tuple[sympy.Expr, Any, bool]:
    """``(p, phi, log)`` with S = phi(p), phi increasing and p polynomial."""
    z = list(system.coords)
    if s.is_polynomial(*z):
        return s, lambda v: v, False
    coeff, rest = s.as_independent(*z, as_Add=False)
    if isinstance(rest, sympy.log) and rest.args[0].is_polynomial(*z) and coeff.is_positive:
        return rest.args[0], lambda v: coeff * sympy.log(v), True
    raise ValueError(f"basin needs a polynomial entropy or a positive multiple of the log of "
                     f"a polynomial; got S = {s}")


def _eliminant(eqs: list[sympy.Expr], coords: Sequence[sympy.Symbol],
               mults: Sequence[sympy.Symbol], t: sympy.Symbol) -> sympy.Expr:
    """The generator of the ideal's intersection with Q[t] (lex Gröbner basis)."""
    # lex Gröbner cost depends on the order by orders of magnitude (heavy top: 3.5 s vs
    # > 60 s); eliminated first are the variables in fewest equations, among them those of
    # highest degree in the first invariant (H), which the multipliers couple most simply
    count = {v: sum(e.has(v) for e in eqs) for v in coords}
    deg = {v: sympy.degree(eqs[len(coords)], v) for v in coords}
    order = [*mults, *sorted(coords, key=lambda v: (count[v], -deg[v], str(v))), t]
    basis = sympy.groebner(eqs, *order, order="lex")
    last = basis.exprs[-1]
    if last.free_symbols - {t}:
        raise ValueError("the critical values are not isolated: the Lagrange ideal has no "
                         "univariate eliminant (is S constant on a level set?)")
    return sympy.factor(last)


def _regular(gs: Sequence[sympy.Expr], levels: Sequence[sympy.Expr],
             coords: Sequence[sympy.Symbol]) -> bool:
    beta = sympy.symbols(f"beta0:{len(gs)}")
    eqs = [sum((b * sympy.diff(g, v) for b, g in zip(beta, gs, strict=True)), sympy.S.Zero)
           for v in coords]
    eqs += [g - c for g, c in zip(gs, levels, strict=True)] + [sum(b**2 for b in beta) - 1]
    return list(sympy.groebner(eqs, *beta, *coords, order="grevlex").exprs) == [1]


def _inner(system: MetriplecticSystem, p: sympy.Expr) -> tuple[sympy.Expr, sympy.Expr] | None:
    """``(q, phi(t))`` when p = phi(q) for a monitored Casimir q and a polynomial phi of
    degree >= 2 (the Gröbner basis of q's critical points is far cheaper than p's)."""
    t = sympy.Symbol("t")
    z = list(system.coords)
    for q in (system.casimirs or {}).values():
        dq, dp = sympy.Poly(q, *z).total_degree(), sympy.Poly(p, *z).total_degree()
        if dq < 1 or dp % dq or dp // dq < 2:
            continue
        a = sympy.symbols(f"a0:{dp // dq + 1}")
        phi = sum((c * t**k for k, c in enumerate(a)), sympy.S.Zero)
        diff = sympy.Poly(sympy.expand(p - phi.subs(t, q)), *z)
        sol = sympy.solve(diff.coeffs(), a, dict=True)
        if sol:
            return sympy.sympify(q), sympy.expand(phi.subs(sol[0]).subs({c: 0 for c in a}))
    return None


def _composite(elim: sympy.Poly, phi: sympy.Poly, q_star: sympy.Expr, p_star: sympy.Expr
               ) -> tuple[tuple[sympy.Rational, sympy.Rational], ...]:
    """Enclosures of phi(c) for every real candidate critical value c of q and every real
    root c of phi' (where p = phi(q) is critical whatever q does); exact (p*, p*) for the
    values equal to p* (decided by a common root with phi - p*)."""
    t = elim.gens[0]
    cands = [*_isolate(elim, q_star)]
    dphi = phi.diff(t)
    if dphi.degree() > 0:
        cands += [(sympy.Rational(a), sympy.Rational(b)) for (a, b), _m in
                  dphi.intervals(eps=sympy.Rational(1, 10**12))]
    level = sympy.Poly(phi.as_expr() - p_star, t)
    out: set[tuple[sympy.Rational, sympy.Rational]] = {(p_star, p_star)}
    for a, b in cands:
        if a == b:
            value = phi.eval(a)
            out.add((value, value))
            continue
        common = sympy.gcd(level, elim * dphi if dphi.degree() > 0 else elim)
        if common.degree() > 0 and common.count_roots(a, b) > 0:
            continue  # exactly at the level p*
        lo, hi = _enclose(phi, a, b)
        if lo <= p_star <= hi:
            raise ValueError("a critical value cannot be separated from S(z*)")
        out.add((lo, hi))
    return tuple(sorted(out))


def _enclose(phi: sympy.Poly, a: sympy.Rational, b: sympy.Rational
             ) -> tuple[sympy.Rational, sympy.Rational]:
    """Rational bounds of phi on [a, b] (ball arithmetic, then exact endpoints)."""
    x = flint.arb(flint.fmpq(int(a.p), int(a.q))).union(flint.arb(flint.fmpq(int(b.p), int(b.q))))
    val = compile_arb(phi.as_expr(), phi.gens)(x)
    return _exact(val.lower()), _exact(val.upper())


def _exact(x: flint.arb) -> sympy.Rational:
    man, exp = x.mid().man_exp()
    return sympy.Rational(int(man)) * sympy.Rational(2) ** int(exp)


def _isolate(elim: sympy.Poly, p_star: sympy.Expr
             ) -> tuple[tuple[sympy.Rational, sympy.Rational], ...]:
    """Exact isolating intervals of the real roots of ``elim``, the root ``p_star`` exactly
    (as ``(p*, p*)``) and the others refined until they exclude it (width <= 1e-12 |root|)."""
    t = elim.gens[0]
    rest, k = elim, 0
    while rest.eval(p_star) == 0:
        rest, _ = sympy.div(rest, sympy.Poly(t - p_star, t))
        k += 1
    if k == 0:
        raise ValueError(f"p(z*) = {p_star} is not a root of the eliminant (a bug)")
    eps = sympy.Rational(1, 10**12) * max(1, abs(p_star))
    out = [(sympy.Rational(p_star), sympy.Rational(p_star))]
    for (a, b), _m in rest.intervals(eps=eps):
        out.append((sympy.Rational(a), sympy.Rational(b)))
    return tuple(sorted(out))


def _compact(gs: Sequence[sympy.Expr], coords: Sequence[sympy.Symbol]) -> bool:
    """A sufficient test that the level set is bounded: repeatedly, an invariant whose part
    of degree 2 in its not yet bounded variables V is a constant positive definite form, with
    the rest of degree <= 1 in V (coefficients in bounded variables), bounds V on the level
    set (|Gamma|^2 = c bounds Gamma; then H = h bounds L)."""
    bounded: set[sympy.Symbol] = set()
    progress = True
    while progress and len(bounded) < len(coords):
        progress = False
        for g in gs:
            v = [x for x in coords if x not in bounded and g.has(x)]
            if not v:
                continue
            poly = sympy.Poly(g, *v)
            if poly.total_degree() != 2:
                continue
            quad = sympy.hessian(sum((c * sympy.Mul(*(x**k for x, k in zip(v, m, strict=True)))
                                      for m, c in poly.terms() if sum(m) == 2), sympy.S.Zero), v)
            if quad.free_symbols or not quad.is_positive_definite:
                continue
            bounded |= set(v)
            progress = True
    return len(bounded) == len(coords)


def basin(system: MetriplecticSystem, z_eq: Sequence[Any]) -> Basin:
    """The certified :class:`Basin` of the stable equilibrium ``z_eq`` (module docstring).

    Raises ValueError if ``z_eq`` is not certified stable, the entropy is not of the form
    above, or the level set is not a regular compact manifold.
    """
    cert = certify(system, z_eq)
    if cert.verdict != STABLE or not cert.exact:
        raise ValueError(f"no basin: z* is not exactly certified stable ({cert.verdict}: "
                         f"{cert.reason})")
    d = ec.derivatives(system)
    subs = ec.parameter_values(system)
    z = list(d.coords)
    p, phi, is_log = _ordering(system, sympy.sympify(system.entropy).subs(subs))
    gs = [sympy.expand(sympy.sympify(g).subs(subs)) for g in d.invariants]
    at = dict(zip(z, cert.state, strict=True))
    levels = [g.subs(at) for g in gs]
    if not _compact(gs, z):
        raise ValueError("cannot prove the level set bounded (no invariant bounds all the "
                         "state variables): the basin argument needs a compact level set")
    if not _regular(gs, levels, z):
        raise ValueError("the level set is not a manifold everywhere (dependent gradients of "
                         "the conserved invariants somewhere on it)")
    mults = sympy.symbols(f"m0:{len(gs)}")
    t = sympy.Symbol("t")
    eqs = [sympy.diff(p, v) - sum((m * sympy.diff(g, v) for m, g in zip(mults, gs,
                                                                           strict=True)),
                                  sympy.S.Zero) for v in z]
    eqs += [g - c for g, c in zip(gs, levels, strict=True)] + [t - p]
    p_star = p.subs(at)
    inner = _inner(system, p)
    if inner is None:
        elim = _eliminant([sympy.expand(e) for e in eqs], z, mults, t)
        intervals = _isolate(sympy.Poly(elim, t), p_star)
    else:  # p = phi(q), q a Casimir: the critical values of q, mapped by phi
        q, phi_t = inner
        eqs = [sympy.diff(q, v) - sum((m * sympy.diff(g, v) for m, g in zip(
            mults, gs, strict=True)), sympy.S.Zero) for v in z] + eqs[len(z):-1] + [t - q]
        elim = _eliminant([sympy.expand(e) for e in eqs], z, mults, t)
        intervals = _composite(sympy.Poly(elim, t), sympy.Poly(phi_t, t), q.subs(at), p_star)
    below = [b for a, b in intervals if b < p_star]
    p_crit = max(below) if below else None
    if p_crit is None:
        raise ValueError("no critical value below S(z*): cannot bound the basin")
    if is_log:
        p_crit = max(p_crit, sympy.S.Zero)
    s_crit = float(phi(p_crit)) if not (is_log and p_crit == 0) else float("-inf")
    return Basin(system, cert, dict(zip(d.names, levels, strict=True)), p, p_star, p_crit,
                 s_crit, intervals, elim)
