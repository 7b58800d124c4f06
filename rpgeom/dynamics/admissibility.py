r"""Admissibility of a metriplectic system, decided once when the system is built.

A system :math:`\dot z = J\nabla H + s\,M(z)\nabla S` with
:math:`M^{ik} = R^{ijkl}\partial_jH\,\partial_lH` (the bracket :math:`(F,G) = (F,H;G,H)`) is
*metriplectic* when

1. :math:`S` is a Casimir, :math:`J\nabla S = 0` (decided exactly); otherwise the split into a
   Hamiltonian and a dissipative part is not metriplectic and the system is refused unless
   built with ``allow_non_casimir_entropy=True`` (it then reports itself as not metriplectic);
2. the dissipation scale :math:`s` is positive at the parameter values (refused otherwise);
3. :math:`M(z)` is positive semi-definite: :math:`(F,F) = (F,H;F,H) \ge 0`.

For 3 the verdict is one of

``certified``
    an exact proof. When the curvature tensor is constant (a Lie–Poisson structure with a
    constant metric) and :math:`\nabla H(z) = \sum_m b_m\,\phi_m(z)` spans the subspace
    :math:`V = \mathrm{span}\{b_m\}` (for a quadratic H with invertible Hessian, all of
    :math:`\mathbb R^n`), :math:`(\alpha,\beta;\alpha,\beta) \ge 0` for all covectors α and all
    :math:`\beta \in V` follows from the positive semi-definiteness of the symmetric rational
    matrix :math:`Q_{(i a),(k b)} = R^{ijkl} B_{ja} B_{lb}` (B a basis of V), shown by an exact
    :math:`LDL^T` factorisation. With :math:`V = \mathbb R^n` this is the curvature operator on
    :math:`\Lambda^2` (Q vanishes on symmetric tensors).
``violated``
    an exact witness: a rational state z and covector α with :math:`\alpha^T M(z)\alpha < 0`,
    and, when one was found, a rational state where :math:`\dot S = s\,(S,S) < 0`.
``undecided``
    neither; the evidence is the smallest eigenvalue of M over the sampled states.

Everything is evaluated at the parameter values the system was built with (floats read as
exact decimals). A dissipation that vanishes identically (e.g. a flat metric: e(2) with the
Euclidean metric) is certified with a warning that says why. Results are cached by the
system's source hash and parameters, so rebuilding a registered system costs nothing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import flint
import numpy as np
import sympy

from rpgeom.core.certified import certified_sign
from rpgeom.core.exact import is_zero
from rpgeom.core.exact_linalg import fmpq_matrix, is_positive_semidefinite, to_fmpq
from rpgeom.core.verdict import CERTIFIED, UNDECIDED, VIOLATED, Verdict
from rpgeom.dynamics.status import COMPLETED, ENTROPY_DECREASED
from rpgeom.geometry.brackets import KulkarniNomizuBracket

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem
    from rpgeom.dynamics.trajectory import Trajectory

__all__ = ["Admissibility", "Witness", "Verdict", "CERTIFIED", "VIOLATED", "UNDECIDED", "decide",
           "admit", "entropy_production", "check_scale", "check_entropy", "monitor_entropy",
           "ENTROPY_TOL", "non_casimir_entropy_terms", "ldl_positive_semidefinite"]

# the vocabulary is defined once, in rpgeom.core.verdict

_CACHE: dict[tuple[Any, ...], Admissibility] = {}
_SAMPLES = 48
#: Relative tolerance of the entropy monitor of :func:`monitor_entropy`.
ENTROPY_TOL = 1e-8


@dataclass(frozen=True)
class Witness:
    r"""An exact certificate of indefiniteness: :math:`\alpha^T M(z)\alpha =` ``value`` < 0.

    ``entropy_state``/``entropy_rate``: a rational state where :math:`\dot S < 0` (or None);
    the rate is exact, a rational or a constant such as :math:`-\tfrac{375}{64}\cos(49/8)^2`
    (its sign certified by ball arithmetic, :mod:`rpgeom.core.certified`).
    """

    state: tuple[sympy.Rational, ...]
    covector: tuple[sympy.Rational, ...]
    value: sympy.Rational
    entropy_state: tuple[sympy.Rational, ...] | None = None
    entropy_rate: sympy.Expr | None = None

    def describe(self, names: Sequence[str]) -> str:
        def show(v: Sequence[Any]) -> str:
            return ", ".join(f"{n}={x}" for n, x in zip(names, v, strict=True))

        exact = str(self.value) if len(str(self.value)) <= 24 else "exact"
        text = (f"(F,F) = {float(self.value):.4g} ({exact}) < 0 at {show(self.state)} "
                f"for dF = ({', '.join(map(str, self.covector))})")
        if self.entropy_state is not None:
            text += (f"; dS/dt = {float(self.entropy_rate or 0):.4g} < 0 at "
                     f"{show(self.entropy_state)}")
        return text


@dataclass(frozen=True)
class Admissibility:
    """The verdict on a system (see the module docstring)."""

    verdict: Verdict
    reason: str
    entropy_is_casimir: bool = True
    witness: Witness | None = None
    warnings: tuple[str, ...] = ()
    evidence: Mapping[str, Any] = field(default_factory=dict)
    state_names: tuple[str, ...] = ()

    @property
    def metriplectic(self) -> bool:
        """Whether the system is metriplectic: S a Casimir and the bracket not violated."""
        return self.entropy_is_casimir and self.verdict != VIOLATED

    def summary(self) -> str:
        """One line: the verdict, its reason and the witness."""
        text = f"dissipation {self.verdict}: {self.reason}"
        if self.witness is not None:
            text += "; witness: " + self.witness.describe(self.state_names)
        if not self.entropy_is_casimir:
            text += "; S is not a Casimir: the system is not metriplectic"
        return text

    def as_dict(self) -> dict[str, Any]:
        w = self.witness
        return {"verdict": self.verdict, "reason": self.reason, "metriplectic": self.metriplectic,
                "entropy_is_casimir": self.entropy_is_casimir, "warnings": list(self.warnings),
                "witness": None if w is None else {
                    "state": [str(x) for x in w.state], "covector": [str(x) for x in w.covector],
                    "value": str(w.value),
                    "entropy_state": None if w.entropy_state is None
                    else [str(x) for x in w.entropy_state],
                    "entropy_rate": None if w.entropy_rate is None else str(w.entropy_rate)},
                "evidence": dict(self.evidence)}


# -- exact linear algebra ------------------------------------------------------------------
def ldl_positive_semidefinite(matrix: Sequence[Sequence[Any]]) -> bool:
    r"""Exact test of positive semi-definiteness of a symmetric rational matrix.

    The matrix is converted exactly to a :class:`flint.fmpq_mat` (entries as for
    ``Fraction(str(x))``: a non-rational entry raises the same error) and decided by
    FLINT's exact characteristic polynomial (:func:`rpgeom.core.exact_linalg.
    is_positive_semidefinite`): the same verdict as symmetric :math:`LDL^T` elimination
    with diagonal pivoting, the certificate's name, with the arithmetic in the library.
    """
    return is_positive_semidefinite(fmpq_matrix(matrix))


def _rational(x: Any) -> sympy.Rational:
    return sympy.Rational(str(x)) if not isinstance(x, sympy.Basic) else sympy.nsimplify(x)


# -- the checks ------------------------------------------------------------------------------
def _parameter_values(system: MetriplecticSystem) -> dict[sympy.Symbol, sympy.Rational]:
    return {sym: sympy.Rational(repr(system.parameters[n]))
            for sym, n in zip(system.parameter_symbols, system.parameter_names, strict=True)}


def check_scale(system: MetriplecticSystem) -> None:
    """Refuse a dissipation scale that is not positive at the parameter values."""
    value = sympy.sympify(system.dissipation_scale).subs(_parameter_values(system))
    if value.free_symbols or not value.is_positive:
        raise ValueError(f"system {system.name!r}: the dissipation scale must be positive, "
                         f"got {system.dissipation_scale} = {value} (the convention is s > 0; "
                         "the sign of the dissipation is the bracket's, and whether the entropy "
                         "can decrease is what the admissibility verdict decides)")


def non_casimir_entropy_terms(system: MetriplecticSystem) -> list[sympy.Expr]:
    r"""The nonzero components of :math:`J\nabla S` (empty: S is a Casimir), exactly."""
    if system.entropy is None:
        return []
    field_s = system.poisson.hamiltonian_vector_field(system.entropy)
    return [sympy.factor(f) for f in field_s if not is_zero(f)]


def check_entropy(system: MetriplecticSystem, allow_non_casimir: bool = False) -> None:
    """Refuse an entropy that is not a Casimir unless ``allow_non_casimir``."""
    terms = non_casimir_entropy_terms(system)
    if terms and not allow_non_casimir:
        raise ValueError(f"system {system.name!r}: the entropy {system.entropy} is not a Casimir "
                         f"(J dS has components {terms}); to build it anyway (it is then not "
                         "metriplectic) pass allow_non_casimir_entropy=True, or set "
                         "allow_non_casimir_entropy = true in a system file")


def admit(system: MetriplecticSystem) -> Admissibility:
    """Refuse a non-positive scale or a non-Casimir S (unless allowed); decide the rest."""
    check_scale(system)
    check_entropy(system, allow_non_casimir=system.allow_non_casimir_entropy)
    return decide(system)


def entropy_production(system: MetriplecticSystem) -> sympy.Expr:
    r""":math:`\dot S = s\,(S,S) = s\,M^{ik}\partial_iS\,\partial_kS`, exact (0 without S)."""
    if system.entropy is None:
        return sympy.Integer(0)
    ds = [sympy.diff(system.entropy, z) for z in system.coords]
    return sympy.factor(sum((ds[i] * f for i, f in enumerate(system.dissipative_field)),
                            sympy.Integer(0)))


def monitor_entropy(traj: Trajectory, tol: float = ENTROPY_TOL) -> Trajectory:
    r"""Give a completed trajectory whose entropy decreases the status ``entropy_decreased``.

    The entropy decreases past the tolerance at the first sample where
    :math:`S(t) < \max_{t' \le t} S(t') - \mathrm{tol}\cdot\max(1, \max|S|)`; the message
    says when and by how much.
    """
    if traj.status != COMPLETED or "S" not in traj.invariants:
        return traj
    s = np.asarray(traj.invariants["S"], dtype=float)
    drop = s - np.maximum.accumulate(s)
    bad = np.nonzero(drop < -tol * max(1.0, float(np.abs(s).max())))[0]
    if not len(bad):
        return traj
    i = int(bad[0])
    return replace(traj, status=ENTROPY_DECREASED,
                   message=f"the entropy decreased at t = {traj.t[i]:.6g} (by "
                           f"{-float(drop[i]):.3g} below its running maximum; tolerance "
                           f"{tol:g} x max(1, |S|)); it reached {float(s.min()):.6g}")


def _gradient_span(grad: list[sympy.Expr], coords: Sequence[sympy.Symbol]) -> sympy.Matrix | None:
    """A basis (columns) of the span of the coefficient vectors of a polynomial gradient."""
    try:
        polys = [sympy.Poly(g, *coords) for g in grad]
    except sympy.PolynomialError:
        return None
    if any(p.domain not in (sympy.ZZ, sympy.QQ) for p in polys):
        return None
    monomials = sorted({m for p in polys for m in p.monoms()})
    cols = sympy.Matrix([[p.coeff_monomial(m) for m in monomials] for p in polys])
    if cols.shape[1] == 0:
        return sympy.zeros(len(grad), 0)
    return sympy.Matrix.hstack(*cols.columnspace()) if cols.rank() else sympy.zeros(len(grad), 0)


def _certify(comp: Mapping[Any, Any], basis: sympy.Matrix, n: int) -> bool | None:
    """PSD of :math:`Q_{(ia),(kb)} = R^{ijkl}B_{ja}B_{lb}` (None: Q vanishes, M = 0).

    Q (the curvature operator on the planes through the span of dH) is accumulated in
    exact fmpq entries and decided by FLINT.
    """
    m = basis.shape[1]
    b = [[to_fmpq(basis[j, a]) for a in range(m)] for j in range(n)]
    q = flint.fmpq_mat(n * m, n * m)
    for (i, j, k, l), v in comp.items():
        fv = to_fmpq(v)
        for a in range(m):
            if b[j][a] == 0:
                continue
            for c in range(m):
                if b[l][c] != 0:
                    q[i * m + a, k * m + c] += fv * b[j][a] * b[l][c]
    if all(x == 0 for x in q.entries()):
        return None
    return is_positive_semidefinite(q)


def _samples(system: MetriplecticSystem, subs: Mapping[Any, Any]) -> list[np.ndarray]:
    rng = np.random.default_rng(12)
    cons = [sympy.lambdify(system.coords, sympy.sympify(c.expression).subs(subs))
            for c in system.state_constraints]
    out = []
    for _ in range(4 * _SAMPLES):
        z = np.round(rng.normal(size=system.dim) * 4) / 4 + 0.5
        if all(float(c(*z)) > 0 for c in cons):
            out.append(z)
        if len(out) == _SAMPLES:
            break
    return out


def _search(system: MetriplecticSystem, comp: Mapping[Any, Any],
            subs: Mapping[Any, Any]) -> tuple[Witness | None, float]:
    """Sample M(z); verify the most negative direction exactly. Returns (witness, min eig)."""
    n, coords = system.dim, system.coords
    dh = [sympy.diff(system.hamiltonian, z).subs(subs) for z in coords]
    items = [(idx, sympy.sympify(v).subs(subs)) for idx, v in comp.items()]

    def real(e: Any, point: Mapping[Any, Any], what: str) -> float:
        try:
            return float(e.subs(point))
        except TypeError:  # sympy: "Cannot convert complex to float"
            at = ", ".join(f"{c} = {float(v):.4g}" for c, v in point.items())
            raise ValueError(f"{what} is not real at the sampled state {at} (e.g. a power "
                             "of a negative number with a non-integer exponent): the system "
                             "is not defined there; declare a [domain] that excludes such "
                             "states") from None

    def matrix(z: Any, exact: bool) -> Any:
        point = dict(zip(coords, z, strict=True))
        g = [e.subs(point) if exact else real(e, point, "the gradient of the Hamiltonian")
             for e in dh]
        m = sympy.zeros(n, n) if exact else np.zeros((n, n))
        for (i, j, k, l), v in items:
            vv = v.subs(point) if exact else real(v, point, "the curvature")
            m[i, k] += vv * g[j] * g[l]
        return m

    lowest, found = np.inf, None
    for z in _samples(system, subs):
        ev, vec = np.linalg.eigh(matrix(z, False))
        lowest = min(lowest, float(ev[0]))
        if ev[0] < -1e-9 * max(1.0, float(np.abs(ev).max())) and found is None:
            zq = [_rational(x) for x in z]
            alpha = [sympy.Rational(Fraction(float(x)).limit_denominator(1000).numerator,
                                    Fraction(float(x)).limit_denominator(1000).denominator)
                     for x in vec[:, 0]]
            value = sympy.nsimplify((sympy.Matrix([alpha]) * matrix(zq, True)
                                     * sympy.Matrix(alpha))[0, 0])
            if value < 0:
                found = Witness(tuple(zq), tuple(alpha), value)
    return found, lowest


def _entropy_witness(system: MetriplecticSystem, subs: Mapping[Any, Any]
                     ) -> tuple[tuple[sympy.Rational, ...], sympy.Expr] | None:
    rate = sympy.sympify(system.entropy_production).subs(subs)
    f = sympy.lambdify(system.coords, rate)
    for z in _samples(system, subs):
        if float(f(*z)) < 0:
            zq = tuple(_rational(x) for x in z)
            value = rate.subs(dict(zip(system.coords, zq, strict=True)))
            # an exact constant, rational or not (cos(49/8)): its sign certified by arb
            # balls, never read from a float or forced into a Rational
            if certified_sign(value) == -1:
                return zq, value
    return None


def _kn_semidefinite(four: KulkarniNomizuBracket, subs: Mapping[Any, Any]) -> bool:
    r"""Both constant factors PSD: then on the plane of (dF, dH), with S, M their Gram
    matrices, :math:`(F,F) = S_{11}M_{22} + S_{22}M_{11} - 2S_{12}M_{12}
    = \mathrm{tr}(S\,\mathrm{cof}\,M) \ge 0` (cof M is PSD with M)."""
    mats = [four.sigma.subs(subs), four.mu.subs(subs)]
    if any(m.free_symbols for m in mats):
        return False
    return all(ldl_positive_semidefinite(m.tolist()) for m in mats)


def decide(system: MetriplecticSystem) -> Admissibility:
    """The verdict on ``system`` (cached; see the module docstring)."""
    key = (system.source_hash, tuple(sorted(system.parameters.items())))
    if key not in _CACHE:
        _CACHE[key] = _decide(system)
    return _CACHE[key]


def _decide(system: MetriplecticSystem) -> Admissibility:
    names = tuple(system.state_names)
    casimir = not non_casimir_entropy_terms(system)
    if system.entropy is None:
        return Admissibility(CERTIFIED, "no entropy: a Hamiltonian system", True, state_names=names)
    subs = _parameter_values(system)
    four = system.four_bracket
    comp = four.components() if four is not None else system.connection.curvature().components()
    if not comp:
        why = ("the 4-bracket vanishes" if four is not None else
               "the curvature of the metric vanishes (a flat metric)")
        return Admissibility(CERTIFIED, "the dissipation vanishes identically", casimir,
                             warnings=(f"the dissipation is identically zero: {why}, so S is "
                                       "constant and the system is Hamiltonian",),
                             state_names=names)
    if isinstance(four, KulkarniNomizuBracket) and _kn_semidefinite(four, subs):
        return Admissibility(CERTIFIED, "Kulkarni-Nomizu bracket of positive semi-definite "
                             "sigma and mu (exact LDL^T): (F,F) >= 0 by construction", casimir,
                             state_names=names)
    coords = set(system.coords)
    constant = all(not (sympy.sympify(v).free_symbols & coords) for v in comp.values())
    grad = [sympy.expand(sympy.diff(system.hamiltonian, z).subs(subs)) for z in system.coords]
    basis = _gradient_span(grad, system.coords) if constant else None
    if basis is not None:
        ok = _certify(comp, basis, system.dim)
        if ok is None:
            return Admissibility(CERTIFIED, "(F,F) vanishes on the gradients of H", casimir,
                                 warnings=("the dissipation is identically zero: the curvature "
                                           "vanishes on every plane containing dH",),
                                 state_names=names)
        if ok:
            return Admissibility(
                CERTIFIED, f"exact LDL^T: (a,b;a,b) >= 0 for all covectors a and b in the "
                f"{basis.shape[1]}-dimensional span of dH (constant curvature)", casimir,
                state_names=names)
    witness, lowest = _search(system, comp, subs)
    evidence = {"samples": _SAMPLES, "min_eigenvalue": lowest}
    if witness is None:
        return Admissibility(UNDECIDED, "no exact certificate and no negative direction in "
                             f"{_SAMPLES} sampled states (min eigenvalue of M {lowest:.3g})",
                             casimir, evidence=evidence, state_names=names)
    ent = _entropy_witness(system, subs)
    if ent is not None:
        witness = Witness(witness.state, witness.covector, witness.value, *ent)
    return Admissibility(VIOLATED, "the bracket (F,G) = (F,H;G,H) is indefinite", casimir,
                         witness=witness, evidence=evidence, state_names=names)
