r"""The implicit midpoint rule over a whole output grid: compiled, and the Newton reference.

:func:`compiled_midpoint` is the method ``"midpoint"`` of :func:`rpgeom.dynamics.integrate.simulate`
as one compiled call for the whole fixed grid: every step
:math:`z_1 = z_0 + d`, :math:`d = h f(z_0 + d/2)`, starts from the second-order
predictor :math:`2 h f(z_0) - d_-` (:math:`d_-` the previous step's increment), keeps it
if its residual is within :data:`NEWTON_TARGET` of the tolerance, and otherwise is
solved by Newton's method with the Jacobian of the first iterate (simplified Newton, at
most :data:`NEWTON_ITERATIONS` iterations, a further one only while the residual exceeds
:data:`NEWTON_TARGET` of the tolerance); it reports its scaled residual
:math:`|d - h f(z_0 + d/2)|_\infty / (1 + |z_0|_\infty)`.  A run is accepted only if
every residual is within ``newton_tol``; otherwise (or without a C compiler)
:func:`run_midpoint` repeats it with :func:`midpoint_solver`, CasADi's Newton
rootfinder iterated to the tolerance, one output interval per call.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from rpgeom.compile.cache import cached_function
from rpgeom.compile.compiled import BufferedCall
from rpgeom.compile.toolchain import CompilationError
from rpgeom.dynamics.sample_checks import check_rows, classify_stop, first_line
from rpgeom.dynamics.status import COMPLETED

if TYPE_CHECKING:
    from rpgeom.dynamics.model import NumericModel

__all__ = ["NEWTON_ITERATIONS", "NEWTON_TARGET", "compiled_midpoint", "midpoint_solver",
           "run_midpoint"]

#: Simplified-Newton iterations per compiled step (at most), tried in this order until
#: every residual of the run is within the tolerance (each contracts the error by about
#: :math:`h\|J\|`).
NEWTON_ITERATIONS = (2, 4)

#: A compiled step iterates again while its residual exceeds this fraction of
#: ``newton_tol`` (and it has iterations left); the run is accepted if every residual is
#: within ``newton_tol``.  A tenth keeps the drift of H and the Casimirs of the figure-1 run
#: at 1e-14 (at the full tolerance it grows to 1e-13).
NEWTON_TARGET = 0.1


#: :func:`compiled_midpoint`'s memo: key (naming its functions by ``id``) -> (the functions,
#: kept alive so the ids are not reused meanwhile; the call).
_COMPILED: dict[tuple[Any, ...], tuple[tuple[ca.Function, ...], BufferedCall]] = {}


def _lu(a: ca.SX) -> tuple[list[list[Any]], list[Any]]:
    """LU factors of the square SX matrix ``a`` without pivoting: the multipliers below
    the diagonal and ``U`` above it in one table, and the reciprocals of the pivots.

    A reciprocal is ``0.5 * (2 / pivot)`` (the same number): CasADi rewrites a product by
    ``1 / pivot`` into a division, ~10x a product's cost, for each of the 21 uses."""
    n = a.size1()
    t = [[a[i, j] for j in range(n)] for i in range(n)]
    inv = []
    for k in range(n):
        inv.append(0.5 * (2 / t[k][k]))
        for i in range(k + 1, n):
            t[i][k] = t[i][k] * inv[k]
            for j in range(k + 1, n):
                t[i][j] = t[i][j] - t[i][k] * t[k][j]
    return t, inv


def _lu_solve(t: list[list[Any]], inv: list[Any], b: ca.SX) -> ca.SX:
    n = len(inv)
    y = [b[i] for i in range(n)]
    for i in range(n):
        for j in range(i):
            y[i] = y[i] - t[i][j] * y[j]
    for i in reversed(range(n)):
        for j in range(i + 1, n):
            y[i] = y[i] - t[i][j] * y[j]
        y[i] = y[i] * inv[i]
    return ca.vertcat(*y)


