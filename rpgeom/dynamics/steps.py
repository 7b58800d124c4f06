r"""Fixed-step integrator steps as CasADi SX graphs.

A *step* maps ``(z, p, dt) -> z_next`` for the autonomous ODE
:math:`\dot z = f(z, p)`.  Each step is a plain :class:`casadi.Function` built
from SX expressions, so it has a fixed instruction count: it can be evaluated
from Python, differentiated, or exported to C (see :mod:`rpgeom.compile.codegen`) where
it runs in bounded time without dynamic memory.

This module depends only on :mod:`casadi`.
"""

from __future__ import annotations

import casadi as ca

__all__ = ["rk4_step", "midpoint_unrolled_step", "UNROLLED_ITERATIONS"]

#: Newton iterations per unrolled midpoint step by default (the solver
#: :class:`rpgeom.dynamics.solvers.UnrolledMidpoint`, the batches and the C export): rounding
#: level for moderate steps (see :func:`midpoint_unrolled_step`).
UNROLLED_ITERATIONS = 4


def _as_sx(fun: ca.Function, role: str) -> ca.Function:
    """Return ``fun`` as an SX function so that calls inline into an SX graph."""
    if not isinstance(fun, ca.Function):
        raise TypeError(f"{role} must be a casadi.Function, got {type(fun).__name__}")
    if fun.n_in() < 2:
        raise ValueError(f"{role} must take the inputs (z, p); it has {fun.n_in()} input(s)")
    if fun.is_a("SXFunction"):
        return fun
    try:
        return fun.expand()
    except RuntimeError as err:  # e.g. externals or solvers: no SX form exists
        raise TypeError(
            f"{role} ({fun.name()}) cannot be expanded to SX; steps need an SX-expandable function"
        ) from err


