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
pure-Euler row (no criterion: Euler flow does not relax). Before the table: one evaluation
of the dissipative field (2 products: the operator curvature's double bracket for the
certified trace form) beside the double bracket written out and one commutator.

Peer section (optional): with ``RPGEOM_QUFLOW_PATH`` pointing at a checkout of Modin and
Viviani's quflow (github klasmodin/quflow; not on PyPI, not a dependency of rpgeom, it needs
numba and ducc0), the pure-Euler isospectral midpoint of rpgeom is run beside quflow's
``isomp`` from the same W0 (``--peer-n``, default 64 and 128; ``--peer-steps`` steps of
``--euler-dt``, default 200 x 0.1 = the pure-Euler row's t = 20). An installed quflow
(importable without the variable) is used too. Conventions (checked
at run time): quflow's tridiagonal Laplacian is rpgeom's ``HoppeYauLaplacian`` entry for
entry (same sign, no scaling), quflow integrates ``dW_q/dt = [P_q, W_q]/hbar`` with
``hbar = 2/sqrt(N^2-1)`` and its ``dt`` is rpgeom's time,
so quflow is given ``W_q = hbar W0`` and the same ``dt`` and its result is divided by hbar.
Rows: rpgeom's ``evolve(..., method="isospectral")`` (what a user calls: it also records H,
S, c_2..c_5 and the steadiness every 10 steps), a bare loop of
``integrators.isospectral_step`` (the step alone, started from the same extrapolated
guesses as in ``evolve``), quflow's ``isomp`` with its default
tolerance (``tol="auto"``: sqrt(eps) dt/hbar |W_q|_inf in the inf-norm, at most 10
iterations) and with a tight tolerance (1e-14 |W_q|_inf, at most 50). quflow is timed warm:
a one-step call first compiles its numba kernels and that time is excluded (printed
separately). Columns: wall time per step, solver iterations per step, the final relative
changes of c_2..c_5 and of H, and the distance of the final state to rpgeom's
``isospectral_step`` result, |W - W_rpgeom| / |W_rpgeom| (Frobenius). Numba threads are set
to 1 (``NUMBA_NUM_THREADS``) like the BLAS threads. Without the variable (or if quflow does
not import) the section prints "quflow not available: skipped".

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
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from rpgeom.euler2d.dissipation import curvature_field, double_bracket  # noqa: E402
from rpgeom.euler2d.evolution import FieldRun, evolve  # noqa: E402
from rpgeom.euler2d.initial import random_vorticity  # noqa: E402
from rpgeom.euler2d.integrators import isospectral_step  # noqa: E402
from rpgeom.euler2d.zeitlin import ZeitlinModel  # noqa: E402


def _row(name: str, run: FieldRun, wall: float) -> list[str]:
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


def _verdict(ratio: float, target: float) -> str:
    return "met" if ratio <= target else f"missed by {100 * (ratio / target - 1):.0f} %"


def _import_quflow() -> tuple[object | None, str]:
    """quflow from ``RPGEOM_QUFLOW_PATH`` (prepended to sys.path), or None and the reason."""
    path = os.environ.get("RPGEOM_QUFLOW_PATH")
    if path and path not in sys.path:
        sys.path.insert(0, path)
    try:
        import quflow  # type: ignore[import-not-found]
    except Exception as exc:  # any import failure means: no peer
        where = "" if path else "; RPGEOM_QUFLOW_PATH is not set"
        return None, f"import failed ({type(exc).__name__}: {exc}{where})"
    return quflow, str(getattr(quflow, "__version__", "?"))