def _newton_pieces(system: NumericModel
                   ) -> tuple[ca.Function, ca.Function, ca.Function]:
    r"""``guess(x, p, h, tol) -> (x1, res, r, r > tol)``, ``first(x, p, h, x1, res) -> (x1, r,
    lu)`` and ``more(x, p, h, x1, lu, r) -> (x1, r)``, on states :math:`x = (z_0, d_-)` (the
    previous step's increment beside the state) and :math:`x_1 = (z_0 + d, d)`.

    ``guess``: the predictor :math:`d_0 = 2 h f(z_0) - d_-` (second order: both terms
    expand as :math:`h f + 	frac{h^2}{2} f' f`; the first step of a grid has
    :math:`d_- = h f(z_0)`, the explicit guess), its residual
    :math:`d_0 - h f(z_0 + d_0/2)`, the scaled residual
    :math:`r = |d - h f(z_0 + d/2)|_\infty / (1 + |z_0|_\infty)` and whether it exceeds
    ``tol``.  ``first``: the LU factors of the Newton matrix
    :math:`I - \tfrac h2 J(z_0 + d/2)` (``lu``: the table of :func:`_lu` row by row, then
    the pivots' reciprocals), one Newton iteration from ``d`` (``res`` its residual) and
    the scaled residual of its result.  ``more``: one further simplified-Newton iteration
    with the same factors, and its residual.  (Halving is a product by 0.5: exact, like
    the division, and cheaper.)
    """
    n = system.dim
    z0, p = ca.SX.sym("z", n), ca.SX.sym("p", len(system.parameter_names))
    h, tol = ca.SX.sym("h"), ca.SX.sym("tol")
    dm, x1 = ca.SX.sym("dprev", n), ca.SX.sym("x1", 2 * n)
    x, d = ca.vertcat(z0, dm), x1[n:]

    def residual(d: ca.SX) -> ca.SX:
        return d - h * system.rhs(z0 + 0.5 * d, p)

    def scaled(r: ca.SX) -> ca.SX:
        return ca.norm_inf(r) / (1 + ca.norm_inf(z0))

    def state(d: ca.SX) -> ca.SX:
        return ca.vertcat(z0 + d, d)

    d0 = 2 * h * system.rhs(z0, p) - dm
    r0 = residual(d0)
    guess = ca.Function("midpoint_guess", [x, p, h, tol],
                        [state(d0), r0, scaled(r0), scaled(r0) > tol], {"cse": True})
    res = ca.SX.sym("res", n)
    t, inv = _lu(ca.SX.eye(n) - (0.5 * h) * system.jac(z0 + 0.5 * d, p))
    d1 = d - _lu_solve(t, inv, res)
    lu = ca.vertcat(*(t[i][j] for i in range(n) for j in range(n)), *inv)
    first = ca.Function("midpoint_first", [x, p, h, x1, res],
                        [state(d1), scaled(residual(d1)), lu], {"cse": True})
    lus, r_in = ca.SX.sym("lu", n * n + n), ca.SX.sym("r")
    tt = [[lus[i * n + j] for j in range(n)] for i in range(n)]
    d2 = d - _lu_solve(tt, [lus[n * n + k] for k in range(n)], residual(d))
    more = ca.Function("midpoint_more", [x, p, h, x1, lus, r_in],
                       [state(d2), scaled(residual(d2))], {"cse": True})
    return guess, first, more


def _step(system: NumericModel, iterations: int) -> ca.Function:
    """``step(x, p, h, tol) -> (x1, residual)``: one midpoint step on the states of
    :func:`_newton_pieces`, simplified Newton.

    The predictor is kept if its residual is within ``tol`` (no Jacobian, no factors:
    most steps near an equilibrium); otherwise the Newton matrix is factored once (LU
    without pivoting: it is close to the identity for the steps this is meant for; a
    step where it is not fails the residual test and the run is repeated with more
    iterations, then with the rootfinder).  After the first iteration, each further one
    (up to ``iterations``) runs only while the residual exceeds ``tol`` (a conditional
    call: a converged step does not pay for it).
    """
    guess, first, more = _newton_pieces(system)
    n = system.dim
    x, x1 = ca.MX.sym("x", 2 * n), ca.MX.sym("x1", 2 * n)
    p, h, tol = ca.MX.sym("p", len(system.parameters)), ca.MX.sym("h"), ca.MX.sym("tol")
    lus, r_in, res = ca.MX.sym("lu", n * n + n), ca.MX.sym("r"), ca.MX.sym("res", n)
    keep = ca.Function("midpoint_keep", [x, p, h, x1, lus, r_in], [x1, r_in])
    again = ca.Function.conditional("midpoint_again", [keep], more)
    y, r, lu = first.call([x, p, h, x1, res])
    for _ in range(iterations - 1):
        y, r = again.call([r > tol, x, p, h, y, lu, r])
    newton = ca.Function("midpoint_newton", [x, p, h, tol, x1, res, r_in], [y, r])
    kept = ca.Function("midpoint_kept", [x, p, h, tol, x1, res, r_in], [x1, r_in])
    solve = ca.Function.conditional("midpoint_solve", [kept], newton)
    y0, r0, s0, again0 = guess.call([x, p, h, tol])
    return ca.Function("midpoint_step", [x, p, h, tol],
                       solve.call([again0, x, p, h, tol, y0, r0, s0]))


