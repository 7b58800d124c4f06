"""Benchmark of the exact curvature computation (not a test).

Run as ``python benchmarks/bench_curvature.py`` (with rpgeom importable). Prints:

1. so(n), n = 3..20: time to build the algebra (validation included) and, separately,
   time and peak traced memory of
   ``ContravariantLeviCivita(LiePoisson(so(n)), EuclideanMetric(dim)).curvature().components()``
   on the fast (sparse exact) path, the number of nonzero components, and the fitted
   growth exponent of that time against dim (log-log least squares over n >= 8).
2. heavy_top: fast path against the general symbolic path (``fast=False``), their
   ratio, and whether their components agree exactly.
3. heavy_top with a non-constant metric g = diag(1 + L1², 1, ..., 1): total time of
   torsion + metric compatibility + Bianchi I + Bianchi II (Γ and R computed inside).
4. so(12), so(20), so(25), Euclidean and a constant diagonal rational metric: the exact
   curvature as a user calls it (``components()``, the lazy read-only mapping of sympy
   Rationals; ``dict(components())``, every entry built as a tuple key and a Rational;
   ``component_arrays()``, exact int64 numerators over one denominator), beside a
   scipy.sparse float64 version of the same formula (Γ from the Koszul formula, R from Γ,
   lowered with g) in the same run: interleaved, minimum of 7 runs, its nonzeros
   checked to be the same and its values to agree with the exact ones; the ratios printed.

Times are wall-clock (``time.perf_counter``; CPU time of the same run beside it, which
is less sensitive to other load on the machine), best of 3 for small n and a single run
for large n; memory is measured in a separate run under ``tracemalloc`` (which slows
the code down, so it is not used for the times). Targets are printed beside figures.
"""

from __future__ import annotations

import gc
import math
import os
import platform
import sys
import time
import tracemalloc

import numpy as np
import scipy.sparse as sp
import sympy

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from rpgeom import (  # noqa: E402
    ConstantMetric,
    ContravariantLeviCivita,
    EuclideanMetric,
    LiePoisson,
    MetricField,
)
from rpgeom.algebras import get  # noqa: E402

SMALL_N = 12  # best of 3 up to here, one run above
TARGETS = {
    "heavy_top": 0.010,  # s, fast path
    "so10": 0.2,  # s
    "so20": 2.0,  # s
    "so20_mem": 2 * 1024**3,  # bytes
    "checks": 5.0,  # s
    "peer_ratio": 3.0,  # exact so(25) as called / scipy.sparse float64
}
PEER_N = (12, 20, 25)
PEER_RUNS = 7


def _best(fn, repeats):
    """(best wall time, CPU time of that run, result) over ``repeats`` runs."""
    best, cpu, result = math.inf, math.inf, None
    for _ in range(repeats):
        gc.collect()
        t0, c0 = time.perf_counter(), time.process_time()
        result = fn()
        wall, c = time.perf_counter() - t0, time.process_time() - c0
        if wall < best:
            best, cpu = wall, c
    return best, cpu, result


def _peak(fn):
    gc.collect()
    tracemalloc.start()
    try:
        fn()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak


def _components(alg, fast=True):
    conn = ContravariantLeviCivita(LiePoisson(alg), EuclideanMetric(alg.dim), fast=fast)
    return conn.curvature().components()


def _mark(value, target):
    return "ok" if value <= target else "MISSED"


def _fmt_bytes(b):
    return f"{b / 1024**2:8.1f} MiB"


