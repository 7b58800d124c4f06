r"""Certified nonlinear stability of a relaxed equilibrium (the energy–Casimir test).

Along a metriplectic flow (admissible: :mod:`.admissibility`) the conserved invariants
:math:`G_a` (:math:`H` and the conserved Casimirs) are constant and :math:`S` never decreases.
Let :math:`\Sigma` be the level set of the :math:`G_a` through :math:`z^*`. If

1. :math:`\nabla S(z^*) = \sum_a \mu_a\nabla G_a(z^*)` (solved exactly for the multipliers;
   otherwise :math:`z^*` is refused, the residual named), and
2. the projected Hessian :math:`P = B^T\nabla^2F(z^*)B` of :math:`F = -S + \sum_a\mu_aG_a`
   on :math:`T_{z^*}\Sigma` (:mod:`.energy_casimir`) is positive definite,

then :math:`z^*` is a strict local maximum of :math:`S` on :math:`\Sigma`, and
:math:`W = F - F(z^*) + \kappa\sum_a (G_a - G_a(z^*))^2` is, for :math:`\kappa` large,
positive definite at :math:`z^*` (Finsler's lemma) with :math:`\dot W = -\dot S \le 0`: a
Lyapunov function, so :math:`z^*` is **nonlinearly (Lyapunov) stable** in the whole phase space
(Arnold; Holm–Marsden–Ratiu–Weinstein 1985; Morrison's free energy). Asymptotic stability
*relative to* :math:`\Sigma` is decided separately and exactly: the Jacobian maps into
:math:`T\Sigma` (the :math:`G_a` are conserved), and if its restriction
:math:`K = B^+ Df(z^*) B` has every eigenvalue in :math:`\mathrm{Re}\,\lambda < 0` (certified
roots of its rational characteristic polynomial) the flow on the invariant manifold
:math:`\Sigma` is exponentially attracted to :math:`z^*`.

If :math:`P` has a negative direction :math:`v` (the witness), states on :math:`\Sigma`
arbitrarily close to :math:`z^*` along :math:`v` have :math:`S > S(z^*)`; since :math:`S` never
decreases their trajectories never converge to :math:`z^*`: **unstable** in the sense of
not attracting any neighbourhood on :math:`\Sigma`. A zero eigenvalue of :math:`P` (and no
negative one) leaves the test **undecided**, and says so.

The decision is exact for a rational :math:`z^*` (floats read as the decimals they print) when
the entries of :math:`P` are rational; otherwise they are evaluated as certified ``arb`` balls.
A state that solves the Lagrange condition only within ``tol`` (a numerically relaxed state) is
accepted with ``exact = False``: the verdict is then the exact one for the projected Hessian at
the given point, and the reason says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, final

import flint
import sympy

from rpgeom.core import display
from rpgeom.core.verdict import CERTIFIED
from rpgeom.core.words import Word
from rpgeom.dynamics import energy_casimir as ec
from rpgeom.dynamics.quadratic_form import reduce_form
from rpgeom.dynamics.sympy_arb import to_arb, to_fraction_or_arb

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["show", "Stability", "STABLE", "UNSTABLE", "UNDECIDED", "Certificate", "certify",
           "relative_spectrum"]


def show(x: Any) -> str:
    """An exact number as its word (``-13/10``), or as 12 digits when it is long."""
    text = str(x)
    return text if len(text) <= 32 else f"{float(sympy.sympify(x)):.12g}"


class Stability(Word):
    """The verdict of a stability certificate; a member equals, prints and serialises as its
    word."""

    STABLE = "stable"
    UNSTABLE = "unstable"
    UNDECIDED = "undecided"


STABLE = Stability.STABLE
UNSTABLE = Stability.UNSTABLE
UNDECIDED = Stability.UNDECIDED


@final
@dataclass(frozen=True, eq=False)
class Certificate:
    """The energy–Casimir certificate of one state (see the module docstring).

    ``multipliers`` maps each conserved invariant (``"H"`` first) to its exact multiplier;
    ``hessian`` is the projected Hessian :math:`P` in the tangent basis ``basis`` (columns);
    ``witness`` a tangent vector (state coordinates) with :math:`v^T\\nabla^2F v` =
    ``witness_value`` < 0 (unstable) or a null direction (undecided); ``asymptotic`` whether
    the flow restricted to :math:`\\Sigma` is certified exponentially attracted (None: not
    decided); ``exact`` False when :math:`z^*` solves the Lagrange condition only within the
    tolerance.
    """

    system: str
    state: tuple[sympy.Expr, ...]
    verdict: Stability
    multipliers: dict[str, sympy.Expr]
    hessian: sympy.Matrix
    basis: sympy.Matrix
    reason: str
    witness: tuple[sympy.Expr, ...] | None = None
    witness_value: sympy.Expr | None = None
    asymptotic: bool | None = None
    exact: bool = True
    residual: float = 0.0
    state_names: tuple[str, ...] = field(default=())

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (exact numbers as strings, e.g. ``"-13/10"``)."""
        def s(x: Any) -> str:
            return str(sympy.nsimplify(x)) if not isinstance(x, str) else x

        return {"system": self.system, "state": [s(x) for x in self.state],
                "verdict": str(self.verdict),
                "multipliers": {k: s(v) for k, v in self.multipliers.items()},
                "projected_hessian": [[s(x) for x in self.hessian.row(i)]
                                      for i in range(self.hessian.rows)],
                "tangent_basis": [[s(x) for x in self.basis.col(j)]
                                  for j in range(self.basis.cols)],
                "witness": None if self.witness is None else [s(x) for x in self.witness],
                "witness_value": None if self.witness_value is None else s(self.witness_value),
                "asymptotic_on_level_set": self.asymptotic, "exact": self.exact,
                "lagrange_residual": self.residual, "reason": self.reason}

    def summary(self) -> str:
        mult = ", ".join(f"{k}: {show(v)}" for k, v in self.multipliers.items())
        out = [f"{self.system}: {self.verdict} (multipliers {mult})", self.reason]
        if self.asymptotic is not None:
            out.append("exponentially attracting on the level set (linearization on T Sigma "
                       "certified Hurwitz)" if self.asymptotic else "not certified "
                       "exponentially attracting on the level set (a root with Re >= 0)")
        if self.witness is not None:
            out.append(f"witness direction: ({', '.join(show(w) for w in self.witness)})")
        return "\n".join(out)

    def _repr_html_(self) -> str:
        rows = [("verdict", str(self.verdict)), ("state", ", ".join(map(str, self.state))),
                *((f"multiplier of {k}", str(v)) for k, v in self.multipliers.items()),
                ("projected Hessian", f"${sympy.latex(self.hessian)}$"),
                ("asymptotic on the level set", str(self.asymptotic)),
                ("exact", str(self.exact)), ("reason", self.reason)]
        if self.witness is not None:
            rows.append(("witness", ", ".join(map(str, self.witness))))
        return display.html_table("Energy–Casimir certificate", ["", ""], rows)


