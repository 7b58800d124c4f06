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
import sympy

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from rpgeom import ContravariantLeviCivita, EuclideanMetric, LiePoisson, MetricField  # noqa: E402
from rpgeom.algebras import get  # noqa: E402

SMALL_N = 12  # best of 3 up to here, one run above
TARGETS = {
    "heavy_top": 0.010,  # s, fast path
    "so10": 0.2,  # s
    "so20": 2.0,  # s
    "so20_mem": 2 * 1024**3,  # bytes
    "checks": 5.0,  # s
}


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


def main():
    print(f"rpgeom curvature benchmark - Python {platform.python_version()}, "
          f"sympy {sympy.__version__}, "
          f"numpy {np.__version__}, {os.cpu_count()} CPUs, {platform.machine()}")
    print()
    bench_so_n()
    bench_heavy_top()
    bench_checks()


if __name__ == "__main__":
    main()