def bench_so_n():
    print("1. so(n), Euclidean metric, fast path: curvature().components()")
    header = (f"{'n':>3} {'dim':>4} {'build alg [s]':>14} {'curvature [s]':>14} {'(cpu [s])':>10} "
              f"{'peak mem':>13} {'nonzero R':>10} {'runs':>5}  target")
    print(header)
    print("-" * len(header))
    rows = []
    for n in range(3, 21):
        repeats = 3 if n <= SMALL_N else 1
        t_alg, _, alg = _best(lambda n=n: get("so", n=n), repeats)
        t_curv, c_curv, comp = _best(lambda alg=alg: _components(alg), repeats)
        peak = _peak(lambda alg=alg: _components(alg))
        target = ""
        if n == 10:
            target = f"<= {TARGETS['so10']} s: {_mark(t_curv, TARGETS['so10'])}"
        if n == 20:
            target = (f"<= {TARGETS['so20']} s: {_mark(t_curv, TARGETS['so20'])}; "
                      f"<= 2 GB: {_mark(peak, TARGETS['so20_mem'])}")
        print(f"{n:>3} {alg.dim:>4} {t_alg:>14.4f} {t_curv:>14.4f} {c_curv:>10.4f} "
              f"{_fmt_bytes(peak):>13} {len(comp):>10} {repeats:>5}  {target}")
        rows.append((n, alg.dim, t_alg, t_curv, peak, len(comp)))
    big = [r for r in rows if r[0] >= 8]
    dims = np.log([r[1] for r in big])
    slope_c = np.polyfit(dims, np.log([r[3] for r in big]), 1)[0]
    slope_a = np.polyfit(dims, np.log([r[2] for r in big]), 1)[0]
    slope_nnz = np.polyfit(dims, np.log([r[5] for r in big]), 1)[0]
    print(f"fitted growth (n >= 8, log-log least squares): curvature time ~ dim^{slope_c:.2f}, "
          f"algebra build ~ dim^{slope_a:.2f}, nonzero components ~ dim^{slope_nnz:.2f}")
    print()
    return rows


def bench_heavy_top():
    print("2. heavy_top, Euclidean metric: fast path vs general symbolic path (fast=False)")
    alg = get("heavy_top")
    t_fast, cpu_fast, c_fast = _best(lambda: _components(alg, fast=True), 20)
    t_slow, cpu_slow, c_slow = _best(lambda: _components(alg, fast=False), 3)
    equal = c_fast == c_slow
    print(f"   fast path     {t_fast * 1e3:9.3f} ms (cpu {cpu_fast * 1e3:8.3f} ms)   "
          f"target <= {TARGETS['heavy_top'] * 1e3:.0f} ms: {_mark(t_fast, TARGETS['heavy_top'])}")
    print(f"   general path  {t_slow * 1e3:9.3f} ms (cpu {cpu_slow * 1e3:8.3f} ms)")
    print(f"   ratio general/fast = {t_slow / t_fast:.1f}x; components equal exactly: {equal} "
          f"({len(c_fast)} nonzero)")
    print()
    return t_fast, t_slow, equal


def bench_checks():
    print("3. heavy_top with g = diag(1 + L1^2, 1, 1, 1, 1, 1): torsion + metric compatibility "
          "+ Bianchi I + Bianchi II")
    lp = LiePoisson(get("heavy_top"))
    z = lp.coords
    g = MetricField(sympy.diag(1 + z[0] ** 2, 1, 1, 1, 1, 1), z)
    timings = {}
    holds = {}
    t0, c0 = time.perf_counter(), time.process_time()
    conn = ContravariantLeviCivita(lp, g)
    curv = conn.curvature()
    for name, fn in (("torsion-free", conn.check_torsion_free),
                     ("metric compatibility", conn.check_metric_compatibility),
                     ("Bianchi I", curv.check_bianchi_first),
                     ("Bianchi II", curv.check_bianchi_second)):
        t, c = time.perf_counter(), time.process_time()
        holds[name] = fn().holds
        timings[name] = (time.perf_counter() - t, time.process_time() - c)
    total, total_cpu = time.perf_counter() - t0, time.process_time() - c0
    for name, (t, c) in timings.items():
        print(f"   {name:<22} {t:8.3f} s (cpu {c:7.3f} s)   holds: {holds[name]}")
    print(f"   total                  {total:8.3f} s (cpu {total_cpu:7.3f} s)   "
          f"target <= {TARGETS['checks']:.0f} s: {_mark(total, TARGETS['checks'])} "
          "(Γ and R are computed inside the first checks)")
    print()
    return total, holds


# -- 4. the scipy.sparse float64 peer -----------------------------------------------------
# The same formula as rpgeom.geometry.tensor_formulas, written directly on float64
# scipy.sparse matrices and flat int64 keys, as a numerical user would: Γ by the Koszul
# formula for a constant metric, R^{ijk}_l = Γ^{jk}_aΓ^{ia}_l − Γ^{ik}_aΓ^{ja}_l
# − c^{ij}_aΓ^{ak}_l (one product for both ΓΓ terms, as rpgeom also shares it), and
# R^{ijkl} = R^{ijl}_a g^{ak} (a diagonal g by scaling, as rpgeom also does). Input: the
# structure constants as arrays (their conversion from rpgeom's dict is not timed).

