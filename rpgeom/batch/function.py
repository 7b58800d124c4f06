r"""The compiled single-trajectory function of :func:`rpgeom.batch.run.simulate_batch`.

Holds :class:`BatchFunction` and :func:`batch_function`, which builds it (or fetches it
from the in-process memo or the on-disk cache), with the method names :data:`METHODS`
and the default fixed step :data:`DEFAULT_DT`.

One trajectory over :math:`[0, t_f]` is built as a single CasADi graph

* ``"rk4"`` / ``"midpoint"``: the fixed-step SX step of :mod:`rpgeom.dynamics.steps` with the
  step size baked in, folded ``m`` times per *check interval* (CasADi ``fold``), and
  the check intervals folded (or, with samples, ``mapaccum``-ed) ``K`` times. The
  parameters ride along in the accumulated state, so nothing is repeated per step;
* ``"erk"``: CasADi's adaptive Runge–Kutta 5(4) integrator (``erk`` plugin) over the
  ``K + 1`` check times,

followed, at each of the ``K`` check times :math:`t_k = k\,t_f/K`, by a *monitor* that
keeps the last good state and the maximal drift of every conserved invariant. The
graph is generated as C, compiled once with ``gcc -O3 -fno-semantic-interposition``
(never ``-ffast-math``: the finiteness test is ``x - x == 0``) into the cache directory
of :mod:`rpgeom.compile.compiled` under the SHA-256 of its source and flags, loaded with
:func:`casadi.external` and mapped over the batch with
``Function.map(chunk, "thread", threads)``.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, final

import casadi as ca
import numpy as np

from rpgeom.compile.compiled import DEFAULT_FLAGS, cache_directory, compile_library

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["BatchFunction", "batch_function", "METHODS", "DEFAULT_DT"]

METHODS = ("rk4", "erk", "midpoint")
#: Default fixed step of "rk4" and "midpoint" (see benchmarks/bench_batch.py for the
#: accuracy of RK4 on the heavy top at this and other steps).
DEFAULT_DT = 0.01
_UNSAFE_FLAGS = ("-ffast-math", "-Ofast", "-funsafe-math-optimizations", "-ffinite-math-only",
                 "-fassociative-math", "-freciprocal-math")
_UNROLL = 10  # RK4 steps per fold iteration (at most; a divisor of the steps per check)


@final
@dataclass(frozen=True, eq=False)
class BatchFunction:
    """A compiled single-trajectory function and its layout.

    ``function(z0, p) -> (z_good, t_good, code, drift, field_norm[, samples])`` with
    ``code`` 0 (ok), 1 (left the domain), 2 (diverged); ``samples`` is ``n x K``.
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
        out = self.mapped(chunk, threads).call([ca.DM(z0.T), ca.DM(p.T)])
        res = {
            "z": np.asarray(out[0]).T[:m],
            "t": np.asarray(out[1]).reshape(-1)[:m],
            "code": np.asarray(out[2]).reshape(-1)[:m],
            "drift": np.asarray(out[3]).reshape(len(self.conserved), chunk)[:, :m]
            if self.conserved else np.zeros((0, m)),
            "fnorm": np.asarray(out[4]).reshape(-1)[:m],
        }
        if self.with_samples:
            s = np.asarray(out[5])  # n x (K * chunk), trajectory j in columns j*K..j*K+K-1
            res["samples"] = s.reshape(self.n, chunk, self.n_checks).transpose(1, 2, 0)[:m]
        return res

    def run_unmapped(self, z0: np.ndarray, p: np.ndarray) -> dict[str, np.ndarray] | None:
        """One trajectory without the map (to isolate a failing one); None if it fails."""
        try:
            return self.run(z0[None, :], p[None, :], 1, 1)
        except RuntimeError:
            return None


def _conserved_indices(system: MetriplecticSystem) -> list[int]:
    names = system.invariant_names
    return [names.index(k) for k in system.conserved if k in names]