def _peer(qf: object, n: int, seed: int, modes: int, dt: float, steps: int) -> list[str]:
    """rpgeom's isospectral midpoint beside quflow's isomp at one N; the table's lines."""
    w0 = random_vorticity(n, seed, modes)
    field, source = curvature_field(n)
    model = ZeitlinModel(n, field, scale=0.0, source=source)
    hb = float(qf.geometry.hbar(n))  # type: ignore[attr-defined]
    lines = [f"N = {n}: hbar = {hb:.6g}, |W0|_F = {np.linalg.norm(w0):.6g}, "
             f"|hbar W0|_F = {np.linalg.norm(hb * w0):.6g}, dt = {dt:g}, {steps} steps"]
    # the same Laplacian? quflow's laplace / solve_poisson on W0 against rpgeom's
    lap = model.laplacian
    ref = lap.apply(w0)
    d_lap = np.linalg.norm(qf.laplacian.laplace(w0) - ref) / np.linalg.norm(ref)  # type: ignore[attr-defined]
    p = lap.solve(w0)
    d_poi = (np.linalg.norm(np.array(qf.laplacian.solve_poisson(w0)) - p)  # type: ignore[attr-defined]
             / np.linalg.norm(p))
    lines.append(f"  Laplacian on W0: |lap_qf - lap_rp|/|lap_rp| = {d_lap:.2e}; "
                 f"Poisson solve: |P_qf - P_rp|/|P_rp| = {d_poi:.2e} (no scaling, same sign)")

    def invariants(w: np.ndarray) -> np.ndarray:
        return np.concatenate([model.casimirs(w), [model.energy(w)]])

    inv0 = invariants(w0)
    results: list[tuple[str, float, float, np.ndarray]] = []

    def stepped() -> tuple[np.ndarray, int]:
        w, previous, its, history = w0.copy(), None, 0, []
        for _ in range(steps):  # the steps as evolve takes them: the same starting guesses
            new, info = isospectral_step(model, w, dt, previous=previous, history=history)
            previous, w = w, new
            history = [info.iterate, *history][:3]
            its += info.iterations
        return w, its

    start = time.perf_counter()
    qf.isomp(hb * w0, dt, steps=1)  # type: ignore[attr-defined]  # numba compilation
    jit = time.perf_counter() - start
    wq0 = hb * w0
    inf = float(np.linalg.norm(wq0, np.inf))

    def quflow(**kwargs: float) -> tuple[np.ndarray, float]:
        stats = {"iterations": 0.0}
        wq = qf.isomp(wq0.copy(), dt, steps=steps, stats=stats, **kwargs)  # type: ignore[attr-defined]
        return np.array(wq) / hb, float(stats["iterations"])

    def evolved() -> tuple[np.ndarray, float]:
        run = evolve(model, w0, steps * dt, dt, method="isospectral")
        return run.final, run.iterations / run.steps

    rows = {"rpgeom evolve(isospectral)": evolved,
            "rpgeom isospectral_step loop": lambda: (lambda r: (r[0], r[1] / steps))(stepped()),
            "quflow isomp (tol auto, maxit 10)": quflow,
            "quflow isomp (tol 1e-14|W|inf, maxit 50)":
                lambda: quflow(tol=1e-14 * inf, maxit=50)}
    # all four rows interleaved, best of two each: the load moves while they run
    walls = dict.fromkeys(rows, np.inf)
    outs: dict[str, tuple[np.ndarray, float]] = {}
    for _ in range(2):
        for name, fn in rows.items():
            start = time.perf_counter()
            outs[name] = fn()
            walls[name] = min(walls[name], time.perf_counter() - start)
    for name in rows:
        results.append((name, walls[name] / steps, outs[name][1], outs[name][0]))
    w_ref = outs["rpgeom isospectral_step loop"][0]
    lines.append(f"  quflow warm-up call (one step; numba compilation at the first N), "
                 f"excluded: {jit:.2f} s; rows interleaved, best of two")

    head = ["run", "ms/step", "it/step", "dc2/|c2|", "dc3/|c3|", "dc4/|c4|", "dc5/|c5|",
            "dH/H", "|W-W_rp|/|W_rp|"]
    rows = []
    for name, per_step, it, wf in results:
        rel = (invariants(wf) - inv0) / np.abs(inv0)
        dist = np.linalg.norm(wf - w_ref) / np.linalg.norm(w_ref)
        rows.append([name, f"{1e3 * per_step:.2f}", f"{it:.2f}",
                     *[f"{r:+.2e}" for r in rel], f"{dist:.2e}"])
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    lines.append(" | ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)))
    lines.append("-+-".join("-" * w for w in widths))
    lines += [" | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    t = {name: per_step for name, per_step, _, _ in results}
    step = t["rpgeom isospectral_step loop"]
    tight, relax = step / results[3][1], t["rpgeom evolve(isospectral)"] / step
    lines.append("  time ratios (this run): rpgeom step / quflow auto = "
                 f"{step / results[2][1]:.2f}; rpgeom step / quflow tight = {tight:.2f} "
                 f"(target <= 1.0: {_verdict(tight, 1.0)}); rpgeom evolve / rpgeom step = "
                 f"{relax:.2f} (target <= 1.15: {_verdict(relax, 1.15)})")
    return lines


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
    ap.add_argument("--peer-n", type=int, nargs="+", default=[64, 128])
    ap.add_argument("--peer-steps", type=int, default=200)
    ap.add_argument("--peer-only", action="store_true",
                    help="only the quflow peer section (skip the relaxation rows)")
    a = ap.parse_args(argv)
    if a.peer_only:
        _peer_section(a)
        return 0
    field, source = curvature_field(a.n)
    w0 = random_vorticity(a.n, a.seed, a.modes)
    print(f"N = {a.n}, seed {a.seed}, modes 1..{a.modes}, |W|_F^2 = {np.linalg.norm(w0)**2:g}, "
          f"dissipation: {source}, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}",
          flush=True)
    rows = []
    model = ZeitlinModel(a.n, field, scale=a.scale, source=source)
    _field_cost(field, model, w0)
    start = time.perf_counter()
    run = evolve(model, w0, a.t_final, a.dt, steady_tol=a.steady_tol)
    relax_wall = time.perf_counter() - start
    rows.append(_row(f"midpoint s={a.scale:g} dt={a.dt:g} tol={a.steady_tol:g}", run,
                     relax_wall))
    euler = ZeitlinModel(a.n, field, scale=0.0, source=source)
    start = time.perf_counter()
    run0 = evolve(euler, w0, a.euler_t, a.euler_dt, method="isospectral")
    rows.append(_row(f"isospectral s=0 dt={a.euler_dt:g}", run0, time.perf_counter() - start))
    print(_table(rows))
    print(f"metriplectic relaxation: {relax_wall:.1f} s at load {os.getloadavg()[0]:.2f} "
          f"(target at N = 64 <= 60 s: {_verdict(relax_wall / 60, 1.0)})", flush=True)
    _peer_section(a)
    return 0 if run.converged else 1


def _field_cost(field, model: ZeitlinModel, w: np.ndarray) -> None:
    """One dissipative field evaluation (what each solver iteration calls) beside the double
    bracket written out and one commutator, best of round-robin rounds."""
    p = model.stream(w)
    cands = {"field": lambda: field(-p, -w), "written": lambda: double_bracket(-p, -w),
             "comm": lambda: p @ w - w @ p}
    best = dict.fromkeys(cands, float("inf"))
    for _ in range(20):
        for k, f in cands.items():
            t = time.perf_counter()
            for _ in range(5):
                f()
            best[k] = min(best[k], (time.perf_counter() - t) / 5)
    print(f"dissipative field per evaluation: {1e3 * best['field']:.3f} ms = "
          f"{best['field'] / best['comm']:.1f}x one commutator (2 products: the double "
          f"bracket in one product per commutator); written out 1/4[[H,S],H] "
          f"{1e3 * best['written']:.3f} ms; one commutator {1e3 * best['comm']:.3f} ms",
          flush=True)


def _peer_section(a: argparse.Namespace) -> None:
    qf, why = _import_quflow()
    if qf is None:
        print(f"quflow not available: skipped ({why})")
        return
    print(f"\nPeer: quflow {why} from {os.environ.get('RPGEOM_QUFLOW_PATH', 'site-packages')}, "
          f"NUMBA_NUM_THREADS={os.environ['NUMBA_NUM_THREADS']}, "
          f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}, "
          f"load {os.getloadavg()[0]:.2f}", flush=True)
    for n in a.peer_n:
        print("\n".join(_peer(qf, n, a.seed, a.modes, a.euler_dt, a.peer_steps)), flush=True)


if __name__ == "__main__":
    sys.exit(main())