def _symbols(rhs: ca.Function) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Fresh symbols ``z``, ``p`` (shaped like the inputs of ``rhs``) and a scalar ``dt``."""
    sz, sp = rhs.sparsity_in(0), rhs.sparsity_in(1)
    if not (sz.is_dense() and sz.is_column()):
        raise ValueError(f"the state input of {rhs.name()} must be a dense column vector")
    z = ca.SX.sym("z", sz.size1())
    p = ca.SX.sym("p", sp.size1(), sp.size2())
    dt = ca.SX.sym("dt")
    return z, p, dt


def _step_function(name: str, z: ca.SX, p: ca.SX, dt: ca.SX, z_next: ca.SX) -> ca.Function:
    return ca.Function(name, [z, p, dt], [z_next], ["z", "p", "dt"], ["z_next"])


def rk4_step(rhs: ca.Function) -> ca.Function:
    r"""Classical fourth-order Runge–Kutta step as an SX function.

    Parameters
    ----------
    rhs : casadi.Function
        Vector field ``rhs(z, p) -> zdot`` of the autonomous ODE
        :math:`\dot z = f(z, p)`; only its first output is used.  An MX
        function is expanded to SX.

    Returns
    -------
    casadi.Function
        ``step_rk4(z, p, dt) -> z_next`` with

        .. math::

            k_1 = f(z),\quad k_2 = f(z + \tfrac{dt}{2} k_1),\quad
            k_3 = f(z + \tfrac{dt}{2} k_2),\quad k_4 = f(z + dt\, k_3),

            z_{next} = z + \tfrac{dt}{6}(k_1 + 2 k_2 + 2 k_3 + k_4).

        The local error is :math:`O(dt^5)`, the global error :math:`O(dt^4)`.
        The method conserves linear invariants exactly but quadratic
        invariants (energy, :math:`|\Gamma|^2`) only to :math:`O(dt^4)`.
    """
    f = _as_sx(rhs, "rhs")
    z, p, dt = _symbols(f)

    def field(x: ca.SX) -> ca.SX:
        return f(x, p)

    k1 = field(z)
    k2 = field(z + dt / 2 * k1)
    k3 = field(z + dt / 2 * k2)
    k4 = field(z + dt * k3)
    return _step_function("step_rk4", z, p, dt, z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4))


def midpoint_unrolled_step(
    rhs: ca.Function, jac: ca.Function, newton_iterations: int = UNROLLED_ITERATIONS
) -> ca.Function:
    r"""Implicit midpoint step solved by a fixed number of unrolled Newton iterations.

    This is the step of :class:`rpgeom.dynamics.solvers.UnrolledMidpoint`; the solver
    :class:`~rpgeom.dynamics.solvers.Midpoint` solves the same equation to a tolerance instead
    (:func:`rpgeom.dynamics.midpoint.midpoint_solver`).

    The implicit midpoint rule defines :math:`z_1` by

    .. math::

        G(z_1) := z_1 - z_0 - dt\, f\big(\tfrac{z_0 + z_1}{2}, p\big) = 0 .

    It is symplectic, symmetric and of order 2, and it conserves every
    quadratic (plus linear) first integral :math:`Q` of the ODE exactly: with
    :math:`m = (z_0+z_1)/2`, :math:`Q(z_1) - Q(z_0) = \nabla Q(m)\cdot(z_1-z_0)
    = dt\,\nabla Q(m)\cdot f(m) = 0`.  For the metriplectic heavy top this
    covers the energy :math:`H = \tfrac12 L^T I^{-1} L + \xi\Gamma_3` and the
    Casimir :math:`|\Gamma|^2`, dissipative term included.

    Newton's method starts from the explicit Euler guess
    :math:`z_1^{(0)} = z_0 + dt\, f(z_0)` and iterates

    .. math::

        z_1^{(k+1)} = z_1^{(k)} - \big(I - \tfrac{dt}{2} J(m^{(k)})\big)^{-1} G(z_1^{(k)}),

    with the linear system solved symbolically by :func:`casadi.solve`
    (QR without pivoting; :math:`I - \tfrac{dt}{2}J` is close to the identity
    for the step sizes this is meant for).  The iterations are *unrolled* in
    the SX graph: there is no convergence test, so the step has a fixed cost
    and runs in bounded time when exported to C.

    The conservation statements hold for the exact root of :math:`G`, hence
    only as far as Newton has converged.  The initial error is
    :math:`O(dt^2)` and each iteration roughly squares it (times
    :math:`O(dt)`), so for moderate ``dt`` (e.g. ``|dt J| < 0.1``) three or
    four iterations reach rounding level and quadratic invariants are then
    conserved to rounding (~1e-15 relative per step).  For large ``dt`` or
    stiff fields use more iterations and check the residual.

    Parameters
    ----------
    rhs : casadi.Function
        ``rhs(z, p) -> zdot``.
    jac : casadi.Function
        ``jac(z, p) -> dzdot/dz`` (``n x n``, dense or sparse).
    newton_iterations : int, optional
        Number of unrolled Newton iterations (>= 1).  Default 4.

    Returns
    -------
    casadi.Function
        ``step_midpoint_unrolled(z, p, dt) -> z_next``.
    """
    if int(newton_iterations) != newton_iterations or newton_iterations < 1:
        raise ValueError(f"newton_iterations must be a positive integer, got {newton_iterations!r}")
    f = _as_sx(rhs, "rhs")
    J = _as_sx(jac, "jac")
    z0, p, dt = _symbols(f)
    n = z0.size1()
    if J.size_out(0) != (n, n):
        raise ValueError(f"jac must return an {n}x{n} matrix, returns {J.size_out(0)}")
    eye = ca.SX.eye(n)

    z1 = z0 + dt * f(z0, p)
    for _ in range(int(newton_iterations)):
        m = (z0 + z1) / 2
        residual = z1 - z0 - dt * f(m, p)
        z1 = z1 - ca.solve(eye - dt / 2 * J(m, p), residual)
    return _step_function("step_midpoint_unrolled", z0, p, dt, z1)