def _coo_keys(m):
    c = m.tocoo()
    return c.row.astype(np.int64), c.col.astype(np.int64), c.data


def _drop(keys, vals, tol=1e-12):
    keep = np.abs(vals) > tol
    return keys[keep], vals[keep]


def _diag(g):
    d = g.tocoo()
    return np.all(d.row == d.col)


def _sum(keys, vals, ncols, nrows):
    m = sp.csr_matrix((vals, (keys // ncols, keys % ncols)), shape=(nrows, ncols))
    m.sum_duplicates()
    r, c, v = _coo_keys(m)
    return _drop(r * ncols + c, v)


def float_curvature(ci, cj, ca, cv, g, ginv, n):
    """Keys (flat ijkl) and float values of R^{ijkl} = R^{ijl}_a g^{ak}."""
    n2 = n * n
    cmat = sp.csr_matrix((cv, (ca, ci * n + cj)), shape=(n, n2))  # C[a, (ij)] = c^{ij}_a
    row, col, v = _coo_keys(g.T.tocsr() @ cmat)  # P[m, (ij)] = g^{am} c^{ij}_a
    m_, i_ = np.divmod(col, n)
    keys = np.concatenate([col * n + row, row * n2 + col, i_ * n2 + row * n + m_])
    x = sp.csr_matrix((np.concatenate([v, -v, v]), (keys // n, keys % n)), shape=(n2, n))
    gam = (x @ ginv) * 0.5  # Gam[(ij), l] (Koszul)
    gr, gl, gd = _coo_keys(gam)
    gd_keep = np.abs(gd) > 1e-12
    gr, gl, gd = gr[gd_keep], gl[gd_keep], gd[gd_keep]
    gam = sp.csr_matrix((gd, (gr, gl)), shape=(n2, n))
    gi, ga = np.divmod(gr, n)
    b = sp.csr_matrix((gd, (ga, gi * n + gl)), shape=(n, n2))  # B[a, (il)] = Gam^{ia}_l
    qr, qc, qv = _coo_keys(gam @ b)  # Q[(jk), (il)] = Gam^{jk}_a Gam^{ia}_l
    p, k = np.divmod(qr, n)
    q, l = np.divmod(qc, n)
    t1 = ((q * n + p) * n + k) * n + l  # + Gam^{jk}_a Gam^{ia}_l at (i, j) = (q, p)
    t2 = ((p * n + q) * n + k) * n + l  # - Gam^{ik}_a Gam^{ja}_l at (i, j) = (p, q)
    g2 = sp.csr_matrix((gd, (gi, ga * n + gl)), shape=(n, n2))  # [a, (kl)] = Gam^{ak}_l
    cm = cmat.T.tocsr()  # [(ij), a]
    r3, c3, v3 = _coo_keys(cm @ g2)
    t3 = r3 * n2 + c3
    ek, ev = _sum(np.concatenate([t1, t2, t3]), np.concatenate([qv, -qv, -v3]), n2, n2)
    # lowering R^{ijkl} = R^{ijl}_a g^{ak}
    if _diag(g):
        d = g.diagonal()
        ijl, a = np.divmod(ek, n)
        vals = ev * d[a]
        ij, l = np.divmod(ijl, n)
        lk = ij * n2 + a * n + l
        return _drop(lk, vals)
    ijl, a = np.divmod(ek, n)
    rows, rpos = np.unique(ijl, return_inverse=True)
    m = sp.csr_matrix((ev, (rpos.reshape(-1), a)), shape=(rows.size, n)) @ g
    r, k, v = _coo_keys(m)
    ij, l = np.divmod(rows[r], n)
    return _drop(ij * n2 + k * n + l, v)


def _peer_inputs(lp, dvals):
    coef = lp.coefficients()
    ks = np.array(list(coef.keys()), dtype=np.int64)
    cv = np.array([float(v) for v in coef.values()])
    g = sp.diags([float(v) for v in dvals]).tocsr()
    ginv = sp.diags([1 / float(v) for v in dvals]).tocsr()
    return ks[:, 0], ks[:, 1], ks[:, 2], cv, g, ginv, lp.dim


def _metrics(dim):
    rational = [sympy.Rational(1 + i % 3, 1 + i % 2) for i in range(dim)]
    return (("Euclidean", EuclideanMetric(dim), [1] * dim),
            ("diag rational", ConstantMetric(sympy.diag(*rational)), rational))


def _peer_row(lp, label, metric, dvals):
    inputs = _peer_inputs(lp, dvals)
    curv = ContravariantLeviCivita(lp, metric).curvature()
    calls = {
        "peer": lambda: float_curvature(*inputs),
        "called": lambda: ContravariantLeviCivita(lp, metric).curvature().components(),
    }
    if hasattr(curv, "component_arrays"):  # absent before the exact-array accessors
        calls["arrays"] = lambda: ContravariantLeviCivita(lp, metric).curvature().component_arrays()
        calls["dict"] = lambda: dict(ContravariantLeviCivita(lp, metric).curvature().components())
    best = {k: (math.inf, math.inf) for k, f in calls.items() if f is not None}
    results = {}
    for _ in range(PEER_RUNS):  # interleaved: load on the machine hits all alike
        for k in best:
            t, c, results[k] = _best(calls[k], 1)
            best[k] = (min(best[k][0], t), min(best[k][1], c))
    keys, vals = results["peer"]
    comps = results["called"]
    dim = lp.dim
    idx = np.array(list(comps), dtype=np.int64).reshape(-1, 4)
    exact_keys = np.ravel_multi_index(tuple(idx.T), (dim,) * 4).astype(np.int64)
    exact_vals = np.array([float(v) for v in comps.values()])
    o, e = np.argsort(keys), np.argsort(exact_keys)
    same = bool(np.array_equal(keys[o], exact_keys[e]))
    err = float(np.abs(vals[o] - exact_vals[e]).max()) if same and keys.size else math.nan
    return best, len(comps), same, err


def bench_peer():
    print("4. exact curvature as called vs a scipy.sparse float64 version of the same formula "
          f"(interleaved, min of {PEER_RUNS}; wall [cpu] in s)")
    header = (f"{'n':>3} {'dim':>4} {'metric':<14} {'scipy f64':>15} {'components()':>15} "
              f"{'ratio':>6} {'component_arrays()':>22} {'dict(components())':>22} "
              f"{'nonzero':>8} {'same nz':>7} {'max |err|':>9}")
    print(header)
    print("-" * len(header))
    for n in PEER_N:
        lp = LiePoisson(get("so", n=n))
        for label, metric, dvals in _metrics(lp.dim):
            best, nnz, same, err = _peer_row(lp, label, metric, dvals)
            peer, called = best["peer"], best["called"]
            extra = " ".join(f"{best[k][0]:>7.3f} [{best[k][1]:.3f}] {best[k][0] / peer[0]:>6.2f}"
                             if k in best else f"{'-':>15} {'-':>6}" for k in ("arrays", "dict"))
            mark = ""
            if n == 25 and label == "Euclidean":
                ratio = called[0] / peer[0]
                mark = f"  target <= {TARGETS['peer_ratio']:.0f}x: {_mark(ratio, 3.0)}"
            print(f"{n:>3} {lp.dim:>4} {label:<14} {peer[0]:>7.3f} [{peer[1]:.3f}] "
                  f"{called[0]:>7.3f} [{called[1]:.3f}] {called[0] / peer[0]:>6.2f} {extra} "
                  f"{nnz:>8} {str(same):>7} {err:>9.1e}{mark}")
    print()


def main():
    print(f"rpgeom curvature benchmark - Python {platform.python_version()}, "
          f"sympy {sympy.__version__}, "
          f"numpy {np.__version__}, {os.cpu_count()} CPUs, {platform.machine()}")
    print()
    bench_so_n()
    bench_heavy_top()
    bench_checks()
    bench_peer()


if __name__ == "__main__":
    if sys.argv[1:] == ["--peer"]:  # section 4 only
        bench_peer()
    else:
        main()
