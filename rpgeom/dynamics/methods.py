r"""The one table of integration methods: each name means one algorithm everywhere.

``simulate`` (one trajectory) and ``simulate_batch`` (many, compiled) take a ``method``
from this table; a name means the same algorithm in both, and :func:`check_method`
says which names an entry point offers.

``cvodes`` (simulate)
    SUNDIALS CVODES, Adams–Moulton, adaptive to ``rtol``/``atol``.
``erk`` (simulate, batch)
    Adaptive Runge–Kutta 5(4) (CasADi's ``erk``), compiled C, adaptive to ``rtol``/``atol``.
``rk4`` (simulate, batch)
    Classical Runge–Kutta 4 with fixed steps of at most ``dt``.
``midpoint`` (simulate)
    Implicit midpoint rule with fixed step ``dt``, each step solved by Newton to
    ``newton_tol``.
``midpoint_unrolled`` (simulate, batch)
    Implicit midpoint rule with fixed step ``dt``, each step a fixed number
    ``newton_iterations`` of unrolled Newton iterations (no convergence test: bounded
    time, exportable to C).

Both midpoint methods conserve every quadratic invariant of the flow (for the heavy top
:math:`H` and :math:`|\Gamma|^2`) as far as their Newton solve has converged: ``midpoint``
to its tolerance, ``midpoint_unrolled`` to what ``newton_iterations`` iterations reach
(rounding level for moderate ``dt``; see :func:`rpgeom.dynamics.steps.midpoint_unrolled_step`).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Method", "METHODS", "SIMULATE_METHODS", "BATCH_METHODS", "check_method"]


@dataclass(frozen=True)
class Method:
    """One integration method: its name, what it computes, and where it is offered."""

    name: str
    meaning: str
    fixed_step: bool
    simulate: bool
    batch: bool


METHODS: dict[str, Method] = {m.name: m for m in (
    Method("cvodes", "SUNDIALS CVODES (Adams-Moulton), adaptive to rtol/atol",
           fixed_step=False, simulate=True, batch=False),
    Method("erk", "adaptive Runge-Kutta 5(4) (CasADi erk, compiled), adaptive to rtol/atol",
           fixed_step=False, simulate=True, batch=True),
    Method("rk4", "classical Runge-Kutta 4 with fixed steps of at most dt",
           fixed_step=True, simulate=True, batch=True),
    Method("midpoint", "implicit midpoint rule with step dt, Newton solved to newton_tol",
           fixed_step=True, simulate=True, batch=False),
    Method("midpoint_unrolled", "implicit midpoint rule with step dt, newton_iterations "
           "unrolled Newton iterations per step (bounded time, exportable to C)",
           fixed_step=True, simulate=True, batch=True),
)}
#: Names ``simulate`` accepts (its default first).
SIMULATE_METHODS = tuple(m.name for m in METHODS.values() if m.simulate)
#: Names ``simulate_batch`` accepts (its default first).
BATCH_METHODS = ("rk4", "erk", "midpoint_unrolled")


def check_method(name: str, where: str) -> Method:
    """The method called ``name`` if ``where`` (``"simulate"`` or ``"batch"``) offers it.

    Raises
    ------
    ValueError
        Naming the methods ``where`` offers, with their meaning.
    """
    offered = SIMULATE_METHODS if where == "simulate" else BATCH_METHODS
    if name in offered:
        return METHODS[name]
    listing = "; ".join(f"{m}: {METHODS[m].meaning}" for m in offered)
    extra = (f" ({name!r} is available in simulate only)"
             if name in METHODS and where == "batch" else "")
    raise ValueError(f"unknown method {name!r}{extra} (methods: {listing})")