def relative_spectrum(system: MetriplecticSystem, subs: dict[Any, Any], basis: sympy.Matrix
                      ) -> bool | None:
    """Whether :math:`K = B^+Df(z^*)B` (the linearization on :math:`T\\Sigma`) is certified
    Hurwitz: True (all roots certified in Re < 0), False (a root certified in Re >= 0... or
    exactly 0), None (a root's real part not separated from 0)."""
    if basis.cols == 0:
        return True
    jac = ec.jacobian(system).subs(subs)
    k = ((basis.T * basis).inv() * basis.T * jac * basis).applyfunc(sympy.cancel)
    if not all(x.is_Rational for x in k):
        return None
    t = sympy.Symbol("t")
    coeffs = sympy.Poly(k.charpoly(t).as_expr(), t).all_coeffs()
    poly = flint.fmpq_poly([flint.fmpq(int(c.p), int(c.q)) for c in reversed(coeffs)])
    if poly.coeffs()[0] == 0:
        return False  # a zero eigenvalue
    roots: list[tuple[Any, int]] = list(poly.complex_roots())  # type: ignore[arg-type]
    for root, _mult in roots:
        if root.real < 0:
            continue
        return False if root.real >= 0 else None
    return True


def _decide(system: MetriplecticSystem, p: sympy.Matrix, basis: sympy.Matrix
            ) -> tuple[Stability, str, tuple[sympy.Expr, ...] | None, Any]:
    entries = [[to_fraction_or_arb(x) for x in p.row(i)] for i in range(p.rows)]
    red = reduce_form(entries)
    kind = "exact" if all(not isinstance(x, flint.arb) for row in entries for x in row) \
        else "certified ball"
    if red.kind == "definite":
        return STABLE, (f"the projected Hessian of F = -S + mu H + sum nu C is positive definite "
                        f"({kind} pivots {', '.join(show(x) for x in red.pivots)}): a strict "
                        f"local maximum of S on the level set, Lyapunov stable"), None, None
    if red.kind == "uncertain":
        return UNDECIDED, ("a pivot of the projected Hessian could not be separated from 0 in "
                           "ball arithmetic"), None, None
    assert red.witness is not None
    vec = basis * sympy.Matrix([sympy.nsimplify(x) if not isinstance(x, flint.arb)
                                else sympy.Float(str(x.mid())) for x in red.witness])
    if red.kind == "negative":
        return UNSTABLE, (f"the projected Hessian has a negative direction (v^T P v = "
                          f"{show(red.value)}): states on the level set near z* along the witness "
                          f"have higher entropy and never return"), tuple(vec), red.value
    return UNDECIDED, (f"the projected Hessian is only semi-definite ({red.zeros} zero "
                       f"eigenvalue(s)): the quadratic test cannot decide"), tuple(vec), 0


