"""Benchmark of the exact backend at any size (issue 22; not a test).

Run as ``python benchmarks/bench_exact.py [--no-baseline]`` (with rpgeom importable).
Prints one table; each figure beside its target and, where it can be measured in the same
run, its baseline:

1. su(3) (dim 8) and sp(4) (dim 10) with the dense metric g = B B^T + 8 I, B's entries in
   {-3..3} (numpy seed 0): the exact curvature as the issue called it,
   ``ContravariantLeviCivita(LiePoisson(alg), ConstantMetric(g)).curvature()
   .endomorphism_array()``, against the general symbolic backend (``fast=False``, today's
   fallback) in the same run, and whether the two are equal exactly. Target: <= 1 s.
2. so(4)..so(7) (dim 6..21) with a dense random SPD integer metric, entries up to about
   10^3 (B's entries in {-k..k}, k = isqrt(1000 // dim)): ``endomorphism_arrays()``
   (exact R^{ijk}_l), the bits of its common denominator, and the fitted exponent of time
   against dim. Targets: so(6) <= 10 s, so(7) <= 60 s. No baseline is run here: the
   symbolic path took about 300 s at dim 15 (the issue's figure).
3. so(25) (dim 300) with the diagonal metric 2^40 (1 + i mod 3) against 1 + i mod 3:
   ``endomorphism_arrays()`` (interleaved, best of 2), and their ratio. Target: within 2x.

Times are wall-clock (``time.perf_counter``) with CPU time beside them (less sensitive to
other load on a shared machine); one run each (the baselines take minutes) except item 3.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

import numpy as np
import sympy

from rpgeom import algebras
from rpgeom.geometry.connection import ContravariantLeviCivita
from rpgeom.geometry.metric import ConstantMetric
from rpgeom.geometry.poisson import LiePoisson


def _timed(fn: Any) -> tuple[Any, float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def _dense(dim: int, amp: int) -> list[list[int]]:
    b = np.random.default_rng(0).integers(-amp, amp + 1, size=(dim, dim))
    return (b @ b.T + 8 * np.eye(dim, dtype=np.int64)).tolist()


def _row(case: str, wall: float, cpu: float, target: str, baseline: str, note: str) -> None:
    print(f"{case:<34} {wall:>8.3f} {cpu:>8.3f}  {target:<10} {baseline:<22} {note}")


def dense_small(baseline: bool) -> None:
    for name, n in (("su", 3), ("sp", 2)):
        alg = algebras.get(name, n=n)
        metric = ConstantMetric(_dense(alg.dim, 3))
        poisson = LiePoisson(alg)
        conn = ContravariantLeviCivita(poisson, metric)
        fast, wall, cpu = _timed(lambda c=conn: c.curvature().endomorphism_array())
        base, note = "not run (--no-baseline)", f"sparse={conn.backend.sparse}"
        if baseline:
            slow_conn = ContravariantLeviCivita(poisson, metric, fast=False)
            slow, bw, bc = _timed(lambda c=slow_conn: c.curvature().endomorphism_array())
            base = f"symbolic {bw:.1f} s"
            note += f", equal={bool((fast == slow).all())}, speed-up {bw / wall:.0f}x"
        _row(f"{name}({2 * n if name == 'sp' else n}) dense, dim {alg.dim}", wall, cpu,
             "<= 1 s", base, note)


def dense_scaling() -> None:
    dims, times = [], []
    for n in (4, 5, 6, 7):
        alg = algebras.get("so", n=n)
        amp = math.isqrt(1000 // alg.dim)
        g = _dense(alg.dim, amp)
        conn = ContravariantLeviCivita(LiePoisson(alg), ConstantMetric(g))
        arrays, wall, cpu = _timed(lambda c=conn: c.curvature().endomorphism_arrays())
        dims.append(alg.dim)
        times.append(wall)
        target = {6: "<= 10 s", 7: "<= 60 s"}.get(n, "-")
        _row(f"so({n}) dense, dim {alg.dim}", wall, cpu, target, "symbolic ~300 s at 15",
             f"max|g| {int(np.abs(np.array(g)).max())}, nnz {arrays.numerators.size}, "
             f"den {arrays.denominator.bit_length()} bits, {arrays.numerators.dtype}")
    slope = np.polyfit(np.log(dims), np.log(times), 1)[0]
    print(f"{'  scaling in dim (so(4)..so(7))':<34} time ~ dim^{slope:.2f}")


def large_entries() -> None:
    alg = algebras.get("so", n=25)
    poisson = LiePoisson(alg)
    cases = {label: ConstantMetric(sympy.diag(*[scale * (1 + i % 3) for i in range(alg.dim)]))
             for label, scale in (("small", 1), ("2^40", 2**40))}
    best: dict[str, tuple[float, float, Any]] = {}
    for _ in range(2):  # interleaved, best of 2: the machine may be shared
        for label, metric in cases.items():
            conn = ContravariantLeviCivita(poisson, metric)
            arrays, wall, cpu = _timed(lambda c=conn: c.curvature().endomorphism_arrays())
            if label not in best or wall < best[label][0]:
                best[label] = (wall, cpu, arrays)
    for label, (wall, cpu, arrays) in best.items():
        ratio = "" if label == "small" else f"ratio {wall / best['small'][0]:.2f}x"
        _row(f"so(25) diag {label}, dim {alg.dim}", wall, cpu,
             "-" if label == "small" else "<= 2x", "-",
             f"nnz {arrays.numerators.size}, {arrays.numerators.dtype} {ratio}")


def main() -> None:
    baseline = "--no-baseline" not in sys.argv[1:]
    print(f"{'case':<34} {'wall s':>8} {'cpu s':>8}  {'target':<10} {'baseline':<22} note")
    dense_small(baseline)
    dense_scaling()
    large_entries()


if __name__ == "__main__":
    main()