def _interval(system: NumericModel, sub: int, iterations: int) -> ca.Function:
    """``(x, p, h, tol) -> (x_sub, r)``: ``sub`` steps on the states of :func:`_newton_pieces`
    and their largest residual (a loop of step calls: unrolling the steps into one graph
    measured slower)."""
    block = _step(system, iterations).mapaccum("block", sub, [0], [0])
    x, p = ca.MX.sym("x", 2 * system.dim), ca.MX.sym("p", len(system.parameters))
    h, tol = ca.MX.sym("h"), ca.MX.sym("tol")
    xs, rs = block(x, ca.repmat(p, 1, sub), ca.repmat(h, 1, sub), ca.repmat(tol, 1, sub))
    return ca.Function("interval", [x, p, h, tol], [xs[:, -1], ca.mmax(rs)])


def _grid_function(system: NumericModel, sub: int, n: int, iterations: int
                   ) -> ca.Function:
    """``(z0, p, h, tol) -> (Z, R, H, S, ...)``: ``n`` output intervals of ``sub`` steps each;
    column ``k`` of ``Z`` is the state after interval ``k``, ``R[k]`` its largest step
    residual, then each invariant at ``z0`` and every column of ``Z`` (one graph).  The
    steps carry their increment (the predictor's data); the first has ``h f(z0)``."""
    z, p, h = ca.MX.sym("z", system.dim), ca.MX.sym("p", len(system.parameters)), ca.MX.sym("h")
    tol = ca.MX.sym("tol")
    grid = _interval(system, sub, iterations).mapaccum("grid", n, [0], [0])
    xx, rr = grid(ca.vertcat(z, h * system.rhs(z, p)), ca.repmat(p, 1, n), ca.repmat(h, 1, n),
                  ca.repmat(tol, 1, n))
    zz = xx[:system.dim, :]
    inv = system.invariants.map("invariants_map", "serial", n + 1, [1], []).call(
        [ca.horzcat(z, zz), p])
    return ca.Function("rpgeom_midpoint", [z, p, h, tol], [zz, rr, *inv],
                       ["z", "p", "dt", "tol"],
                       ["z_out", "res", *(f"inv_{k}" for k in range(len(inv)))])


def compiled_midpoint(system: NumericModel, sub: int, n: int, iterations: int
                      ) -> BufferedCall | None:
    """The compiled :func:`_grid_function` of ``system`` as a :class:`BufferedCall` of
    ``(z, p, dt, tol) -> (z_out, res, invariants...)`` (``tol``: a step keeps its predictor,
    or stops iterating, once its residual is within it), memoised in process; None without
    a C compiler."""
    owners = (system.rhs, system.jac, system.invariants)
    key = (*map(id, owners), iterations, sub, n)
    hit = _COMPILED.get(key)
    if hit is not None and all(a is b for a, b in zip(hit[0], owners, strict=True)):
        return hit[1]
    try:
        cached = cached_function(_grid_function(system, sub, n, iterations))
    except CompilationError:
        cached = None
    if cached is None:
        return None  # not memoised: a compiler may be found later
    f = cached.function
    call = BufferedCall(f, ["z", "p", "dt", "tol"], [f.name_out(k) for k in range(f.n_out())])
    if len(_COMPILED) >= 256:
        _COMPILED.clear()
    _COMPILED[key] = (owners, call)
    return call