def _monitor(system: MetriplecticSystem, n_p: int, max_norm: float, dt_check: float,
             has_cmin: bool) -> ca.Function:
    """``monitor(acc, z1, cmin) -> acc`` at one check time (SX).

    ``acc = [zg (n), tg, code, I0 (k), drift (k), p (n_p), t]``: the last good state
    and its time, the sticky status code, the initial conserved invariants, the drift
    so far, the parameters and the time of the previous check.
    """
    n = system.dim
    idx = _conserved_indices(system)
    k = len(idx)
    na = n + 2 + 2 * k + n_p + 1
    acc = ca.SX.sym("acc", na)
    z1 = ca.SX.sym("z1", n)
    cmin = ca.SX.sym("cmin")
    zg, tg, code = acc[:n], acc[n], acc[n + 1]
    i0 = acc[n + 2:n + 2 + k]
    drift = acc[n + 2 + k:n + 2 + 2 * k]
    p = acc[n + 2 + 2 * k:n + 2 + 2 * k + n_p]
    t = acc[na - 1]
    t1 = t + dt_check
    finite: ca.SX | int = 1
    for i in range(n):
        finite = ca.logic_and(finite, z1[i] - z1[i] == 0)
    bounded = ca.logic_and(finite, ca.sumsqr(z1) <= max_norm ** 2)
    if has_cmin:
        in_domain: ca.SX | int = cmin > 0
    else:
        cons = [f(z1, p) for f in system.constraint_functions]
        in_domain = 1
        for c in cons:
            in_domain = ca.logic_and(in_domain, c > 0)
    # A violated constraint wins over divergence: leaving the domain of a log entropy
    # is what makes the field blow up there.
    new_code = ca.if_else(code != 0, code,
                          ca.if_else(ca.logic_not(in_domain), 1,
                                     ca.if_else(ca.logic_not(bounded), 2, 0), True), True)
    good = new_code == 0
    zg1 = ca.vertcat(*[ca.if_else(good, z1[i], zg[i], True) for i in range(n)])
    tg1 = ca.if_else(good, t1, tg, True)
    if k:
        inv = system.invariants(z1, p)
        dr = [ca.if_else(good, ca.fmax(drift[j], ca.fabs(inv[i] - i0[j])), drift[j], True)
              for j, i in enumerate(idx)]
        drift1 = ca.vertcat(*dr)
    else:
        drift1 = ca.SX(0, 1)
    out = ca.vertcat(zg1, tg1, new_code, i0, drift1, p, t1)
    return ca.Function("batch_monitor", [acc, z1, cmin], [out])


def _cmin_expr(system: MetriplecticSystem, z: Any, p: Any) -> Any:
    cons = [f(z, p) for f in system.constraint_functions]
    if not cons:
        return None
    c = cons[0]
    for ci in cons[1:]:
        c = ca.fmin(c, ci)
    return c


