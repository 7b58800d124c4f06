"""The system subcommands of ``rpgeom``: ``systems``, ``bracket``, ``simulate``, ``stability``,
``codegen``, ``map``, ``reproduce`` and ``check``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from rpgeom.app.cli_support import (
    UsageError,
    check_map_budget,
    emit,
    output_dir,
    output_file,
    parse_floats,
    parse_range,
    plain_stem,
    system_from_args,
)
from rpgeom.app.signals import interrupt_message, interrupted_status
from rpgeom.dynamics.admissibility import VIOLATED
from rpgeom.dynamics.gate import admit_run
from rpgeom.dynamics.status import COMPLETED

__all__ = ["ALLOW_INDEFINITE_HELP", "cmd_systems", "cmd_bracket",
           "cmd_simulate", "cmd_stability", "cmd_codegen", "cmd_map", "cmd_reproduce", "cmd_check"]


ALLOW_INDEFINITE_HELP = ("run although the dissipation is proven indefinite (admissibility "
                         "verdict 'violated'; the entropy can decrease) (default: refuse)")
# The gate itself is the library's (rpgeom.dynamics.gate): every subcommand that runs a model
# passes --allow-indefinite to the library call, which refuses a violated model (exit 2).


def cmd_systems(args: argparse.Namespace) -> None:
    from rpgeom import systems

    rows: list[dict[str, Any]] = []
    for e in systems.entries():
        s = systems.get(e.name)
        rows.append({"name": e.name, "dim": s.dim, "state": s.state_names,
                     "parameter_names": s.parameter_names,
                     "parameters": s.parameters, "options": e.parameters,
                     "description": s.description})
    emit(args, {"systems": rows}, "\n".join(_system_line(r) for r in rows))


def _system_line(row: dict[str, Any]) -> str:
    """One system in ``rpgeom systems``: name, dimension, state, description; then its
    parameters with their defaults (``--set``, or ``--option`` at construction) and its
    factory's other options (``--option``)."""
    params = ", ".join(f"{k}={v:g}" for k, v in row["parameters"].items()) or "none"
    opts = ", ".join(f"{k}={v}" for k, v in row["options"].items()
                     if k not in row["parameters"]) or "none"  # parameters are options too
    return (f"{row['name']:<12} dim {row['dim']}  state ({', '.join(row['state'])})  "
            f"{row['description']}\n{'':<12} parameters (--set) {params}; "
            f"options (--option) {opts}")


def cmd_bracket(args: argparse.Namespace) -> None:
    import sympy

    s = system_from_args(args)
    m = s.dissipation_matrix
    data = {"system": s.name, "state": s.state_names,
            "dissipation_scale": str(s.dissipation_scale),
            "bracket_matrix": [[str(m[i, j]) for j in range(s.dim)] for i in range(s.dim)],
            "equations": {n: str(e) for n, e in zip(s.state_names, s.equations, strict=True)}}
    if args.latex:
        mat = sympy.latex(m)
        print("\\begin{align}\n(F,G) &= \\nabla F^{T} M \\nabla G, \\quad M = " + mat
              + "\n\\end{align}")
        print(s.latex())
        return
    text = [f"{s.name}: dissipative bracket matrix (scale {s.dissipation_scale} included):"]
    text += ["  " + str(list(m.row(i))) for i in range(s.dim)]
    text += ["equations of motion:"] + [f"  d{n}/dt = {e}" for n, e in data["equations"].items()]
    emit(args, data, "\n".join(text))


def cmd_simulate(args: argparse.Namespace) -> None:
    s = system_from_args(args)
    admit_run(s, "simulate", args.allow_indefinite)  # before the outputs are checked
    z0 = parse_floats(args.z0, "--z0")
    output_file(args.out, "--out"), output_file(args.plot, "--plot")
    traj = s.simulate(z0, args.t_final, method=args.method, rtol=args.rtol, atol=args.atol,
                      n_out=args.n_out, allow_indefinite=args.allow_indefinite)
    if args.out:
        traj.to_csv(args.out)
    if args.plot:
        from rpgeom.app.plotting import plot_states

        plot_states(traj, args.plot, f"{s.name}")
    inv = {n: {"initial": float(traj.invariants[n][0]), "max_abs_drift": traj.drift(n),
               "conserved": n in traj.conserved} for n in traj.invariants if n != "S"}
    data = {"system": s.name, "state": s.state_names, "final": traj.final.tolist(),
            "t_final": float(traj.t[-1]), "invariants": inv,
            "entropy": {"initial": float(traj.entropy[0]), "final": float(traj.entropy[-1]),
                        "monotone": traj.entropy_monotone()},
            "status": traj.status, "message": traj.message, "stats": traj.stats}
    text = [f"{s.name}: status {traj.status}" + (f" ({traj.message})" if traj.message else ""),
            f"final state at t = {traj.t[-1]:g}: " + ", ".join(
                f"{n}={v:.10g}" for n, v in zip(s.state_names, traj.final, strict=True))]
    text += [f"  {n}: initial {v['initial']:.12g}, max |drift| {v['max_abs_drift']:.3g}"
             + ("" if v["conserved"] else " (driven by the dissipation)") for n, v in inv.items()]
    text.append(f"  S: {data['entropy']['initial']:.10g} -> {data['entropy']['final']:.10g}, "
                f"monotone: {data['entropy']['monotone']}")
    data["admissibility"] = s.admissibility.as_dict()
    text += [f"warning: {w}" for w in s.admissibility.warnings]
    emit(args, data, "\n".join(text))
    if traj.status != COMPLETED:
        sys.exit(1)


