r"""The compiled single-trajectory function of :func:`rpgeom.batch.run.simulate_batch`.

Holds :class:`BatchFunction` and :func:`batch_function`, which builds it (or fetches it
from the in-process memo or the on-disk cache), for the batch solvers of
:mod:`rpgeom.dynamics.solvers` (by name; default fixed step
:data:`~rpgeom.dynamics.solvers.BATCH_DT`).

One trajectory over :math:`[0, t_f]` is built as a single CasADi graph

* ``"rk4"`` / ``"midpoint_unrolled"``: the fixed-step SX step of :mod:`rpgeom.dynamics.steps`
  with the step size baked in, folded ``m`` times per *check interval* (CasADi ``fold``),
  and the check intervals folded (or, with samples, ``mapaccum``-ed) ``K`` times. The
  parameters ride along in the accumulated state, so nothing is repeated per step;
* ``"erk"``: CasADi's adaptive Runge–Kutta 5(4) integrator
  (:func:`rpgeom.compile.compiled.erk_integrator`) over the ``K + 1`` check times,

followed, at each of the ``K`` check times :math:`t_k = k\,t_f/K`, by a *monitor* that
keeps the last good state, the sticky :class:`rpgeom.dynamics.status.StopCode` and the
maximal drift of every conserved invariant. The graph goes through the compile cache
(:func:`rpgeom.compile.cache.cached_function`: C source, key, compile once with the flag
policy of :mod:`rpgeom.compile.toolchain`, verify, load) and is mapped over the batch with
``Function.map(chunk, "thread", threads)``.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, final

import casadi as ca
import numpy as np

from rpgeom.compile.cache import cached_function
from rpgeom.compile.compiled import ADAPTIVE_ATOL, ADAPTIVE_RTOL, erk_integrator, erk_options
from rpgeom.compile.reciprocals import parametric_reciprocals
from rpgeom.compile.toolchain import DEFAULT_FLAGS, check_flags
from rpgeom.core.interrupts import held_interrupts
from rpgeom.dynamics.solvers import BATCH_DT, SOLVERS
from rpgeom.dynamics.status import StopCode
from rpgeom.dynamics.steps import UNROLLED_ITERATIONS, midpoint_unrolled_step, rk4_step

if TYPE_CHECKING:
    from rpgeom.dynamics.model import NumericModel

__all__ = ["BatchFunction", "batch_function"]

_UNROLL = 10  # RK4 steps per fold iteration (at most; a divisor of the steps per check)


@final
@dataclass(frozen=True, eq=False)
class BatchFunction:
    r"""A compiled single-trajectory function and its layout.

    ``function(z0, p) -> (z_good, t_good, code, drift, field_norm, entropy_drop[, samples])``
    with ``code`` a :class:`rpgeom.dynamics.status.StopCode` (``RUNNING`` if the trajectory
    completed, ``LEFT_DOMAIN``, ``DIVERGED``), ``entropy_drop`` the entropy's largest fall
    below its running maximum over the good check times relative to
    :math:`\max(1, \max|S|)`; ``samples`` is ``n x K``.
    """

    function: ca.Function
    n: int
    n_p: int
    conserved: tuple[str, ...]
    n_checks: int
    with_samples: bool
    t_final: float
    method: str
    dt: float | None
    compiled: bool
    cache_hit: bool
    library: Path | None
    build_s: float
    compile_s: float
    _maps: dict = field(default_factory=dict, repr=False)

    @property
    def t_checks(self) -> np.ndarray:
        return np.linspace(0.0, self.t_final, self.n_checks + 1)

    def mapped(self, chunk: int, threads: int) -> ca.Function:
        key = (int(chunk), int(threads))
        if key not in self._maps:
            if threads > 1 and chunk > 1:
                self._maps[key] = self.function.map(int(chunk), "thread", int(threads))
            else:
                self._maps[key] = self.function.map(int(chunk), "serial")
        return self._maps[key]

    def run(self, z0: np.ndarray, p: np.ndarray, chunk: int, threads: int) -> dict[str, np.ndarray]:
        """Evaluate rows ``z0`` (m, n), ``p`` (m, n_p) with m <= chunk (padded to ``chunk``)."""
        m = z0.shape[0]
        if m < chunk:  # pad with the last row so one mapped function serves every chunk
            z0 = np.vstack([z0, np.repeat(z0[-1:], chunk - m, axis=0)])
            p = np.vstack([p, np.repeat(p[-1:], chunk - m, axis=0)])
        with held_interrupts():  # CasADi calls back into Python here: see core.interrupts
            return self._outputs(self.mapped(chunk, threads).call([ca.DM(z0.T), ca.DM(p.T)]),
                                 m, chunk)

    def _outputs(self, out: list[ca.DM], m: int, chunk: int) -> dict[str, np.ndarray]:
        res = {
            "z": np.asarray(out[0]).T[:m],
            "t": np.asarray(out[1]).reshape(-1)[:m],
            "code": np.asarray(out[2]).reshape(-1)[:m],
            "drift": np.asarray(out[3]).reshape(len(self.conserved), chunk)[:, :m]
            if self.conserved else np.zeros((0, m)),
            "fnorm": np.asarray(out[4]).reshape(-1)[:m],
            "sdrop": np.asarray(out[5]).reshape(-1)[:m],
        }
        if self.with_samples:
            s = np.asarray(out[6])  # n x (K * chunk), trajectory j in columns j*K..j*K+K-1
            res["samples"] = s.reshape(self.n, chunk, self.n_checks).transpose(1, 2, 0)[:m]
        return res

    def run_unmapped(self, z0: np.ndarray, p: np.ndarray) -> dict[str, np.ndarray] | None:
        """One trajectory without the map (to isolate a failing one); None if it fails."""
        try:
            return self.run(z0[None, :], p[None, :], 1, 1)
        except RuntimeError:
            return None


def _conserved_indices(system: NumericModel) -> list[int]:
    names = system.invariant_names
    return [names.index(k) for k in system.conserved if k in names]


def _monitor(system: NumericModel, n_p: int, max_norm: float, dt_check: float,
             has_cmin: bool) -> ca.Function:
    """``monitor(acc, z1, cmin) -> acc`` at one check time (SX).

    ``acc = [zg (n), tg, code, I0 (k), drift (k), p (n_p), t, S_max, |S|_max, S_drop]``:
    the last good state and its time, the sticky status code, the initial conserved
    invariants, the drift so far, the parameters, the time of the previous check, and the
    entropy monitor (running maximum of S, of |S|, and the largest fall below the running
    maximum: :func:`rpgeom.dynamics.admissibility.monitor_entropy` at the check times).
    """
    n = system.dim
    idx = _conserved_indices(system)
    k = len(idx)
    base = n + 2 + 2 * k + n_p
    na = base + 4
    acc = ca.SX.sym("acc", na)
    z1 = ca.SX.sym("z1", n)
    cmin = ca.SX.sym("cmin")
    zg, tg, code = acc[:n], acc[n], acc[n + 1]
    i0 = acc[n + 2:n + 2 + k]
    drift = acc[n + 2 + k:n + 2 + 2 * k]
    p = acc[n + 2 + 2 * k:base]
    t = acc[base]
    s_max, s_abs, s_drop = acc[base + 1], acc[base + 2], acc[base + 3]
    t1 = t + dt_check
    # finite and bounded in one comparison: a NaN or infinite entry makes the sum of squares
    # NaN or inf, and the comparison false (a test x - x == 0 would not do: CasADi folds
    # x - x to 0 symbolically)
    bounded = ca.sumsqr(z1) <= max_norm ** 2
    if has_cmin:
        in_domain: ca.SX | int = cmin > 0
    else:
        cons = [f(z1, p) for f in system.constraint_functions]
        in_domain = 1
        for c in cons:
            in_domain = ca.logic_and(in_domain, c > 0)
    # The invariants obey the rule of single trajectories (sample_checks.check_invariants):
    # a NaN invariant at a finite state means the state left the set where it is defined
    # (left_domain), an infinite one that it diverged.
    inv = system.invariants(z1, p)
    inv_nan: ca.SX | int = 0
    inv_inf: ca.SX | int = 0
    for v in inv:  # one scalar output per invariant; v != v would be folded to 0 (see above)
        nan = ca.logic_not(v >= -ca.inf)
        inv_nan = ca.logic_or(inv_nan, nan)
        inv_inf = ca.logic_or(inv_inf, ca.logic_and(ca.logic_not(nan), ca.fabs(v) == ca.inf))
    # A violated constraint wins over divergence: leaving the domain of a log entropy
    # is what makes the field blow up there.
    running = int(StopCode.RUNNING)
    outside = ca.logic_or(ca.logic_not(in_domain), ca.logic_and(bounded, inv_nan))
    blown = ca.logic_or(ca.logic_not(bounded), inv_inf)
    new_code = ca.if_else(code != running, code,
                          ca.if_else(outside, int(StopCode.LEFT_DOMAIN),
                                     ca.if_else(blown, int(StopCode.DIVERGED),
                                                running, True), True), True)
    good = new_code == running
    zg1 = ca.vertcat(*[ca.if_else(good, z1[i], zg[i], True) for i in range(n)])
    tg1 = ca.if_else(good, t1, tg, True)
    if k:
        dr = [ca.if_else(good, ca.fmax(drift[j], ca.fabs(inv[i] - i0[j])), drift[j], True)
              for j, i in enumerate(idx)]
        drift1 = ca.vertcat(*dr)
    else:
        drift1 = ca.SX(0, 1)
    s1 = inv[system.invariant_names.index("S")]
    entropy = [ca.if_else(good, ca.fmax(s_max, s1), s_max, True),
               ca.if_else(good, ca.fmax(s_abs, ca.fabs(s1)), s_abs, True),
               ca.if_else(good, ca.fmax(s_drop, s_max - s1), s_drop, True)]
    out = ca.vertcat(zg1, tg1, new_code, i0, drift1, p, t1, *entropy)
    return ca.Function("batch_monitor", [acc, z1, cmin], [out])


def _cmin_expr(system: NumericModel, z: Any, p: Any) -> Any:
    cons = [f(z, p) for f in system.constraint_functions]
    if not cons:
        return None
    c = cons[0]
    for ci in cons[1:]:
        c = ca.fmin(c, ci)
    return c


def _fixed_step_block(system: NumericModel, method: str, h: float, m: int,
                      newton_iterations: int) -> tuple[ca.Function, ca.Function, int]:
    """``m`` fixed steps of size ``h`` folded into one function of ``x = [z; q; cmin]``.

    ``q`` are the purely parametric subexpressions of one step (p itself, 1/I^2, ...),
    computed once per trajectory by the returned ``batch_parametric(p)`` instead of once
    per step; they ride in the accumulator because ``fold`` maps every other input over
    the steps. ``cmin`` is the smallest constraint value seen after any step (present
    when the system has state constraints). Returns the block, ``batch_parametric`` and
    the length of ``x``.
    """
    n, n_p = system.dim, len(system.parameter_names)
    has_c = bool(system.state_constraints)
    step = rk4_step(system.rhs) if method == "rk4" else \
        midpoint_unrolled_step(system.rhs, system.jac, newton_iterations)
    zs, ps = ca.SX.sym("z", n), ca.SX.sym("p", n_p)
    # a few steps per fold iteration: fewer calls and accumulator copies
    u = max(d for d in range(1, (_UNROLL if method == "rk4" else 1) + 1) if m % d == 0)
    zn, cm = zs, None
    for _ in range(u):
        zn = step(zn, ps, h)
        if has_c:
            c = _cmin_expr(system, zn, ps)
            cm = c if cm is None else ca.fmin(cm, c)
    parts = [zn] + ([cm] if cm is not None else [])  # cm is set exactly when has_c
    fast, r, rv = parametric_reciprocals(
        ca.Function("s", [zs, ps], [ca.cse(ca.vertcat(*parts))]))
    expr, qsyms, qvals = ca.extract_parametric(ca.cse(fast), ca.vertcat(ps, r),
                                               {"extract_trivial": True})
    qvals = ca.substitute(qvals, [r], [rv])
    q = ca.vertcat(*qsyms) if qsyms else ca.SX(0, 1)
    qfun = ca.Function("batch_parametric", [ps], [ca.vertcat(*qvals) if qvals
                                                  else ca.SX(0, 1)])
    n_q = q.size1()
    x = ca.SX.sym("x", n + n_q + (1 if has_c else 0))
    sub = ca.substitute([expr], [ca.vertcat(zs, q)], [x[:n + n_q]])[0]
    nxt = [sub[:n], x[n:n + n_q]]
    if has_c:
        nxt.append(ca.fmin(x[n + n_q], sub[n]))
    one = ca.Function("batch_step", [x], [ca.vertcat(*nxt)])
    return one.fold(m // u), qfun, x.size1()


def _fixed_step_run(system: NumericModel, method: str, dt: float, dt_check: float,
                    n_checks: int, with_samples: bool, max_norm: float,
                    newton_iterations: int, z0: ca.MX, p: ca.MX, acc0: ca.MX
                    ) -> tuple[Any, Any, float]:
    """The final monitor accumulator, the samples (or None) and the effective step."""
    n = system.dim
    has_c = bool(system.state_constraints)
    m = max(1, math.ceil(dt_check / dt - 1e-9))
    h = dt_check / m
    block, qfun, nx = _fixed_step_block(system, method, h, m, newton_iterations)
    mon = _monitor(system, len(system.parameter_names), max_norm, dt_check, has_c)
    big = ca.MX.sym("big", nx + mon.size1_in(0))
    x1 = block(big[:nx])
    cmin = x1[nx - 1] if has_c else ca.MX(1)
    body = ca.Function("batch_interval", [big], [ca.vertcat(x1, mon(big[nx:], x1[:n], cmin))])
    xc0 = ca.vertcat(z0, qfun(p), *([_cmin_expr(system, z0, p)] if has_c else []))
    start = ca.vertcat(xc0, acc0)
    if with_samples:
        allacc = body.mapaccum("batch_samples", n_checks)(start)
        return allacc[nx:, n_checks - 1], allacc[:n, :], h
    return body.fold(n_checks)(start)[nx:], None, h


def _erk_run(system: NumericModel, dt_check: float, n_checks: int, with_samples: bool,
             max_norm: float, rtol: float, atol: float, max_num_steps: int, z0: ca.MX,
             p: ca.MX, acc0: ca.MX) -> tuple[Any, Any]:
    """The final monitor accumulator and the samples (or None) of the adaptive method."""
    n = system.dim
    grid = [dt_check * (j + 1) for j in range(n_checks)]
    opts = erk_options("erk", rtol, atol, None, max_num_steps)
    zk = erk_integrator("batch_erk", system.rhs, 0.0, grid, opts)(x0=z0, p=p)["xf"]  # n x K
    mon = _monitor(system, len(system.parameter_names), max_norm, dt_check, False)
    acc = ca.MX.sym("acc", mon.size1_in(0))
    zc = ca.MX.sym("zc", n)
    body = ca.Function("batch_check", [acc, zc], [mon(acc, zc, 1)])
    if with_samples:
        return body.mapaccum("batch_samples", n_checks)(acc0, zk)[:, n_checks - 1], zk
    return body.fold(n_checks)(acc0, zk), None


def _graph(system: NumericModel, t_final: float, method: str, dt: float | None,
           n_checks: int, with_samples: bool, max_norm: float, rtol: float, atol: float,
           newton_iterations: int, max_num_steps: int) -> tuple[ca.Function, float | None]:
    """The single-trajectory function ``rpgeom_batch`` (uncompiled) and the effective step."""
    n, n_p = system.dim, len(system.parameter_names)
    idx = _conserved_indices(system)
    k = len(idx)
    dt_check = t_final / n_checks
    z0 = ca.MX.sym("z0", n)
    p = ca.MX.sym("p", n_p)
    inv0 = system.invariants(z0, p)
    i0 = ca.vertcat(*[inv0[i] for i in idx]) if k else ca.MX(0, 1)
    s0 = inv0[system.invariant_names.index("S")]
    acc0 = ca.vertcat(z0, 0, int(StopCode.RUNNING), i0, ca.MX.zeros(k), p, 0, s0,
                      ca.fabs(s0), 0)
    eff_dt: float | None = None
    if method == "erk":
        accf, samples = _erk_run(system, dt_check, n_checks, with_samples, max_norm, rtol,
                                 atol, max_num_steps, z0, p, acc0)
    else:
        assert dt is not None  # batch_function defaults it for the fixed-step methods
        accf, samples, eff_dt = _fixed_step_run(system, method, dt, dt_check, n_checks,
                                                with_samples, max_norm, newton_iterations,
                                                z0, p, acc0)
    zg, tg, code = accf[:n], accf[n], accf[n + 1]
    drift = accf[n + 2 + k:n + 2 + 2 * k] if k else ca.MX(0, 1)
    fnorm = ca.norm_2(system.rhs(zg, p))
    base = n + 2 + 2 * k + n_p
    # the entropy's largest fall below its running maximum, relative to max(1, max |S|)
    drop = accf[base + 3] / ca.fmax(1, accf[base + 2])
    outs = [zg, tg, code, drift, fnorm, drop]
    names = ["z", "t", "code", "drift", "field_norm", "entropy_drop"]
    if samples is not None:  # exactly when with_samples
        outs.append(samples)
        names.append("samples")
    fun = ca.Function("rpgeom_batch", [z0, p], outs, ["z0", "p"], names)
    return fun, eff_dt


_MEMO: dict[tuple, BatchFunction] = {}


def batch_function(system: NumericModel, t_final: float, *, method: str = "rk4",
                   dt: float | None = None, n_checks: int = 20, with_samples: bool = False,
                   max_norm: float = 1e8, rtol: float = ADAPTIVE_RTOL, atol: float = ADAPTIVE_ATOL,
                   newton_iterations: int = UNROLLED_ITERATIONS, max_num_steps: int = 100_000,
                   compile: bool = True, cache_dir: str | os.PathLike | None = None,
                   compiler: str | None = None, flags: Sequence[str] = DEFAULT_FLAGS
                   ) -> BatchFunction:
    """Build (or fetch from the in-process memo / on-disk cache) the trajectory function.

    See :func:`~rpgeom.batch.run.simulate_batch` for the parameters. The compiled library is
    keyed by the SHA-256 of its C source and the flags; identical requests in one process
    reuse the loaded function.
    """
    solver = SOLVERS.get(method)
    if solver is None or not solver.batch:
        raise ValueError(f"unknown batch method {method!r} (batch solvers: "
                         f"{', '.join(n for n, c in SOLVERS.items() if c.batch)})")
    flags = check_flags(flags)
    if method != "erk":
        dt = BATCH_DT if dt is None else float(dt)
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number, got {dt!r}")
    if int(n_checks) < 1:
        raise ValueError(f"n_checks must be >= 1, got {n_checks}")
    memo_key = (system.source_hash, tuple(system.state_names), float(t_final), method,
                dt if method != "erk" else None, int(n_checks), bool(with_samples),
                float(max_norm), float(rtol) if method == "erk" else None,
                float(atol) if method == "erk" else None,
                int(newton_iterations) if method == "midpoint_unrolled" else None,
                int(max_num_steps) if method == "erk" else None, bool(compile),
                str(cache_dir), compiler, tuple(flags),
                tuple(c.description for c in system.state_constraints))
    if memo_key in _MEMO:
        return _MEMO[memo_key]
    t0 = time.perf_counter()
    fun, eff_dt = _graph(system, float(t_final), method, dt, int(n_checks), bool(with_samples),
                         float(max_norm), rtol, atol, int(newton_iterations), int(max_num_steps))
    common: dict[str, Any] = dict(
        n=system.dim, n_p=len(system.parameter_names),
        conserved=tuple(system.invariant_names[i] for i in _conserved_indices(system)),
        n_checks=int(n_checks), with_samples=bool(with_samples),
        t_final=float(t_final), method=method, dt=eff_dt)
    build_s = time.perf_counter() - t0
    cached = cached_function(fun, cache_dir=cache_dir, compiler=compiler, flags=flags) \
        if compile else None
    if cached is None:
        if compile:
            warnings.warn(f"no C compiler ({compiler or 'gcc/cc'}) on PATH: the batch runs "
                          "uncompiled (same results, much slower)", RuntimeWarning, stacklevel=3)
        bf = BatchFunction(fun, **common, compiled=False, cache_hit=False, library=None,
                           build_s=build_s, compile_s=0.0)
    else:
        bf = BatchFunction(cached.function, **common, compiled=True,
                           cache_hit=cached.cache_hit, library=cached.library,
                           build_s=build_s, compile_s=cached.compile_s)
    _MEMO[memo_key] = bf
    return bf
