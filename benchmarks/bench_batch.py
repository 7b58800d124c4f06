"""Benchmark of rpgeom.simulate_batch and rpgeom.app.stability_map.stability_map.

Run ``python benchmarks/bench_batch.py`` (``--quick`` for a smaller run).

Part 1: 10^4 heavy-top trajectories (C = λx, I1 = 1, I3 = 2, ξ = 1, λ = 0.1) from
    figure-1's state (1, 0, 4.2, 1, 0, 2.8) plus N(0, 0.2²) noise (seed 0) to t = 50,
    RK4 at several steps and threads = 1, 2; wall time of the run (compilation
    excluded, printed separately), CPU time of the process, trajectories/s, and the
    max-norm error of the final state against CVODES (rtol 1e-12, atol 1e-14) on 5
    trajectories. Target: >= 5,000 trajectories/s on 2 cores.
Part 2: a 256 x 256 "tilt_spin" stability map to t = 100 (default dt 0.02).
    Target: <= 30 s on 2 cores.
The load average is printed: the numbers are only meaningful on an otherwise idle
machine (CPU time / trajectory is the load-independent figure).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from rpgeom import systems  # noqa: E402
from rpgeom.app.stability_map import stability_map  # noqa: E402
from rpgeom.batch import batch_function, simulate_batch  # noqa: E402


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def main(quick: bool = False) -> None:
    system = systems.get("heavy_top", entropy="linear")
    n = 2000 if quick else 10_000
    rng = np.random.default_rng(0)
    z0 = np.array([1, 0, 4.2, 1, 0, 2.8]) + rng.normal(scale=0.2, size=(n, 6))
    refs = [system.simulate(z, 50.0, rtol=1e-12, atol=1e-14).final for z in z0[:5]]
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"\nPart 1: {n} heavy-top trajectories to t = 50 (RK4)")
    print(f"{'dt':>6} {'threads':>7} {'wall s':>8} {'CPU s':>7} {'traj/s':>9} "
          f"{'traj/CPU-s':>10} {'compile s':>9} {'max err vs CVODES':>18}")
    for dt in (0.005, 0.01, 0.02, 0.05):
        bf = batch_function(system, 50.0, dt=dt)  # compile outside the timings
        for threads in (1, 2):
            res, wall, cpu = timed(lambda dt=dt, th=threads: simulate_batch(
                system, z0, 50.0, dt=dt, threads=th, progress=False))
            err = max(np.abs(res.z_final[i] - refs[i]).max() for i in range(5))
            print(f"{dt:6g} {threads:7d} {wall:8.3f} {cpu:7.3f} {n / wall:9,.0f} "
                  f"{n / cpu:10,.0f} {bf.compile_s:9.2f} {err:18.2e}")
    print(f"load average: {os.getloadavg()[0]:.2f}")

    na = 64 if quick else 256
    print(f"\nPart 2: {na} x {na} tilt_spin stability map to t = 100 (RK4, dt = 0.02)")
    grid_a, grid_b = np.linspace(0.02, 3.12, na), np.linspace(-8, 8, na)
    stability_map(system, "tilt_spin", grid_a[:2], grid_b[:2], 100.0)  # compile once
    m, wall, cpu = timed(lambda: stability_map(system, "tilt_spin", grid_a, grid_b, 100.0,
                                               progress=False))
    fr = ", ".join(f"{k} {v:.3f}" for k, v in m.fractions().items())
    print(f"{'cells':>7} {'wall s':>8} {'CPU s':>7} {'integrate s':>11} {'cells/s':>9}")
    print(f"{na * na:7d} {wall:8.2f} {cpu:7.2f} {m.timing['run_s']:11.2f} "
          f"{na * na / wall:9,.0f}")
    print(f"fractions: {fr}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