def certify(system: MetriplecticSystem, z_eq: Sequence[Any], *, tol: float = 1e-9
            ) -> Certificate:
    """The energy–Casimir :class:`Certificate` of ``z_eq`` (see the module docstring).

    Raises ValueError when ``z_eq`` is not a critical point of S on its level set (residual
    of the Lagrange condition above ``tol`` times the gradients' scale, named) or not an
    equilibrium of the flow.
    """
    z = ec.exact_state(system, z_eq)
    system.check_state([float(x) for x in z])  # length, finiteness, domain (e.g. Gamma.L > 0)
    d = ec.derivatives(system)
    subs = {**ec.parameter_values(system), **dict(zip(d.coords, z, strict=True))}
    grad_s = d.grad_entropy.subs(subs).applyfunc(sympy.cancel)
    grads = [g.subs(subs).applyfunc(sympy.cancel) for g in d.grads]
    if any(not x.is_finite for x in grad_s):
        raise ValueError(f"the entropy of {system.name!r} is not differentiable at z = {z}")
    names = tuple(system.state_names)
    solved = ec.multipliers(grad_s, grads)
    basis = ec.tangent_basis(grads)
    if solved is None:
        return Certificate(system.name, z, UNDECIDED, {}, sympy.zeros(0, 0), basis,
                           "the gradients of the conserved invariants are linearly dependent "
                           "at z*: the level set is not a manifold there", state_names=names)
    mu, res = solved
    scale = max([1.0, *(abs(float(x)) for x in grad_s)])
    r = float(sympy.sqrt(sum(x**2 for x in res)).evalf())
    if r > tol * scale:
        shown = ", ".join(f"{n}: {float(m):.6g}" for n, m in zip(d.names, mu, strict=True))
        raise ValueError(f"z is not a critical point of S on its level set: the Lagrange "
                         f"residual |grad S - sum mu_a grad G_a| = {r:.3g} (multipliers "
                         f"{shown})")
    _check_equilibrium(system, subs, tol * scale)
    mult = {n: sympy.nsimplify(m) for n, m in zip(d.names, mu, strict=True)}
    p = ec.projected_hessian(d, mu, basis, subs)
    verdict, reason, witness, wval = _decide(system, p, basis)
    if system.admissibility.verdict != CERTIFIED and verdict == STABLE:
        verdict = UNDECIDED
        reason += "; but S is not proved non-decreasing (admissibility not certified)"
    asym = relative_spectrum(system, subs, basis) if verdict == STABLE else None
    if r > 0:
        reason += (f"; z solves the Lagrange condition only within {r:.3g}: the verdict is "
                   "exact for the projected Hessian at the given point")
    return Certificate(system.name, z, verdict, mult, p, basis, reason, witness, wval, asym,
                       exact=r == 0, residual=r, state_names=names)


def _check_equilibrium(system: MetriplecticSystem, subs: dict[Any, Any], tol: float) -> None:
    f = [to_arb(sympy.sympify(e).subs(subs)) for e in system.equations]
    worst = max((abs(x).upper() for x in f), default=flint.arb(0))
    if worst > tol:
        raise ValueError(f"z is a critical point of S on its level set but not an equilibrium "
                         f"of the flow: |f(z)| up to {float(worst):.3g}")
