r"""Time steps for the Zeitlin model: the implicit midpoint rule and the isospectral midpoint.

Implicit midpoint (``"midpoint"``, any scale :math:`s \ge 0`)
    :math:`W_{n+1} = W_n + hF(\bar W)`, :math:`\bar W = \tfrac12(W_n + W_{n+1})`, solved by
    Anderson-accelerated fixed-point iteration on :math:`\bar W` to a relative change of
    ``tol`` (default :math:`10^{-14}`). :math:`H` and :math:`S` are quadratic, so for them
    the midpoint rule is a discrete gradient:
    :math:`Q(W_{n+1}) - Q(W_n) = \langle D_Q(\bar W), W_{n+1}-W_n\rangle` exactly for a
    quadratic :math:`Q`. Hence

    * :math:`\Delta H = h\langle -\bar P, [\bar P, \bar W] + s M\rangle = 0`: the energy is
      conserved to the solver tolerance and rounding (both terms vanish by the
      antisymmetry of the pairing of a commutator with its own argument);
    * :math:`\Delta S = h\,s\,(S, S)(\bar W) = \tfrac{hs}4\|[\bar P, \bar W]\|^2 \ge 0`:
      the entropy never decreases. A step with :math:`\Delta S` below :math:`-`
      ``entropy_tol`` is raised as :class:`EntropyDecreaseError`, never returned.

    The Casimirs :math:`c_k`, :math:`k \ge 3`, are cubic and higher: the midpoint rule keeps
    them only to :math:`O(h^2)` per unit time for :math:`s = 0` (and they change
    physically for :math:`s > 0`).

Isospectral midpoint (``"isospectral"``, :math:`s = 0` only; Viviani, Modin–Viviani 2020)
    :math:`W_n = (I - \tfrac h2\tilde P)\tilde W(I + \tfrac h2\tilde P)`,
    :math:`W_{n+1} = (I + \tfrac h2\tilde P)\tilde W(I - \tfrac h2\tilde P)`,
    :math:`\tilde P = \Delta_N^{-1}\tilde W`. Eliminating :math:`\tilde W`,
    :math:`W_{n+1} = CW_nC^{-1}` with the Cayley transform
    :math:`C = (I + \tfrac h2\tilde P)(I - \tfrac h2\tilde P)^{-1}`, unitary because
    :math:`\tilde P` is skew-Hermitian: the spectrum of :math:`W`, hence every Casimir
    :math:`\mathrm{tr}\,f(W)`, is kept to rounding, whatever the solver tolerance. The
    energy is kept to :math:`O(h^2)` (bounded oscillation, the scheme is symplectic), not
    exactly. This is the scheme of quflow's purely Hamiltonian dynamics; the double-bracket
    dissipation is not a conjugation, so :math:`s > 0` is refused.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar, final

import numpy as np
import scipy.linalg

from rpgeom.euler2d.zeitlin import ZeitlinModel

__all__ = ["RelaxationError", "EntropyDecreaseError", "SolverError", "NonFiniteStateError",
           "StepInfo", "midpoint_step", "isospectral_step", "predict", "cayley_conjugate",
           "FieldSolver", "FixedPointMidpoint",
           "Isospectral", "FIELD_SOLVERS", "as_field_solver", "SOLVER_TOL",
           "MAX_ITERATIONS"]

#: Relative tolerance of the nonlinear solves (change of the iterate, Frobenius norm).
SOLVER_TOL = 1e-14
#: Most fixed-point iterations per step.
MAX_ITERATIONS = 200


class RelaxationError(RuntimeError):
    """A run that cannot continue (the message names the step and the problem)."""


class EntropyDecreaseError(RelaxationError):
    """A midpoint step lowered the entropy by more than the tolerance: an error, not a result."""


class SolverError(RelaxationError):
    """The nonlinear solve of a step did not converge (a smaller step usually helps)."""


class NonFiniteStateError(RelaxationError):
    """A state with NaN or infinite entries (the run diverged)."""


@final
@dataclass(frozen=True, eq=False)
class StepInfo:
    """What one step did: solver iterations, the last relative change, the entropy change,
    and the converged iterate (:math:`\bar W` or :math:`\tilde W`: the next steps
    extrapolate their starting guess from these, see :func:`predict`)."""

    iterations: int
    residual: float
    entropy_change: float
    iterate: np.ndarray | None = None


def _skew(w: np.ndarray) -> np.ndarray:
    # rounding makes the iterate drift off su(N); the projection is linear and changes
    # H and S only at rounding level
    return 0.5 * (w - w.conj().T)


def _fixed_point(update: Callable[[np.ndarray], np.ndarray], start: np.ndarray,
                 tol: float, what: str, memory: int = 5) -> tuple[np.ndarray, int, float]:
    """Solve ``x = update(x)`` by Anderson-accelerated fixed-point iteration.

    Anderson mixing (depth ``memory``) extrapolates from the last few residuals
    ``update(x) - x`` by least squares: the plain iteration contracts slowly when ``h`` times
    the stiffness of the dissipation approaches 1, and mixing restores fast convergence
    without Jacobians. The iteration stops when the relative change is <= ``tol``; the
    rounding floor of the change is about ``1e-16 N``, so a change within ``1e2 * tol``
    that no longer contracts (ratio to the previous change above 1/2) is accepted: it is
    rounding, not divergence.
    """
    x = start
    scale = max(float(np.linalg.norm(start)), np.finfo(float).tiny)
    previous, change = np.inf, np.inf
    values: list[np.ndarray] = []
    residuals: list[np.ndarray] = []
    for it in range(1, MAX_ITERATIONS + 1):
        g = update(x)
        r = g - x
        change = float(np.linalg.norm(r)) / scale
        if not np.isfinite(change):
            raise NonFiniteStateError(f"{what}: the solver produced non-finite values")
        if change <= tol or (change <= 1e2 * tol and change > 0.5 * previous):
            return g, it, change
        previous = change
        values.append(g)
        residuals.append(r)
        if len(values) > memory + 1:
            values.pop(0)
            residuals.pop(0)
        x = _anderson(values, residuals)
    raise SolverError(f"{what}: the fixed-point solve did not converge in {MAX_ITERATIONS} "
                      f"iterations (last relative change {change:.3g}); use a smaller --dt")


def _contraction(update: Callable[[np.ndarray], np.ndarray], start: np.ndarray, tol: float,
                 what: str) -> tuple[np.ndarray, int, float]:
    r"""Solve ``x = update(x)`` by plain fixed-point iteration of a contraction.

    With the observed ratio :math:`\rho` of consecutive changes (below 1/2), the a-posteriori
    bound :math:`|g - x^*| \le \tfrac{\rho}{1-\rho}|g - x|` lets the iteration stop as soon
    as the *error* of the image ``g`` is estimated within ``tol`` (relative), one iteration
    before its change is: the isospectral map contracts by about 0.02 an iteration at
    dt = 0.1, N = 64-128. The rounding-stall rule of :func:`_fixed_point` applies too.
    """
    x = start
    scale = max(float(np.linalg.norm(start)), np.finfo(float).tiny)
    previous, change = np.inf, np.inf
    for it in range(1, MAX_ITERATIONS + 1):
        g = update(x)
        change = float(np.linalg.norm(g - x)) / scale
        if not np.isfinite(change):
            raise NonFiniteStateError(f"{what}: the solver produced non-finite values")
        ratio = change / previous
        if (change <= tol or (it > 1 and ratio < 0.5 and change * ratio / (1 - ratio) <= tol)
                or (change <= 1e2 * tol and ratio > 0.5)):
            return g, it, change
        previous, x = change, g
    raise SolverError(f"{what}: the fixed-point solve did not converge in {MAX_ITERATIONS} "
                      f"iterations (last relative change {change:.3g}); use a smaller --dt")


def _anderson(values: list[np.ndarray], residuals: list[np.ndarray]) -> np.ndarray:
    """The Anderson (type II) update from the stored images and residuals.

    The least-squares problem is solved through its small Gram matrix (columns scaled to
    unit length), in the real inner product of su(N) as a real vector space (the problem is
    tiny: ``memory`` unknowns).
    """
    g, r = values[-1], residuals[-1]
    if len(values) < 2:
        return g
    d_r = np.stack([(b - a).ravel() for a, b in zip(residuals[:-1], residuals[1:], strict=True)])
    # the differences shrink by orders of magnitude over the iterations: scale each to unit
    # length, else the Gram matrix is too ill-conditioned to see the newest directions
    norms = np.linalg.norm(d_r, axis=1)
    if not np.all(norms > 0):
        return g
    d_r /= norms[:, None]
    gram = (d_r.conj() @ d_r.T).real
    rhs = (d_r.conj() @ r.ravel()).real
    gram[np.diag_indices_from(gram)] += 1e-12  # keeps nearly parallel directions solvable
    try:
        gamma = np.linalg.solve(gram, rhs) / norms
    except np.linalg.LinAlgError:
        return g
    out = g.copy()
    for c, a, b in zip(gamma, values[:-1], values[1:], strict=True):
        out -= c * (b - a)
    return out


def predict(w: np.ndarray, previous: np.ndarray | None = None,
            history: Sequence[np.ndarray] = ()) -> np.ndarray:
    r"""Start of the solve of a step from :math:`W_n` (the converged result does not depend
    on it, the number of iterations does).

    With the converged iterates of the last steps of the same size (``history``, newest
    first; the iterate of a midpoint-type step is a smooth function of the step's time),
    their polynomial extrapolation: :math:`3x_1 - 3x_2 + x_3` (error :math:`O(h^3)`) from
    three, :math:`2x_1 - x_2` from two. Else the midpoint extrapolated from the last step,
    :math:`W_n + 	frac12(W_n - W_{n-1})` (error :math:`O(h^2)`), else :math:`W_n`.
    Measured at N = 64, dt = 0.1, tolerance 1e-14: 7.9 iterations a step from the
    two-state guess, 6.0 from three iterates.
    """
    if len(history) >= 3:
        out = history[0] - history[1]
        out *= 3.0
        out += history[2]
        return out
    if len(history) == 2:
        return 2.0 * history[0] - history[1]
    return w if previous is None else 1.5 * w - 0.5 * previous


def midpoint_step(model: ZeitlinModel, w: np.ndarray, h: float, tol: float = SOLVER_TOL,
                  entropy_tol: float | None = None, previous: np.ndarray | None = None,
                  history: Sequence[np.ndarray] = ()) -> tuple[np.ndarray, StepInfo]:
    r"""One implicit-midpoint step :math:`W_n \mapsto W_{n+1}` (module docstring).

    ``entropy_tol``: the largest entropy decrease accepted as rounding; default
    ``1e-12 * (|S(W_n)| + H(W_n))`` (rounding of the quadratic forms, with room for the
    solver tolerance). ``previous``: :math:`W_{n-1}`, if known, and ``history``: the
    iterates of the last steps of this size (:attr:`StepInfo.iterate`, newest first), for
    the solver's starting guess (:func:`predict`).

    Raises :class:`EntropyDecreaseError`, :class:`SolverError` or
    :class:`NonFiniteStateError`.
    """

    def update(bar: np.ndarray) -> np.ndarray:
        return w + 0.5 * h * model.field(bar)

    bar, iterations, change = _fixed_point(update, predict(w, previous, history), tol,
                                           "implicit midpoint")
    new = _skew(2 * bar - w)
    s0, s1 = model.entropy(w), model.entropy(new)
    floor = 1e-12 * (abs(s0) + abs(model.energy(w))) if entropy_tol is None else entropy_tol
    if s1 - s0 < -floor:
        raise EntropyDecreaseError(f"implicit midpoint: the entropy decreased by "
                                   f"{s0 - s1:.3g} (> tolerance {floor:.3g})")
    return new, StepInfo(iterations, change, s1 - s0, bar)


def isospectral_step(model: ZeitlinModel, w: np.ndarray, h: float, tol: float = SOLVER_TOL,
                     entropy_tol: float | None = None, previous: np.ndarray | None = None,
                     history: Sequence[np.ndarray] = ()) -> tuple[np.ndarray, StepInfo]:
    r"""One isospectral-midpoint step (module docstring); the model's scale must be 0.

    ``entropy_tol`` is accepted for a uniform signature; the entropy (a Casimir) is kept to
    rounding by construction and its change is reported. ``previous``: :math:`W_{n-1}` and
    ``history`` (as in :func:`midpoint_step`), for the solver's starting guess.
    """
    if model.scale != 0:
        raise ValueError("the isospectral midpoint integrates the Hamiltonian flow only "
                         f"(scale s = 0); got s = {model.scale}; use the midpoint method")
    half = 0.5 * h

    def update(tilde: np.ndarray) -> np.ndarray:
        # W~ = W_n + h/2 [P~, W~] + h^2/4 P~ W~ P~ (W_n = A W~ A^H expanded, A = I - h/2 P~):
        # two products; W~P~ = (P~W~)^H since both are skew-Hermitian
        p = model.stream(tilde)
        p *= half
        pw = p @ tilde
        out = pw @ p
        out += pw
        out -= pw.conj().T
        out += w
        return out

    # plain iteration: the map contracts fast here, and Anderson mixing cost more than it
    # saved (measured, N = 64, dt = 0.1: 7.7 it, 5.5 ms/step mixed; 8.0 it, 3.7 ms/step
    # plain)
    tilde, iterations, change = _contraction(update, predict(w, previous, history), tol,
                                             "isospectral midpoint")
    new = cayley_conjugate(w, half * model.stream(tilde))
    return new, StepInfo(iterations, change, model.entropy(new) - model.entropy(w), tilde)


def cayley_conjugate(w: np.ndarray, a: np.ndarray) -> np.ndarray:
    r""":math:`CWC^\dagger` with the Cayley transform :math:`C = (I + A)(I - A)^{-1}` of the
    skew-Hermitian :math:`A`: unitary, so the spectrum of :math:`W` is kept to rounding.

    Written :math:`C = 2X - I`, :math:`X = (I - A)^{-1}`, and with :math:`W^\dagger = -W`:
    :math:`Y = XW`, :math:`WX^\dagger = -Y^\dagger`, :math:`Z = XY^\dagger`,

    .. math:: CWC^\dagger = 4XWX^\dagger - 2XW - 2WX^\dagger + W = W - 4Z - 2Y + 2Y^\dagger,

    one LU factorization and two solves with :math:`N` right-hand sides
    (:math:`\tfrac83N^3` multiply-adds) instead of forming :math:`C` and two products
    (:math:`\tfrac{11}3N^3`). The result is projected on the skew-Hermitian matrices.
    """
    lu = scipy.linalg.lu_factor(np.eye(w.shape[0]) - a, check_finite=False)
    y = scipy.linalg.lu_solve(lu, w, check_finite=False)
    z = scipy.linalg.lu_solve(lu, y.conj().T, check_finite=False)
    z *= -4.0
    z += w
    z -= 2.0 * y
    z += 2.0 * y.conj().T
    return _skew(z)


class FieldSolver(ABC):
    """A time step of a matrix-state field model, with its options (frozen).

    The field models' counterpart of :class:`rpgeom.dynamics.solvers.Solver`: the state is a
    matrix :math:`W` and the step works with matrix products (BLAS), not a CasADi graph.
    Subclasses give ``name``, ``meaning`` and :meth:`step`.
    """

    name: ClassVar[str]
    meaning: ClassVar[str]

    @abstractmethod
    def step(self, model: ZeitlinModel, w: np.ndarray, h: float,
             previous: np.ndarray | None = None, history: Sequence[np.ndarray] = ()
             ) -> tuple[np.ndarray, StepInfo]:
        r"""One step :math:`W_n \mapsto W_{n+1}` of size ``h`` (``previous``: :math:`W_{n-1}`;
        ``history``: the iterates of the last steps of size ``h``, newest first)."""


@final
@dataclass(frozen=True)
class FixedPointMidpoint(FieldSolver):
    """The implicit midpoint rule (the rule of :class:`rpgeom.dynamics.solvers.Midpoint`),
    each step solved by Anderson-accelerated fixed-point iteration to ``tol`` instead of
    Newton: no Jacobian of an :math:`N^2`-dimensional field is formed. See
    :func:`midpoint_step`."""

    tol: float = SOLVER_TOL
    entropy_tol: float | None = None
    name: ClassVar[str] = "midpoint"
    meaning: ClassVar[str] = ("implicit midpoint rule, each step solved by Anderson fixed-point "
                              "iteration (any scale s >= 0)")

    def step(self, model: ZeitlinModel, w: np.ndarray, h: float,
             previous: np.ndarray | None = None, history: Sequence[np.ndarray] = ()
             ) -> tuple[np.ndarray, StepInfo]:
        return midpoint_step(model, w, h, self.tol, self.entropy_tol, previous, history)


@final
@dataclass(frozen=True)
class Isospectral(FieldSolver):
    """The isospectral midpoint (Casimirs to rounding; scale 0 only). See
    :func:`isospectral_step`."""

    tol: float = SOLVER_TOL
    name: ClassVar[str] = "isospectral"
    meaning: ClassVar[str] = ("isospectral midpoint: W -> C W C^H with a Cayley transform C "
                              "(Casimirs kept to rounding; pure Euler, s = 0)")

    def step(self, model: ZeitlinModel, w: np.ndarray, h: float,
             previous: np.ndarray | None = None, history: Sequence[np.ndarray] = ()
             ) -> tuple[np.ndarray, StepInfo]:
        return isospectral_step(model, w, h, self.tol, None, previous, history)


#: The field solvers by name (the ``--method`` of ``rpgeom euler2d``).
FIELD_SOLVERS: dict[str, type[FieldSolver]] = {c.name: c for c in (FixedPointMidpoint,
                                                                    Isospectral)}


def as_field_solver(method: FieldSolver | str) -> FieldSolver:
    """The field solver object for ``method`` (an object or a name of :data:`FIELD_SOLVERS`)."""
    if isinstance(method, FieldSolver):
        return method
    cls = FIELD_SOLVERS.get(method) if isinstance(method, str) else None
    if cls is None:
        listing = "; ".join(f"{n}: {c.meaning}" for n, c in FIELD_SOLVERS.items())
        raise ValueError(f"unknown method {method!r} (methods: {listing})")
    return cls()