def _parametric_reciprocals(fun: ca.Function) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Rewrite the SX function ``fun(z, p)`` so that no division by a purely parametric
    quantity is left: ``a / b(p)`` becomes ``a * r`` with a new symbol ``r = 1 / b(p)``.

    Returns ``(expr, r, r_values)``: the output in ``fun.sx_in()`` and the symbols
    ``r``, and ``r`` as expressions of ``p``. Substituting ``r_values`` back gives the
    original function (up to an ulp per rewritten division). CasADi folds ``a * (1/b)``
    back to ``a / b`` when built directly, hence the symbols. Divisions are the
    slowest operations of a step; with the reciprocals extracted (computed once per
    trajectory) the per-step code only multiplies. This is ``-freciprocal-math``
    done explicitly and only for parameters.
    """
    zs, ps = fun.sx_in()
    inputs = [ca.vertsplit(zs), ca.vertsplit(ps)]
    work: dict[int, tuple[Any, bool]] = {}
    out: list[Any] = [None] * fun.nnz_out(0)
    recips: dict[int, tuple[Any, Any]] = {}
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        i, o = fun.instruction_input(k), fun.instruction_output(k)
        if op == ca.OP_INPUT:
            work[o[0]] = (inputs[i[0]][i[1]], i[0] == 1)
        elif op == ca.OP_OUTPUT:
            out[o[1]] = work[i[0]][0]
        elif op == ca.OP_CONST:
            work[o[0]] = (ca.SX(fun.instruction_constant(k)), True)
        elif op == ca.OP_DIV and work[i[1]][1] and not work[i[0]][1]:
            den = work[i[1]][0]
            key = den.element_hash()
            if key not in recips:
                recips[key] = (ca.SX.sym(f"r{len(recips)}"), 1 / den)
            work[o[0]] = (work[i[0]][0] * recips[key][0], False)
        elif len(i) == 1:
            work[o[0]] = (ca.SX.unary(op, work[i[0]][0]), work[i[0]][1])
        elif len(i) == 2:
            work[o[0]] = (ca.SX.binary(op, work[i[0]][0], work[i[1]][0]),
                          work[i[0]][1] and work[i[1]][1])
        else:  # an operation this rewrite does not know: keep the function as it is
            return fun(zs, ps), ca.SX(0, 1), ca.SX(0, 1)
    expr = ca.vertcat(*[ca.SX(0) if e is None else e for e in out])
    r = ca.vertcat(*[v[0] for v in recips.values()]) if recips else ca.SX(0, 1)
    rv = ca.vertcat(*[v[1] for v in recips.values()]) if recips else ca.SX(0, 1)
    return expr, r, rv

def _graph(system: MetriplecticSystem, t_final: float, method: str, dt: float | None,
           n_checks: int, with_samples: bool, max_norm: float, rtol: float, atol: float,
           newton_iterations: int, max_num_steps: int) -> tuple[ca.Function, float | None]:
    """The single-trajectory function (uncompiled) and the effective step."""
    from rpgeom.dynamics.steps import midpoint_step, rk4_step

    n, n_p = system.dim, len(system.parameter_names)
    idx = _conserved_indices(system)
    k = len(idx)
    dt_check = t_final / n_checks
    has_c = bool(system.state_constraints)
    z0 = ca.MX.sym("z0", n)
    p = ca.MX.sym("p", n_p)
    inv0 = system.invariants(z0, p)
    i0 = ca.vertcat(*[inv0[i] for i in idx]) if k else ca.MX(0, 1)
    acc0 = ca.vertcat(z0, 0, 0, i0, ca.MX.zeros(k), p, 0)

    if method in ("rk4", "midpoint"):
        assert dt is not None  # batch_function defaults it for the fixed-step methods
        m = max(1, math.ceil(dt_check / dt - 1e-9))
        h = dt_check / m
        step = rk4_step(system.rhs) if method == "rk4" else \
            midpoint_step(system.rhs, system.jac, newton_iterations)
        # x = [z; q; cmin]: q are the purely parametric subexpressions of one step
        # (p itself, 1/I^2, ...), computed once per trajectory instead of once per step;
        # they ride in the accumulator because fold maps every other input over the
        # steps. cmin is the smallest constraint value seen after any step.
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
        fast, r, rv = _parametric_reciprocals(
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
        block = one.fold(m // u)
        mon = _monitor(system, n_p, max_norm, dt_check, has_c)
        na = mon.size1_in(0)
        nx = x.size1()
        big = ca.MX.sym("big", nx + na)
        x1 = block(big[:nx])
        cmin = x1[nx - 1] if has_c else ca.MX(1)
        body = ca.Function("batch_interval", [big], [ca.vertcat(x1, mon(big[nx:], x1[:n], cmin))])
        xc0 = ca.vertcat(z0, qfun(p), *([_cmin_expr(system, z0, p)] if has_c else []))
        start = ca.vertcat(xc0, acc0)
        if with_samples:
            allacc = body.mapaccum("batch_samples", n_checks)(start)
            final = allacc[:, n_checks - 1]
            samples = allacc[:n, :]
        else:
            final = body.fold(n_checks)(start)
            samples = None
        accf = final[nx:]
        eff_dt: float | None = h
    elif method == "erk":
        zs, ps = ca.SX.sym("z", n), ca.SX.sym("p", n_p)
        dae = {"x": zs, "p": ps, "ode": system.rhs(zs, ps)}
        grid = [dt_check * (j + 1) for j in range(n_checks)]
        opts: dict[str, float | int | str] = {
            "method": "rk45", "reltol": float(rtol), "abstol": float(atol),
            "max_num_steps": int(max_num_steps)}
        integ = ca.integrator("batch_erk", "erk", dae, 0.0, grid, opts)
        zk = integ(x0=z0, p=p)["xf"]  # n x K
        mon = _monitor(system, n_p, max_norm, dt_check, False)
        acc = ca.MX.sym("acc", mon.size1_in(0))
        zc = ca.MX.sym("zc", n)
        body = ca.Function("batch_check", [acc, zc], [mon(acc, zc, 1)])
        if with_samples:
            allacc = body.mapaccum("batch_samples", n_checks)(acc0, zk)
            accf = allacc[:, n_checks - 1]
        else:
            accf = body.fold(n_checks)(acc0, zk)
        samples = zk if with_samples else None
        eff_dt = None
    else:
        raise ValueError(f"unknown method {method!r} (methods: {', '.join(METHODS)})")

    zg, tg, code = accf[:n], accf[n], accf[n + 1]
    drift = accf[n + 2 + k:n + 2 + 2 * k] if k else ca.MX(0, 1)
    fnorm = ca.norm_2(system.rhs(zg, p))
    outs = [zg, tg, code, drift, fnorm]
    names = ["z", "t", "code", "drift", "field_norm"]
    if samples is not None:  # exactly when with_samples
        outs.append(samples)
        names.append("samples")
    fun = ca.Function("rpgeom_batch", [z0, p], outs, ["z0", "p"], names)
    return fun, eff_dt


def _c_source(fun: ca.Function, name: str) -> str:
    gen = ca.CodeGenerator(name, {"with_header": False})
    gen.add(_renamed(fun, name))
    return gen.dump()


def _renamed(fun: ca.Function, name: str) -> ca.Function:
    mx = fun.mx_in()
    return ca.Function(name, mx, fun.call(mx), fun.name_in(), fun.name_out())


_MEMO: dict[tuple, BatchFunction] = {}


def batch_function(system: MetriplecticSystem, t_final: float, *, method: str = "rk4",
                   dt: float | None = None, n_checks: int = 20, with_samples: bool = False,
                   max_norm: float = 1e8, rtol: float = 1e-10, atol: float = 1e-12,
                   newton_iterations: int = 4, max_num_steps: int = 100_000,
                   compile: bool = True, cache_dir: str | os.PathLike | None = None,
                   compiler: str | None = None, flags: Sequence[str] = DEFAULT_FLAGS
                   ) -> BatchFunction:
    """Build (or fetch from the in-process memo / on-disk cache) the trajectory function.

    See :func:`~rpgeom.batch.run.simulate_batch` for the parameters. The compiled library is
    keyed by the SHA-256 of its C source and the flags; identical requests in one process
    reuse the loaded function.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r} (methods: {', '.join(METHODS)})")
    unsafe = [f for f in flags if f in _UNSAFE_FLAGS]
    if unsafe:
        raise ValueError(f"flags {unsafe} relax IEEE arithmetic and are refused")
    if method != "erk":
        dt = DEFAULT_DT if dt is None else float(dt)
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number, got {dt!r}")
    if int(n_checks) < 1:
        raise ValueError(f"n_checks must be >= 1, got {n_checks}")
    memo_key = (system.source_hash, tuple(system.state_names), float(t_final), method,
                dt if method != "erk" else None, int(n_checks), bool(with_samples),
                float(max_norm), float(rtol) if method == "erk" else None,
                float(atol) if method == "erk" else None,
                int(newton_iterations) if method == "midpoint" else None,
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
    cc = None
    if compile:
        for cand in ([compiler] if compiler else ["gcc", "cc"]):
            cc = shutil.which(cand)
            if cc:
                break
    if not compile or cc is None:
        if compile:
            warnings.warn(f"no C compiler ({compiler or 'gcc/cc'}) on PATH: the batch runs "
                          "uncompiled (same results, much slower)", RuntimeWarning, stacklevel=3)
        bf = BatchFunction(fun, **common, compiled=False, cache_hit=False, library=None,
                           build_s=time.perf_counter() - t0, compile_s=0.0)
        _MEMO[memo_key] = bf
        return bf
    probe = _c_source(fun, "rpgeom_batch")
    key = hashlib.sha256("\0".join([probe, *flags]).encode()).hexdigest()[:32]
    name = f"rpgeom_batch_{key}"
    lib = (Path(cache_dir).expanduser() if cache_dir else cache_directory()) / f"{name}.so"
    build_s = time.perf_counter() - t0
    hit = False
    t1 = time.perf_counter()
    ext = None
    if lib.is_file():
        try:
            ext = ca.external(name, str(lib))
            hit = True
        except RuntimeError:
            ext = None  # unreadable or foreign: rebuild
    if ext is None:
        compile_library(_c_source(fun, name), lib, cc, flags)
        ext = ca.external(name, str(lib))
    bf = BatchFunction(ext, **common, compiled=True, cache_hit=hit, library=lib,
                       build_s=build_s, compile_s=0.0 if hit else time.perf_counter() - t1)
    _MEMO[memo_key] = bf
    return bf
