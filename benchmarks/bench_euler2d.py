"""Benchmark: metriplectic relaxation of Zeitlin's su(N) Euler model to a steady state (not a test).

Run ``python benchmarks/bench_euler2d.py`` (defaults: N = 64, seed 0, modes 4, s = 50,
dt = 0.05, steadiness tolerance 1e-5, at most t = 800), or with ``--n``, ``--scale``,
``--dt``, ``--t-final``, ``--steady-tol`` for other settings. Row 1 is the relaxation with
the implicit midpoint rule and the dissipation from rpgeom's operator curvature
(``OperatorCurvature.for_matrices``); row 2 the purely Hamiltonian flow (s = 0) with the
isospectral midpoint from the same initial state over ``--euler-t`` (the comparison with
quflow's dynamics: Casimirs to rounding, energy to O(h²)). Columns: steps, reached time,
converged, wall time, solver iterations per step, max relative energy drift, S initial and
final, the smallest per-step S change, the relative change of c_2..c_5, the steadiness
|[P,W]|/(|P||W|) at the start and the end, and the final enstrophy over 4H (1 exactly for
the pure l = 1 state, the enstrophy minimum at fixed energy). "steady" is n/a for the
pure-Euler row (no criterion: Euler flow does not relax).

OpenBLAS threads are set to 1 before numpy is imported (unless the environment says
otherwise): for N <= 256 the products are small and, on 2 shared cores, threading was
measured 5-25x slower per product.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from rpgeom.euler2d.dissipation import curvature_field  # noqa: E402
from rpgeom.euler2d.initial import random_vorticity  # noqa: E402
from rpgeom.euler2d.relaxation import Relaxation, relax  # noqa: E402
from rpgeom.euler2d.zeitlin import ZeitlinModel  # noqa: E402


def _row(name: str, run: Relaxation, wall: float) -> list[str]:
    rel = run.relative_changes()
    steady = "n/a" if run.steady_tol is None else "yes" if run.converged else "no"
    # enstrophy over 4H: 1 exactly for a pure l = 1 state (solid-body rotation), the
    # minimum of the enstrophy at fixed energy; > 1 for every other state
    ratio = -2 * run.entropy[-1] / (4 * run.energy[-1])
    return [name, str(run.steps), f"{run.t[-1]:.6g}", steady,
            f"{wall:.1f}", f"{run.iterations / run.steps:.1f}", f"{run.energy_drift():.2e}",
            f"{run.entropy[0]:.6g}", f"{run.entropy[-1]:.6g}",
            f"{run.min_entropy_change:.2e}",
            *[f"{rel[f'c{k}']:+.2e}" for k in range(2, 6)],
            f"{run.steadiness[0]:.2e}", f"{run.steadiness[-1]:.2e}", f"{ratio:.4f}"]


def _table(rows: list[list[str]]) -> str:
    head = ["run", "steps", "t", "steady", "wall s", "it/step", "max|dH|/H", "S(0)",
            "S(end)", "min dS/step", "dc2/|c2|", "dc3/|c3|", "dc4/|c4|", "dc5/|c5|",
            "steady(0)", "steady(end)", "Z/4H(end)"]
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    lines = [" | ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    lines.append("-+-".join("-" * w for w in widths))
    lines += [" | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--modes", type=int, default=4)
    ap.add_argument("--scale", type=float, default=50.0)
    ap.add_argument("--dt", type=float, default=0.05)
    ap.add_argument("--t-final", type=float, default=800.0)
    ap.add_argument("--steady-tol", type=float, default=1e-5)
    ap.add_argument("--euler-t", type=float, default=20.0)
    ap.add_argument("--euler-dt", type=float, default=0.1)
    a = ap.parse_args(argv)
    field, source = curvature_field(a.n)
    w0 = random_vorticity(a.n, a.seed, a.modes)
    print(f"N = {a.n}, seed {a.seed}, modes 1..{a.modes}, |W|_F^2 = {np.linalg.norm(w0)**2:g}, "
          f"dissipation: {source}, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}",
          flush=True)
    rows = []
    model = ZeitlinModel(a.n, field, scale=a.scale, source=source)
    start = time.perf_counter()
    run = relax(model, w0, a.t_final, a.dt, steady_tol=a.steady_tol)
    rows.append(_row(f"midpoint s={a.scale:g} dt={a.dt:g} tol={a.steady_tol:g}", run,
                     time.perf_counter() - start))
    euler = ZeitlinModel(a.n, field, scale=0.0, source=source)
    start = time.perf_counter()
    run0 = relax(euler, w0, a.euler_t, a.euler_dt, method="isospectral")
    rows.append(_row(f"isospectral s=0 dt={a.euler_dt:g}", run0, time.perf_counter() - start))
    print(_table(rows))
    return 0 if run.converged else 1


if __name__ == "__main__":
    sys.exit(main())
