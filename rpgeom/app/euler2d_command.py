"""``rpgeom euler2d``: metriplectic relaxation of 2-D Euler on the sphere (Zeitlin's su(N)).

Parse and check every option before any work, build the model (its dissipation from
rpgeom's operator curvature), run :func:`rpgeom.euler2d.evolution.evolve`, write the figures,
the series, the final state and the summary together through
:func:`rpgeom.core.files.atomic_write_all`, and print the summary (text, or JSON with
``--json``). Exit status: 0 success; 1 the relaxation did not reach the steadiness criterion
or a step failed (entropy decrease, solver, non-finite state); 2 a refused input. The
budgets (``max_euler2d_n``, ``max_steps``, ``max_euler2d_work``) and the BLAS threads of the
run (``blas_threads``) are fields of :class:`rpgeom.core.limits.Limits`.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import sys
import time
from typing import Any

import numpy as np

from rpgeom.app.cli_support import UsageError, add_json_argument, emit, output_dir, strict_json
from rpgeom.core.limits import limits

#: The field solvers ``--method`` offers (the keys of ``FIELD_SOLVERS``).
FIELD_SOLVER_NAMES = ["midpoint", "isospectral"]

#: The files ``--out`` receives (checked before the run, written after it).
OUTPUT_FILES = ("initial.png", "relaxed.png", "series.png", "scatter.png", "series.csv",
                "final_state.npy", "summary.json")

__all__ = ["add_euler2d_command", "cmd_euler2d", "OUTPUT_FILES"]


def add_euler2d_command(sub: argparse._SubParsersAction) -> None:
    """Register ``euler2d`` on the subcommand parser ``sub``."""
    p = sub.add_parser("euler2d", help="metriplectic relaxation of 2-D Euler on the sphere "
                       "(Zeitlin's su(N) truncation)")
    p.add_argument("--n", type=int, default=32, metavar="N",
                   help="truncation: N x N vorticity matrices, 2 to max_euler2d_n "
                        "(RPGEOM_MAX_EULER2D_N, 256 unless set) (default: %(default)s)")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of the random initial vorticity (default: 0)")
    p.add_argument("--modes", type=int, default=None, metavar="L",
                   help="highest Laplacian mode l of the random initial vorticity, 1..N-1 "
                        "(default: min(4, N-1))")
    p.add_argument("--initial", metavar="FILE.npy",
                   help="initial vorticity from a .npy file (N x N, skew-Hermitian, "
                        "traceless) instead of a random one (default: random)")
    p.add_argument("--t-final", type=float, default=1000.0, metavar="T",
                   help="stop at this time at the latest (default: %(default)s)")
    p.add_argument("--dt", type=float, default=0.1, help="time step (default: %(default)s)")
    p.add_argument("--scale", type=float, default=20.0, metavar="S",
                   help="dissipation scale s >= 0; 0 is pure Euler (default: %(default)s)")
    # the names of rpgeom.euler2d.integrators.FIELD_SOLVERS, spelled here so that the command
    # line starts without importing the field model (scipy.linalg); a test keeps them equal
    p.add_argument("--method", choices=FIELD_SOLVER_NAMES, default="midpoint",
                   help="midpoint: energy-conserving implicit midpoint (any s); "
                        "isospectral: Casimir-preserving isospectral midpoint (s = 0 only) "
                        "(default: %(default)s)")
    p.add_argument("--steady-tol", type=float, default=1e-4, metavar="TOL",
                   help="stop once ‖[P,W]‖/(‖P‖‖W‖) < TOL; required to succeed when s > 0 "
                        "(default: %(default)g)")
    p.add_argument("--out", metavar="DIR", help="write initial.png, relaxed.png, series.png, "
                   "scatter.png, series.csv, final_state.npy, summary.json here (created if "
                   "missing) (default: write nothing)")
    p.add_argument("--grid", type=int, default=90, metavar="N_LAT",
                   help="latitude cells of the pictures, 8..720 (default: %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    add_json_argument(p)
    p.set_defaults(func=cmd_euler2d)


def _check_args(args: argparse.Namespace) -> None:
    n, lim = args.n, limits()
    if not 2 <= n <= lim.max_euler2d_n:
        raise UsageError(f"--n must be between 2 and {lim.max_euler2d_n} "
                         f"(RPGEOM_MAX_EULER2D_N), got {n}")
    if args.initial is not None and (args.seed is not None or args.modes is not None):
        raise UsageError("--initial gives the initial vorticity; do not combine it with "
                         "--seed or --modes")
    if args.seed is not None and not 0 <= args.seed < 2**63:  # numpy's seeds: non-negative
        raise UsageError(f"--seed must be an integer from 0 to 2^63 - 1, got {args.seed}")
    if args.modes is not None and not 1 <= args.modes <= n - 1:
        raise UsageError(f"--modes must be between 1 and N - 1 = {n - 1}, got {args.modes}")
    for flag, value in (("--t-final", args.t_final), ("--dt", args.dt)):
        if not (np.isfinite(value) and value > 0):
            raise UsageError(f"{flag} must be a finite number > 0, got {value}")
    if args.t_final / args.dt > lim.max_steps:
        raise UsageError(f"--t-final / --dt = {args.t_final / args.dt:.3g} steps exceeds the "
                         f"budget of {lim.max_steps} (RPGEOM_MAX_STEPS)")
    # measured: 5,820 midpoint steps at N = 64 took 124 s on one core
    work = np.ceil(args.t_final / args.dt) * float(n) ** 3
    if work > lim.max_euler2d_work:
        raise UsageError(f"--t-final / --dt steps x N^3 = {work:.3g} exceeds the work budget "
                         f"{lim.max_euler2d_work:.3g} (env RPGEOM_MAX_EULER2D_WORK); use fewer "
                         "steps or a smaller N")
    if not (np.isfinite(args.scale) and args.scale >= 0):
        raise UsageError(f"--scale must be a finite number >= 0, got {args.scale}")
    if args.method == "isospectral" and args.scale != 0:
        raise UsageError("--method isospectral integrates pure Euler only: give --scale 0 "
                         "(the double-bracket dissipation is not isospectral)")
    if not (np.isfinite(args.steady_tol) and args.steady_tol > 0):
        raise UsageError(f"--steady-tol must be a finite number > 0, got {args.steady_tol}")
    if not 8 <= args.grid <= 720:
        raise UsageError(f"--grid must be between 8 and 720, got {args.grid}")
    if args.out is not None:
        output_dir(args.out, "--out", OUTPUT_FILES)


def _initial(args: argparse.Namespace) -> np.ndarray:
    from rpgeom.euler2d.initial import load_vorticity, random_vorticity

    if args.initial is not None:
        if not os.path.exists(args.initial):
            raise UsageError(f"--initial {args.initial}: no such file")
        if not os.path.isfile(args.initial):
            raise UsageError(f"--initial {args.initial}: not a regular file")
        try:
            w = load_vorticity(args.initial, max_n=limits().max_euler2d_n)
        except ValueError as err:
            raise UsageError(f"--initial {err}") from None
        if w.shape[0] != args.n:
            raise UsageError(f"--initial {args.initial}: is {w.shape[0]} x {w.shape[0]}, "
                             f"but --n is {args.n}")
        return w
    seed = 0 if args.seed is None else args.seed
    modes = min(4, args.n - 1) if args.modes is None else args.modes
    return random_vorticity(args.n, seed, modes)


class _ProgressBar:
    """A one-line progress bar on stderr, redrawn at most ten times a second.

    A relaxation ends at steadiness ``steady_tol`` or at ``--t-final``, whichever comes
    first, so the bar shows the further of the two: the fraction of the time budget, and
    the steadiness' way from its first value to the goal on a log scale. It is full when
    the run converges."""

    def __init__(self, enabled: bool, steady_tol: float | None) -> None:
        self.enabled, self.goal = enabled, steady_tol
        self.last, self.first = 0.0, math.nan

    def fraction(self, step: int, total: int, steadiness: float) -> float:
        by_time = step / total if total else 1.0
        if math.isnan(self.first):
            self.first = steadiness
        if self.goal is None or not self.first > self.goal or not steadiness > 0:
            return by_time
        by_goal = math.log(self.first / steadiness) / math.log(self.first / self.goal)
        return min(1.0, max(by_time, by_goal))

    def __call__(self, step: int, total: int, t: float, steadiness: float) -> None:
        now = time.monotonic()
        share = self.fraction(step, total, steadiness)
        if not self.enabled or (now - self.last < 0.1 and step < total):
            return
        self.last = now
        self.draw(share, f"t = {t:9.4g}  steadiness {steadiness:.3e}"
                  + (f" (goal {self.goal:.0e})" if self.goal else ""))

    def draw(self, share: float, text: str) -> None:
        done = int(30 * share)
        sys.stderr.write(f"\r[{'#' * done}{'.' * (30 - done)}] {text}")
        sys.stderr.flush()

    def close(self, converged: bool = False) -> None:
        if self.enabled:
            if converged:
                self.draw(1.0, "steady" + " " * 40)
            sys.stderr.write("\n")


def _series_csv(run: Any) -> str:
    k = run.casimirs.shape[1]
    header = ["t", "H", "S", *[f"c{j + 2}" for j in range(k)], "steadiness"]
    data = np.column_stack([run.t, run.energy, run.entropy, run.casimirs, run.steadiness])
    buf = io.StringIO()
    buf.write(",".join(header) + "\n")
    np.savetxt(buf, data, delimiter=",", fmt="%.17g")
    return buf.getvalue()


def _npy(w: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, w, allow_pickle=False)
    return buf.getvalue()


def _write_outputs(out: str, run: Any, model: Any, summary: dict[str, Any],
                   n_lat: int) -> list[str]:
    from rpgeom.core.files import atomic_write_all
    from rpgeom.euler2d import render

    theta, phi = render.sphere_grid(n_lat)
    w0, w1 = render.symbol(run.initial, theta, phi), render.symbol(run.final, theta, phi)
    psi = render.symbol(model.stream(run.final), theta, phi)
    n = model.n
    common = float(max(np.max(np.abs(w0)), np.max(np.abs(w1))))  # one colour scale for both
    figures = {
        "initial.png": render.vorticity_figure(w0, theta, phi, f"initial vorticity, N = {n}",
                                               common),
        "relaxed.png": render.vorticity_figure(w1, theta, phi,
                                               f"vorticity at t = {run.t[-1]:.4g}, N = {n}",
                                               common),
        "series.png": render.series_figure(run.t, run.energy, run.entropy, run.casimirs,
                                           f"N = {n}, s = {model.scale:g}, {run.method}"),
        "scatter.png": render.scatter_figure(w1, psi)}
    os.makedirs(out, exist_ok=True)
    files: dict[str, Any] = {os.path.join(out, k): render.png_content(f)
                             for k, f in figures.items()}
    files[os.path.join(out, "series.csv")] = _series_csv(run)
    files[os.path.join(out, "final_state.npy")] = _npy(run.final)
    summary["files"] = sorted(OUTPUT_FILES)
    clean, _ = strict_json(summary)
    files[os.path.join(out, "summary.json")] = json.dumps(clean, indent=2, sort_keys=True,
                                                          allow_nan=False) + "\n"
    assert sorted(os.path.basename(f) for f in files) == sorted(OUTPUT_FILES)  # one list
    return [str(p) for p in atomic_write_all(files)]


def _text(summary: dict[str, Any]) -> str:
    run = summary["run"]
    lines = [f"euler2d N = {summary['N']}, s = {summary['scale']:g}, {run['method']}: "
             f"{summary['status']} after {run['steps']} steps, t = {run['t_final']:.6g}",
             f"  dissipation: {summary['dissipation']}",
             f"  steadiness |[P,W]|/(|P||W|): {run['steadiness']['initial']:.3e} -> "
             f"{run['steadiness']['final']:.3e}",
             f"  H: max relative drift {run['energy']['max_relative_drift']:.3e}",
             f"  S: {run['entropy']['initial']:.10g} -> {run['entropy']['final']:.10g} "
             f"(smallest step change {run['entropy']['min_step_change']:.3e})"]
    lines += [f"  {k}: relative change {v:+.3e}" for k, v in run["relative_change"].items()
              if k.startswith("c")]
    return "\n".join(lines)


def cmd_euler2d(args: argparse.Namespace) -> None:
    """Run ``rpgeom euler2d`` (module docstring)."""
    from rpgeom.euler2d.evolution import blas_thread_limit

    _check_args(args)
    w0 = _initial(args)
    with blas_thread_limit():  # the relaxation and the pictures: small products (docs/limits)
        _relax_and_report(args, w0)


def _relax_and_report(args: argparse.Namespace, w0: np.ndarray) -> None:
    from rpgeom.euler2d.dissipation import curvature_field
    from rpgeom.euler2d.evolution import evolve
    from rpgeom.euler2d.integrators import RelaxationError
    from rpgeom.euler2d.zeitlin import ZeitlinModel

    field, source = curvature_field(args.n)
    model = ZeitlinModel(args.n, field, scale=args.scale, source=source)
    bar = _ProgressBar(sys.stderr.isatty() and not args.quiet,
                       args.steady_tol if args.scale > 0 else None)
    started = time.perf_counter()
    dissipative = args.scale > 0
    try:
        run = evolve(model, w0, args.t_final, args.dt, method=args.method,
                    steady_tol=args.steady_tol if dissipative else None, progress=bar)
    except RelaxationError as err:
        bar.close()
        print(f"rpgeom: relaxation failed: {err}", file=sys.stderr)
        sys.exit(1)
    bar.close(run.converged)
    ok = run.converged or not dissipative
    summary = {"N": args.n, "scale": args.scale, "dt": args.dt, "t_final_requested":
               args.t_final, "initial": args.initial or {"seed": args.seed or 0,
                                                         "modes": args.modes or min(4, args.n - 1)},
               "dissipation": source, "run": run.summary(),
               "wall_time_s": time.perf_counter() - started,
               "status": ("relaxed" if run.converged else "completed (pure Euler)" if ok
                          else "not relaxed: steadiness criterion not reached")}
    if args.out is not None:
        summary["written"] = _write_outputs(args.out, run, model, summary, args.grid)
    emit(args, summary, _text(summary))
    if not ok:
        sys.exit(1)