def cmd_stability(args: argparse.Namespace) -> None:
    s = system_from_args(args)
    if bool(args.z0) == bool(args.equilibrium):
        raise UsageError("give exactly one of --z0 (relax from it) or --equilibrium")
    allow = args.allow_indefinite
    if args.z0:
        eq = s.relax(parse_floats(args.z0, "--z0"), allow_indefinite=allow)
        if not eq.converged:
            data = {"system": s.name, "converged": False, "message": eq.message}
            emit(args, data, f"{s.name}: no equilibrium: {eq.message}")
            sys.exit(1)
        z = eq.z
    else:
        z = parse_floats(args.equilibrium, "--equilibrium")
    lin = s.linearize(z, allow_indefinite=allow)
    data = {"system": s.name, "state": s.state_names, "equilibrium": list(map(float, lin.z)),
            "eigenvalues": [[float(e.real), float(e.imag)] for e in lin.eigenvalues],
            "classification": lin.classification, "expected_zero_eigenvalues": lin.expected_zeros}
    text = [f"{s.name}: equilibrium " + ", ".join(
        f"{n}={v:.10g}" for n, v in zip(s.state_names, lin.z, strict=True)),
        "eigenvalues: " + ", ".join(f"{e.real:.6g}{e.imag:+.6g}i" for e in lin.eigenvalues),
        f"classification: {lin.classification}"]
    emit(args, data, "\n".join(text))


def cmd_codegen(args: argparse.Namespace) -> None:
    s = system_from_args(args)
    admit_run(s, "codegen", args.allow_indefinite)  # before the output directory is made
    out = output_dir(args.out, "--out")
    paths = s.codegen(out, target=args.target, precision=args.precision, bake=args.bake,
                      force=args.force, allow_indefinite=args.allow_indefinite)
    data = {"system": s.name, "files": [str(p) for p in paths]}
    emit(args, data, "\n".join(str(p) for p in paths))


def cmd_reproduce(args: argparse.Namespace) -> None:
    from rpgeom.app.reproduce import reproduce

    if args.map_resolution < 0 or args.n_out < 2 or not args.t_final > 0:
        raise UsageError("reproduce needs --map-resolution >= 0, --n-out >= 2 and --t-final > 0")
    out = output_dir(args.out, "--out", ["report.md", "report.json"])
    rep = reproduce(out, t_final=args.t_final, n_out=args.n_out, progress=not args.json,
                    map_resolution=args.map_resolution)
    data = {"out": args.out, "figures": [{"figure": f["figure"], "verdict": f["verdict"]}
                                         for f in rep["figures"]]}
    emit(args, data, "\n".join([f"wrote {args.out}/report.md, report.json and figures"]
                                + [f"  figure {f['figure']}: {f['verdict']}"
                                   for f in rep["figures"]]))


def cmd_map(args: argparse.Namespace) -> None:
    from rpgeom.app.stability_map import MAP_SUFFIXES, stability_map

    s = system_from_args(args)
    admit_run(s, "map", args.allow_indefinite)  # before the output directory is made
    ga, gb = parse_range(args.a, "--a"), parse_range(args.b, "--b")
    plain_stem(args.stem)
    output_dir(args.out, "--out", [f"{args.stem}{x}" for x in MAP_SUFFIXES])
    check_map_budget(len(ga), len(gb), args.t_final, args.dt)
    extra = {"dask": args.dask} if args.dask else {}
    # a progress bar on a terminal, whatever the grid's size (none into a pipe or with --json)
    bar = sys.stderr.isatty() and not args.json
    smap = stability_map(s, args.family, ga, gb, args.t_final, dt=args.dt,
                         allow_indefinite=args.allow_indefinite, progress=bar, **extra)
    paths = smap.save(args.out, args.stem)  # both checked before the run
    data = {"system": s.name, "family": args.family, "shape": list(smap.shape),
            "complete": smap.complete, "completed_cells": smap.completed,
            "fractions": smap.fractions(), "files": [str(p) for p in paths],
            "summary": smap.summary()}
    emit(args, data, smap.summary() + "\n" + "\n".join(f"wrote {p}" for p in paths))
    if not smap.complete:
        print(interrupt_message(), file=sys.stderr)
        sys.exit(interrupted_status())


def cmd_check(args: argparse.Namespace) -> None:
    from rpgeom.io.system_file import load_system

    s = load_system(args.path)
    data = {"system": s.name, "state": s.state_names, "parameters": s.parameters,
            "hamiltonian": str(s.hamiltonian), "entropy": str(s.entropy),
            "conserved": list(s.conserved), "driven": list(s.driven),
            "domain": [c.description for c in s.state_constraints],
            "parameter_domain": [c.description for c in s.parameter_constraints],
            "families": list(s.families), "admissibility": s.admissibility.as_dict()}
    text = [f"{k}: {v}" for k, v in data.items() if k != "admissibility"]
    text += [s.admissibility.summary()] + [f"warning: {w}" for w in s.admissibility.warnings]
    emit(args, data, "\n".join(text))
    if s.admissibility.verdict == VIOLATED:
        # the file is well-formed, but every door that runs it refuses it: say so in the status
        print(f"rpgeom: {s.name}: the dissipation is indefinite; simulate, stability, map and "
              "codegen refuse it without --allow-indefinite", file=sys.stderr)
        sys.exit(1)
