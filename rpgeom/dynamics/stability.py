r"""Relaxed equilibria and linear stability of metriplectic systems.

``relax`` finds the equilibrium that the trajectory from a given state actually
reaches: it integrates until the vector field is small, then polishes with
Gauss–Newton on :math:`f(z) = 0` together with the conserved invariants
:math:`I_k(z) = I_k(z_0)` (the equilibria of a metriplectic flow come in families
parametrised by the invariants, so :math:`f = 0` alone is rank-deficient).

``linearize`` returns :math:`M = \partial f/\partial z` at an equilibrium and its
eigenvalues. Each independent conserved invariant whose level sets foliate the
equilibrium family contributes one zero eigenvalue; the classification is

* ``"asymptotically stable on the invariant level set"``: the only eigenvalues with
  :math:`|\mathrm{Re}\,\lambda| \le` tol are the expected zeros and all others have
  :math:`\mathrm{Re}\,\lambda < 0`;
* ``"unstable"``: some :math:`\mathrm{Re}\,\lambda >` tol;
* ``"marginal"``: otherwise (extra eigenvalues on the imaginary axis).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, final

import numpy as np

from rpgeom.core import display
from rpgeom.dynamics.gate import admit_run
from rpgeom.dynamics.integrate import simulate
from rpgeom.dynamics.solvers import Solver, as_solver

if TYPE_CHECKING:
    from rpgeom.dynamics.model import NumericModel

__all__ = ["Equilibrium", "Linearization", "relax", "linearize", "linear_classification",
           "classify_spectrum", "expected_zeros", "STABLE", "UNSTABLE", "MARGINAL"]

STABLE = "asymptotically stable on the invariant level set"
UNSTABLE = "unstable"
MARGINAL = "marginal"


@final
@dataclass(frozen=True, eq=False)
class Equilibrium:
    """Result of :func:`relax`.

    ``converged`` is False (and ``message`` says why) when no equilibrium was reached;
    ``z`` is then the last state computed, not an equilibrium.
    """

    z: np.ndarray
    converged: bool
    t_reached: float
    residual: float
    invariant_error: float
    message: str = ""

    def _repr_html_(self) -> str:
        state = ", ".join(f"{v:.10g}" for v in self.z)
        rows = [("converged", self.converged), ("state z", state),
                ("t reached", f"{self.t_reached:g}"), ("|f(z)|", f"{self.residual:.3g}"),
                ("invariant error", f"{self.invariant_error:.3g}")]
        if self.message:
            rows.append(("message", self.message))
        return display.html_table("Equilibrium", ["", ""], rows)


@final
@dataclass(frozen=True, eq=False)
class Linearization:
    """:math:`\\delta\\dot z = M\\,\\delta z` at ``z``.

    Fields include ``matrix``, ``eigenvalues`` and ``classification``.
    """

    z: np.ndarray
    matrix: np.ndarray
    eigenvalues: np.ndarray
    classification: str
    expected_zeros: int
    tolerance: float

    def structural_eigenvalues(self) -> np.ndarray:
        r"""``eigenvalues`` with the ``expected_zeros`` of smallest modulus set to exactly 0
        (those within ``tolerance``): they are zero by structure, not by rounding. At an
        equilibrium :math:`dI\,Df = -D^2I\,f = 0` for each conserved invariant I, so the
        gradients of the invariants are left null vectors of the Jacobian; what the float
        eigen-solver prints there (``-4.1e-65``) is rounding."""
        ev = np.array(self.eigenvalues, dtype=complex)
        small = np.argsort(np.abs(ev))[: self.expected_zeros]
        ev[small[np.abs(ev[small]) <= self.tolerance]] = 0.0
        return ev

    def _repr_html_(self) -> str:
        rows = [(k + 1, f"{e.real:.6g}", f"{e.imag:.6g}")
                for k, e in enumerate(self.structural_eigenvalues())]
        caption = (f"Linearization: {self.classification} ({self.expected_zeros} zero "
                   f"eigenvalues expected from the invariants)")
        return display.html_table(caption, ["", "Re λ", "Im λ"], rows)


def relax(system: NumericModel, z0: Sequence[float] | np.ndarray, *, t_max: float = 5000.0,
          chunk: float = 50.0, field_tol: float = 1e-6, polish_tol: float = 1e-11,
          solver: Solver | str | None = None, allow_indefinite: bool = False,
          rtol: float | None = None, atol: float | None = None) -> Equilibrium:
    """Integrate from ``z0`` until :math:`|f| <` ``field_tol`` (or ``t_max``), then polish.

    ``solver`` (default :class:`~rpgeom.dynamics.solvers.Cvodes`; ``rtol``/``atol`` its
    keyword spelling) integrates in chunks of ``chunk``; the gate of
    :mod:`rpgeom.dynamics.gate` applies (``allow_indefinite``).

    Returns an :class:`Equilibrium`; ``converged`` is False if the trajectory failed,
    never came near an equilibrium by ``t_max``, or the polished point does not satisfy
    :math:`|f| <` ``polish_tol`` with the invariants of ``z0``.
    """
    # imported here: scipy.optimize costs ~0.2 s and only relax needs it (short CLI start-up)
    from scipy.optimize import least_squares

    run_with = as_solver(solver, rtol=rtol, atol=atol)
    admit_run(system, "relax", allow_indefinite)
    z = system.check_state(z0)
    p = system.parameter_vector
    cons = system.conserved_function
    target = np.asarray(cons(z, p)).reshape(-1)
    t = 0.0
    while True:
        f_norm = float(np.linalg.norm(np.asarray(system.rhs(z, p)).reshape(-1)))
        if f_norm < field_tol:
            break
        if t >= t_max:
            return Equilibrium(z, False, t, f_norm, float("nan"),
                               f"no equilibrium reached by t = {t:g} (|f| = {f_norm:.3g})")
        # samples every chunk/500: a stop (leaving the domain) is located as finely as a
        # default simulate locates it, not at the end of a coarse output interval
        traj = simulate(system, z, chunk, run_with, n_out=500, allow_indefinite=True)
        if not traj.ok:
            return Equilibrium(traj.final, False, t + float(traj.t[-1]), float("nan"),
                               float("nan"), f"trajectory stopped: {traj.message}")
        z = traj.final
        t += chunk
    jf = system.jac
    jc = system.conserved_jacobian
    scale = np.maximum(1.0, np.abs(target))

    def residual(x: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(system.rhs(x, p)).reshape(-1),
                               (np.asarray(cons(x, p)).reshape(-1) - target) / scale])

    def jacobian(x: np.ndarray) -> np.ndarray:
        return np.vstack([np.asarray(jf(x, p)), np.asarray(jc(x, p)) / scale[:, None]])

    sol = least_squares(residual, z, jac=jacobian, method="lm", xtol=1e-15, ftol=1e-15,
                        gtol=1e-15, max_nfev=200)
    zeq = sol.x
    res = float(np.linalg.norm(np.asarray(system.rhs(zeq, p)).reshape(-1)))
    inv_err = float(np.max(np.abs(np.asarray(cons(zeq, p)).reshape(-1) - target)))
    ok = bool(np.all(np.isfinite(zeq)) and res < polish_tol and inv_err < 1e-8 * scale.max()
              and np.linalg.norm(zeq - z) < 1e-2 * max(1.0, float(np.linalg.norm(z))))
    msg = "" if ok else (f"polishing did not converge (|f| = {res:.3g}, invariant error "
                         f"{inv_err:.3g})")
    return Equilibrium(zeq if ok else z, ok, t, res, inv_err, msg)


def expected_zeros(gradients: np.ndarray) -> np.ndarray:
    r"""Number of zero eigenvalues the conserved invariants force, per point.

    Parameters
    ----------
    gradients : (N, m, n) array
        :math:`\partial I_k/\partial z` of the ``m`` conserved invariants at ``N`` points.

    Returns
    -------
    (N,) int array
        The rank of each ``m x n`` block, with tolerance
        :math:`10^{-9}\max(1, \max|\partial I|)` per point.
    """
    grads = np.asarray(gradients, dtype=float)
    gtol = 1e-9 * np.maximum(1.0, np.abs(grads).max(axis=(1, 2), initial=0.0))
    return np.asarray(np.linalg.matrix_rank(grads, tol=gtol), dtype=int).reshape(-1)


def classify_spectrum(eigenvalues: np.ndarray, expected: np.ndarray, tol: float = 1e-8
                      ) -> tuple[np.ndarray, np.ndarray]:
    r"""The linear-stability rule (the one used by :func:`linearize` and by the maps).

    Parameters
    ----------
    eigenvalues : (N, n) complex array
        Spectra of the Jacobians at ``N`` equilibria.
    expected : (N,) int array
        Expected zero eigenvalues (:func:`expected_zeros`).
    tol : float
        Relative threshold: :math:`\tau = \mathrm{tol}\,\max(1, \max|\lambda|)` per point.

    Returns
    -------
    classes : (N,) array of str
        :data:`UNSTABLE` if some :math:`\mathrm{Re}\,\lambda > \tau`; :data:`STABLE` if the
        eigenvalues with :math:`|\mathrm{Re}\,\lambda| \le \tau` and those with
        :math:`|\lambda| \le \tau` are exactly the ``expected`` zeros; else :data:`MARGINAL`.
    threshold : (N,) array
        :math:`\tau` per point.
    """
    ev = np.atleast_2d(np.asarray(eigenvalues))
    expected = np.asarray(expected).reshape(-1)
    thr = tol * np.maximum(1.0, np.abs(ev).max(axis=1))
    unstable = np.any(ev.real > thr[:, None], axis=1)
    zero_re = np.sum(np.abs(ev.real) <= thr[:, None], axis=1)
    zero_abs = np.sum(np.abs(ev) <= thr[:, None], axis=1)
    stable = ~unstable & (zero_re == expected) & (zero_abs == expected)
    classes = np.where(unstable, UNSTABLE, np.where(stable, STABLE, MARGINAL)).astype("<U60")
    return classes, thr


def linear_classification(system: NumericModel, z: np.ndarray, p: np.ndarray | None = None,
                          *, tol: float = 1e-8) -> tuple[np.ndarray, np.ndarray]:
    """Classify many equilibria at once, with the rule of :func:`linearize`.

    Parameters
    ----------
    system : NumericModel
    z : (N, n) array
        Equilibria.
    p : (N, n_p) array, optional
        Parameter vectors (default: the system's, for every point).
    tol : float
        As in :func:`classify_spectrum`.

    Returns
    -------
    classes : (N,) array of str
        :data:`STABLE`, :data:`UNSTABLE` or :data:`MARGINAL`.
    max_real : (N,) array
        The largest real part among the eigenvalues that are not expected zeros (the
        spectral abscissa after removing the invariants' zeros, which are the eigenvalues
        of smallest modulus).
    """
    z = np.atleast_2d(np.asarray(z, dtype=float))
    N, n = z.shape
    if p is None:
        p = np.tile(system.parameter_vector, (N, 1))
    jac = np.asarray(system.jac.map(N)(z.T, p.T)).reshape(n, N, n).transpose(1, 0, 2)
    ev = np.linalg.eigvals(jac)
    k = len(system.conserved)
    grads = np.asarray(system.conserved_jacobian.map(N)(z.T, p.T)).reshape(k, N, n)
    expected = expected_zeros(grads.transpose(1, 0, 2))
    classes, _ = classify_spectrum(ev, expected, tol)
    order = np.argsort(np.abs(ev), axis=1)
    re_sorted = np.take_along_axis(ev.real, order, axis=1)
    mask = np.arange(n)[None, :] >= expected[:, None]
    max_real = np.where(mask, re_sorted, -np.inf).max(axis=1)
    return classes, max_real


def linearize(system: NumericModel, z_eq: Sequence[float] | np.ndarray, *, tol: float = 1e-8,
              require_equilibrium: bool = True, allow_indefinite: bool = False) -> Linearization:
    """Jacobian of the vector field at ``z_eq``, its eigenvalues and a classification.

    ``tol`` is relative to the largest eigenvalue modulus (at least 1). The number of
    expected zero eigenvalues is the rank of the gradients of the conserved invariants;
    the rule is :func:`classify_spectrum`. The gate of :mod:`rpgeom.dynamics.gate` applies
    (``allow_indefinite``): the stability of a flow whose entropy can decrease is not the
    metriplectic question.
    """
    admit_run(system, "linearize", allow_indefinite)
    z = system.check_state(z_eq)
    p = system.parameter_vector
    f = np.asarray(system.rhs(z, p)).reshape(-1)
    if require_equilibrium and np.linalg.norm(f) > 1e-6 * max(1.0, float(np.linalg.norm(z))):
        raise ValueError(f"z is not an equilibrium: |f(z)| = {np.linalg.norm(f):.3g}")
    m = np.asarray(system.jac(z, p))
    ev = np.linalg.eigvals(m)
    order = np.lexsort((ev.imag, ev.real))
    ev = ev[order]
    grads = np.asarray(system.conserved_jacobian(z, p))
    expected = int(expected_zeros(grads[None])[0])
    classes, thr = classify_spectrum(ev[None], np.array([expected]), tol)
    return Linearization(z, m, ev, str(classes[0]), expected, float(thr[0]))