def midpoint_solver(system: NumericModel, newton_tol: float = 1e-15) -> ca.Function:
    """``step(z0, p, h) -> z1`` of the implicit midpoint rule via CasADi's Newton rootfinder.

    The Newton iteration solves for the increment :math:`d = z_1 - z_0` until
    :math:`|d - h f(z_0 + d/2)|_\\infty \\le` ``newton_tol`` :math:`(1 + |z_0|_\\infty)`.
    """
    # Unknown: the increment d = z1 - z0. It is small, so the Newton residual is
    # measured (and rounded) on the scale of one step, not of the state.
    d = ca.SX.sym("d", system.dim)
    z0 = ca.SX.sym("z0", system.dim)
    p = ca.SX.sym("p", len(system.parameters))
    h = ca.SX.sym("h")
    # scaled by 1 + |z0|: the tolerance is relative, reachable in floating point for any state
    res = (d - h * system.rhs(z0 + d / 2, p)) / (1 + ca.norm_inf(z0))
    g = ca.Function("g", [d, ca.vertcat(z0, p, h)], [res])
    rf = ca.rootfinder("midpoint_newton", "newton", g,
                       {"abstol": newton_tol, "abstolStep": 1e-17, "max_iter": 50,
                        "error_on_fail": True})
    guess = h * system.rhs(z0, p)
    return ca.Function("midpoint", [z0, p, h], [z0 + rf(guess, ca.vertcat(z0, p, h))],
                       ["z", "p", "dt"], ["z_next"])


def run_midpoint(system: NumericModel, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                  h: float, step: ca.Function, stats: dict[str, Any], max_norm: float
                  ) -> tuple[list[float], list[np.ndarray], str, str, dict[str, Any]]:
    """A fixed-step midpoint run: ``step(z, p, dt) -> z_next`` (either midpoint method)."""
    out_dt = grid[1] - grid[0]
    sub = max(1, int(round(out_dt / h)))
    h_eff = out_dt / sub
    # one output interval = `sub` midpoint steps, unrolled by mapaccum inside CasADi
    block = step.mapaccum("block", sub, [0], [0])
    ts, zs = [float(grid[0])], [z0.copy()]
    stats.update({"dt": h_eff, "n_steps": 0})
    z = z0
    n = len(grid) - 1
    chunk = 50
    k = 0
    while k < n:
        m = min(chunk, n - k)
        rows = []
        try:
            for _ in range(m):
                traj = np.asarray(block(z, ca.repmat(p, 1, sub), ca.repmat(h_eff, 1, sub)))
                z = traj[:, -1]
                rows.append(z.copy())
                if not np.all(np.isfinite(z)):
                    break
        except RuntimeError as err:
            seg_t = grid[k + 1:k + 1 + len(rows)]
            bad, status, msg = check_rows(system, seg_t, np.array(rows).reshape(-1, system.dim),
                                           p, max_norm)
            ts.extend(float(t) for t in seg_t[:bad])
            zs.extend(rows[:bad])
            if status != COMPLETED:
                return ts, zs, status, msg, stats
            # single steps from the last sample to the failing step
            zl, tl = zs[-1], ts[-1]
            for _ in range(sub):
                try:
                    zn = np.asarray(step(zl, p, h_eff)).reshape(-1)
                except RuntimeError:
                    break
                if not np.all(np.isfinite(zn)):
                    break
                zl, tl = zn, tl + h_eff
            if tl > ts[-1]:
                ts.append(tl)
                zs.append(zl)
            status, msg = classify_stop(system, z0, zs[-1], p, ts[-1],
                                         f"{stats['method']} Newton solve: "
                                         + first_line(err, "failed"),
                                         h_eff)
            return ts, zs, status, msg, stats
        seg_t = grid[k + 1:k + 1 + len(rows)]
        arr = np.array(rows).reshape(-1, system.dim)
        bad, status, msg = check_rows(system, seg_t, arr, p, max_norm)
        ts.extend(float(t) for t in seg_t[:bad])
        zs.extend(arr[:bad])
        stats["n_steps"] += bad * sub
        if status != COMPLETED:
            return ts, zs, status, msg, stats
        k += m
    return ts, zs, COMPLETED, "", stats
