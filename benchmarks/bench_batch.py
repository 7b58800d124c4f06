"""Benchmark of rpgeom.simulate_batch and rpgeom.app.stability_map.stability_map.

Run ``python benchmarks/bench_batch.py`` (``--quick`` for a smaller run, ``--peer`` for
part 0 only).

Part 0, beside the peer: ``rpgeom.simulate_batch(top, z0, 50, dt=0.01, threads=2)`` as a
    user calls it (input checks, chunking, the compiled mapped RK4 with its 20 monitors,
    the result; the first call's compilation excluded and printed) against a numba
    ``prange`` RK4 of the same metriplectic heavy-top RHS (parameters as run-time
    arrays, one row per trajectory, as rpgeom takes them), 2 numba threads, on the same
    10^4 states; interleaved, best of 5, trajectories/s and the time ratio (target
    rpgeom <= 1.1x numba). The final states of both are compared (same RK4, same step).
    Skipped, with the reason, without numba (``pip install 'rpgeom[bench]'``).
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


def numba_rk4_batch(hoisted: bool = False):
    """``run(z0s (m, 6), ps (m, 4), t_final, dt) -> final states``: RK4, prange over rows.

    The RHS as one writes it (``L / I``: three divisions per call) or, with ``hoisted``,
    with the reciprocals ``1 / I`` computed once per trajectory (what rpgeom's generated
    step does) and multiplied in.
    """
    import numba

    @numba.njit(inline="always")
    def f(z, q, out):  # q = (I1, I3, xi, lam), or (1/I1, 1/I3, xi, lam) when hoisted
        if hoisted:
            w1, w2, w3 = z[0] * q[0], z[1] * q[0], z[2] * q[1]
        else:
            w1, w2, w3 = z[0] / q[0], z[1] / q[0], z[2] / q[1]
        xi, lam = q[2], q[3]
        ww = w1 * w1 + w2 * w2 + w3 * w3
        wg = w1 * z[3] + w2 * z[4] + w3 * z[5]
        out[0] = z[1] * w3 - z[2] * w2 + xi * z[4] + lam * (ww * z[3] - wg * w1)
        out[1] = z[2] * w1 - z[0] * w3 - xi * z[3] + lam * (ww * z[4] - wg * w2)
        out[2] = z[0] * w2 - z[1] * w1 + lam * (ww * z[5] - wg * w3)
        out[3] = z[4] * w3 - z[5] * w2
        out[4] = z[5] * w1 - z[3] * w3
        out[5] = z[3] * w2 - z[4] * w1

    @numba.njit(parallel=True)
    def run(z0s, ps, t_final, dt):
        m = z0s.shape[0]
        steps = int(round(t_final / dt))
        h = t_final / steps
        out = np.empty_like(z0s)
        for r in numba.prange(m):
            q = ps[r].copy()
            if hoisted:
                q[0], q[1] = 1.0 / q[0], 1.0 / q[1]
            y, tmp = z0s[r].copy(), np.empty(6)
            k1, k2, k3, k4 = np.empty(6), np.empty(6), np.empty(6), np.empty(6)
            for _ in range(steps):
                f(y, q, k1)
                for i in range(6):
                    tmp[i] = y[i] + 0.5 * h * k1[i]
                f(tmp, q, k2)
                for i in range(6):
                    tmp[i] = y[i] + 0.5 * h * k2[i]
                f(tmp, q, k3)
                for i in range(6):
                    tmp[i] = y[i] + h * k3[i]
                f(tmp, q, k4)
                for i in range(6):
                    y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            out[r] = y
        return out

    return run


def peer(system, z0: np.ndarray, repeat: int = 5) -> None:
    """Part 0: simulate_batch as called beside a numba prange RK4 (module docstring)."""
    n = z0.shape[0]
    print(f"\nPart 0: {n} trajectories to t = 50, RK4 dt 0.01, 2 threads, beside numba prange")
    try:
        import numba
    except ImportError:
        print("  skipped: numba is not installed (pip install 'rpgeom[bench]')")
        return
    numba.set_num_threads(2)
    run, run_h = numba_rk4_batch(), numba_rk4_batch(hoisted=True)
    ps = np.repeat(system.parameter_vector[None, :], n, axis=0)
    t0 = time.perf_counter()
    run(z0[:2], ps[:2], 50.0, 0.01)
    run_h(z0[:2], ps[:2], 50.0, 0.01)
    numba_compile = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate_batch(system, z0[:2], 50.0, dt=0.01, threads=2, progress=False)
    rp_first = time.perf_counter() - t0
    rows = {"rpgeom.simulate_batch (as called)": lambda: simulate_batch(
                system, z0, 50.0, dt=0.01, threads=2, progress=False).z_final,
            "numba prange RK4": lambda: run(z0, ps, 50.0, 0.01),
            "numba prange RK4, 1/I hoisted": lambda: run_h(z0, ps, 50.0, 0.01)}
    best = {k: (np.inf, np.inf) for k in rows}
    finals = {}
    for _ in range(repeat):  # interleaved: load changes hit both rows alike
        for k, fn in rows.items():
            finals[k], wall, cpu = timed(fn)
            best[k] = (min(best[k][0], wall), min(best[k][1], cpu))
    print(f"  first call: rpgeom {rp_first:.2f} s (compile or load the cached library), "
          f"numba {numba_compile:.2f} s (jit)")
    print(f"  {'work':<36}{'wall s':>8}{'CPU s':>8}{'traj/s':>10}")
    for k, (wall, cpu) in best.items():
        print(f"  {k:<36}{wall:8.3f}{cpu:8.3f}{n / wall:10,.0f}")
    (w_rp, c_rp), (w_nb, c_nb), (w_nh, c_nh) = best.values()
    diff = max(np.abs(finals["rpgeom.simulate_batch (as called)"] - f).max()
               for f in finals.values())
    print(f"  ratio rpgeom / numba prange RK4: wall {w_rp / w_nb:.2f}, CPU {c_rp / c_nb:.2f}"
          "   (target <= 1.1)")
    print(f"  ratio rpgeom / numba, 1/I hoisted: wall {w_rp / w_nh:.2f}, CPU {c_rp / c_nh:.2f}")
    print(f"  max |final state difference| {diff:.1e}")
    print(f"  load average: {os.getloadavg()[0]:.2f}")


def main(quick: bool = False, peer_only: bool = False) -> None:
    system = systems.get("heavy_top", entropy="linear")
    n = 2000 if quick else 10_000
    rng = np.random.default_rng(0)
    z0 = np.array([1, 0, 4.2, 1, 0, 2.8]) + rng.normal(scale=0.2, size=(n, 6))
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    peer(system, z0)
    if peer_only:
        return
    refs = [system.simulate(z, 50.0, rtol=1e-12, atol=1e-14).final for z in z0[:5]]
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
    main(quick="--quick" in sys.argv, peer_only="--peer" in sys.argv)
