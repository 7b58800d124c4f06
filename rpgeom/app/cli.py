"""The ``rpgeom`` command (thin: parse, call the library, print).

Every subcommand prints human-readable text by default and stable JSON with
``--json``. Bad arguments exit with status 2 and a one-line message, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

__all__ = ["main"]


class UsageError(Exception):
    """A bad argument: reported in one line, exit status 2."""


def _floats(text: str, what: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",") if x.strip() != ""]
    except ValueError:
        raise UsageError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise UsageError(f"{what} must be finite numbers, got {text!r}")
    return vals


def _sets(items: Sequence[str] | None) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in items or []:
        name, eq, value = item.partition("=")
        if not eq or not name.strip():
            raise UsageError(f"--set expects NAME=VALUE, got {item!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise UsageError(f"--set {name.strip()}: {value!r} is not a number") from None
    return out


def _system(args: argparse.Namespace) -> Any:
    from rpgeom import systems

    if getattr(args, "file", None):
        from rpgeom.io.system_file import load_system

        return load_system(args.file).with_parameters(**_sets(args.set))
    if not args.system:
        raise UsageError("give a system name (see 'rpgeom systems') or --file")
    opts: dict[str, Any] = dict(_sets(args.set))
    if getattr(args, "entropy", None):
        opts["entropy"] = args.entropy
    if args.system not in systems.names():
        systems.REGISTRY.entry(args.system)  # raises the "did you mean" KeyError
    return systems.get(args.system, **opts)


def _emit(args: argparse.Namespace, data: dict[str, Any], text: str) -> None:
    if getattr(args, "json", False):
        print(json.dumps(data, indent=2, sort_keys=True))
    else:
        print(text)


# -- subcommands -------------------------------------------------------------------------
def cmd_algebras(args: argparse.Namespace) -> None:
    from rpgeom import algebras

    rows: list[dict[str, Any]] = []
    for e in algebras.entries():
        try:
            dim = algebras.get(e.name).dim
        except Exception:  # a factory with required parameters
            dim = None
        rows.append({"name": e.name, "dim": dim, "parameters": e.parameters,
                     "description": e.description})
    def _params(r: dict[str, Any]) -> str:
        if not r["parameters"]:
            return ""
        return f"  (parameters: {', '.join(f'{k}={v}' for k, v in r['parameters'].items())})"

    _emit(args, {"algebras": rows},
          "\n".join(f"{r['name']:<14} dim {r['dim']!s:<4} {r['description']}" + _params(r)
                    for r in rows))


def cmd_systems(args: argparse.Namespace) -> None:
    from rpgeom import systems

    rows: list[dict[str, Any]] = []
    for e in systems.entries():
        s = systems.get(e.name)
        rows.append({"name": e.name, "dim": s.dim, "state": s.state_names,
                     "parameter_names": s.parameter_names,
                     "parameters": s.parameters, "options": e.parameters,
                     "description": s.description})
    _emit(args, {"systems": rows},
          "\n".join(f"{r['name']:<12} dim {r['dim']}  state ({', '.join(r['state'])})  "
                    f"{r['description']}" for r in rows))


def _metric(spec: str, dim: int, algebra: Any) -> Any:
    from rpgeom.geometry.metric import ConstantMetric, EuclideanMetric, KillingMetric

    if spec == "euclidean":
        return EuclideanMetric(dim)
    if spec == "killing":
        return KillingMetric(algebra)
    if spec.startswith("diag:"):
        from rpgeom.core.exact import to_exact

        vals = [to_exact(v.strip(), "metric entry") for v in spec[5:].split(",")]
        if len(vals) != dim:
            raise UsageError(f"--metric diag needs {dim} entries, got {len(vals)}")
        import sympy

        return ConstantMetric(sympy.diag(*vals))
    raise UsageError(f"unknown metric {spec!r} (euclidean, killing, diag:a,b,...)")


def cmd_curvature(args: argparse.Namespace) -> None:
    from rpgeom.algebras.catalogue import parse_spec
    from rpgeom.geometry.connection import ContravariantLeviCivita
    from rpgeom.geometry.curvature import generic_independent_components
    from rpgeom.geometry.poisson import LiePoisson

    if args.file:
        sysm = _system(args)
        conn = sysm.connection
        name, metric_name = sysm.name, "from file"
    else:
        if not args.algebra:
            raise UsageError("give an algebra (see 'rpgeom algebras') or --file")
        alg = parse_spec(args.algebra)
        assert alg.dim is not None  # set by LieAlgebra.__post_init__
        poisson = LiePoisson(alg)
        conn = ContravariantLeviCivita(poisson, _metric(args.metric, alg.dim, alg))
        name, metric_name = args.algebra, args.metric
    curv = conn.curvature()
    comps = curv.components()
    checks = [conn.check_torsion_free(), conn.check_metric_compatibility(),
              curv.check_bianchi_first(), curv.check_bianchi_second(), curv.check_pair_symmetry()]
    orbits = curv.orbits()
    data = {
        "algebra": name, "dim": conn.dim, "metric": metric_name,
        "convention": "R^{ijkl} = R^{ijl}_a g^{ak} (4-bracket); "
                      "(F,K;G,N) = R^{ijkl} F_i K_j G_k N_l; indices 1-based",
        "components": [{"index": [i + 1 for i in k], "value": str(v)}
                       for k, v in sorted(comps.items())],
        "orbits": [{"representative": [i + 1 for i in rep], "size": len(m)}
                   for rep, m in sorted(orbits.items())],
        "independent_components": len(orbits),
        "generic_independent_components": generic_independent_components(conn.dim),
        "checks": {c.name: {"holds": c.holds, "residual_norm": c.norm(),
                            "nonzero_residuals": len(c.residuals)} for c in checks},
    }
    lines = [f"{name}: dim {conn.dim}, metric {metric_name}, {len(comps)} nonzero components, "
             f"{len(orbits)} symmetry orbits (generic: {data['generic_independent_components']})",
             f"convention: {data['convention']}"]
    lines += [f"  R^{''.join(map(str, c['index']))} = {c['value']}"
              for c in data["components"][:200]]
    if len(comps) > 200:
        lines.append(f"  ... {len(comps) - 200} more (use --json)")
    lines += [f"  {c.describe()}" for c in checks]
    _emit(args, data, "\n".join(lines))


def cmd_bracket(args: argparse.Namespace) -> None:
    import sympy

    s = _system(args)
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
    _emit(args, data, "\n".join(text))


def cmd_simulate(args: argparse.Namespace) -> None:
    s = _system(args)
    z0 = _floats(args.z0, "--z0")
    traj = s.simulate(z0, args.t_final, method=args.method, rtol=args.rtol, atol=args.atol,
                      n_out=args.n_out)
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
    _emit(args, data, "\n".join(text))
    if traj.status != "ok":
        sys.exit(1)


def cmd_stability(args: argparse.Namespace) -> None:
    s = _system(args)
    if bool(args.z0) == bool(args.equilibrium):
        raise UsageError("give exactly one of --z0 (relax from it) or --equilibrium")
    if args.z0:
        eq = s.relax(_floats(args.z0, "--z0"))
        if not eq.converged:
            data = {"system": s.name, "converged": False, "message": eq.message}
            _emit(args, data, f"{s.name}: no equilibrium: {eq.message}")
            sys.exit(1)
        z = eq.z
    else:
        z = _floats(args.equilibrium, "--equilibrium")
    lin = s.linearize(z)
    data = {"system": s.name, "state": s.state_names, "equilibrium": list(map(float, lin.z)),
            "eigenvalues": [[float(e.real), float(e.imag)] for e in lin.eigenvalues],
            "classification": lin.classification, "expected_zero_eigenvalues": lin.expected_zeros}
    text = [f"{s.name}: equilibrium " + ", ".join(
        f"{n}={v:.10g}" for n, v in zip(s.state_names, lin.z, strict=True)),
        "eigenvalues: " + ", ".join(f"{e.real:.6g}{e.imag:+.6g}i" for e in lin.eigenvalues),
        f"classification: {lin.classification}"]
    _emit(args, data, "\n".join(text))


def cmd_codegen(args: argparse.Namespace) -> None:
    s = _system(args)
    paths = s.codegen(args.out, precision=args.precision, force=args.force)
    data = {"system": s.name, "files": [str(p) for p in paths]}
    _emit(args, data, "\n".join(str(p) for p in paths))


def cmd_reproduce(args: argparse.Namespace) -> None:
    from rpgeom.app.reproduce import reproduce

    rep = reproduce(args.out, t_final=args.t_final, n_out=args.n_out, progress=not args.json,
                    map_resolution=args.map_resolution)
    data = {"out": args.out, "figures": [{"figure": f["figure"], "verdict": f["verdict"]}
                                         for f in rep["figures"]]}
    _emit(args, data, "\n".join([f"wrote {args.out}/report.md, report.json and figures"]
                                + [f"  figure {f['figure']}: {f['verdict']}"
                                   for f in rep["figures"]]))


def _range(text: str, what: str) -> Any:
    import numpy as np

    vals = _floats(text, what)
    if len(vals) != 3 or vals[2] < 1 or vals[2] != int(vals[2]) or not vals[1] > vals[0]:
        raise UsageError(f"{what} must be LO,HI,N with LO < HI and an integer N >= 1, got {text!r}")
    return np.linspace(vals[0], vals[1], int(vals[2]))


def cmd_map(args: argparse.Namespace) -> None:
    from rpgeom.app.analysis import stability_map

    s = _system(args)
    ga, gb = _range(args.a, "--a"), _range(args.b, "--b")
    recipe = None
    if args.system and not args.file:
        opts: dict[str, Any] = dict(_sets(args.set))
        if args.entropy:
            opts["entropy"] = args.entropy
        recipe = (args.system, opts)
    extra = {"dask": args.dask, "recipe": recipe} if args.dask else {}
    smap = stability_map(s, args.family, ga, gb, args.t_final, dt=args.dt, **extra)
    paths = smap.save(args.out, args.stem)
    data = {"system": s.name, "family": args.family, "shape": list(smap.shape),
            "fractions": smap.fractions(), "files": [str(p) for p in paths],
            "summary": smap.summary()}
    _emit(args, data, smap.summary() + "\n" + "\n".join(f"wrote {p}" for p in paths))


def cmd_check(args: argparse.Namespace) -> None:
    from rpgeom.io.system_file import load_system

    s = load_system(args.path)
    data = {"system": s.name, "state": s.state_names, "parameters": s.parameters,
            "hamiltonian": str(s.hamiltonian), "entropy": str(s.entropy),
            "conserved": list(s.conserved), "driven": list(s.driven)}
    _emit(args, data, "\n".join(f"{k}: {v}" for k, v in data.items()))


# -- parser --------------------------------------------------------------------------------
def _system_args(p: argparse.ArgumentParser, entropy: bool = True) -> None:
    p.add_argument("system", nargs="?", help="registered system name (see 'rpgeom systems')")
    p.add_argument("--file", help="a TOML system file instead of a registered name")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="parameter value")
    if entropy:
        p.add_argument("--entropy", choices=["linear", "log", "quadratic"],
                       help="entropy C(x) of the heavy top")
    p.add_argument("--json", action="store_true", help="machine-readable output")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="rpgeom", description="Riemann–Poisson geometry and "
                                 "metriplectic dynamics")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("algebras", help="list registered Lie algebras")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_algebras)
    p = sub.add_parser("systems", help="list registered systems")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_systems)
    p = sub.add_parser("curvature", help="curvature components and identity checks")
    p.add_argument("algebra", nargs="?", help="NAME or NAME:key=value,... (e.g. so:n=4)")
    p.add_argument("--metric", default="euclidean", help="euclidean | killing | diag:a,b,...")
    p.add_argument("--file", help="a TOML system file")
    p.add_argument("--set", action="append", metavar="NAME=VALUE")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_curvature)
    p = sub.add_parser("bracket", help="metriplectic bracket matrix and equations of motion")
    _system_args(p)
    p.add_argument("--latex", action="store_true", help="print LaTeX (align environments)")
    p.set_defaults(func=cmd_bracket)
    p = sub.add_parser("simulate", help="integrate a system")
    _system_args(p)
    p.add_argument("--z0", required=True, help="initial state a,b,c,...")
    p.add_argument("--t-final", type=float, required=True)
    p.add_argument("--method", default="cvodes", choices=["cvodes", "erk", "midpoint"])
    p.add_argument("--rtol", type=float, default=1e-10)
    p.add_argument("--atol", type=float, default=1e-12)
    p.add_argument("--n-out", type=int, default=1000)
    p.add_argument("--out", help="write the trajectory as CSV")
    p.add_argument("--plot", help="write a PNG of the state components")
    p.set_defaults(func=cmd_simulate)
    p = sub.add_parser("stability", help="relaxed equilibrium and linear stability")
    _system_args(p)
    p.add_argument("--z0", help="relax from this state")
    p.add_argument("--equilibrium", help="linearize at this state")
    p.set_defaults(func=cmd_stability)
    p = sub.add_parser("codegen", help="export C code")
    _system_args(p)
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--precision", default="double", choices=["double", "single"])
    p.add_argument("--force", action="store_true", help="overwrite files rpgeom did not write")
    p.set_defaults(func=cmd_codegen)
    p = sub.add_parser("map", help="stability-region map of a two-parameter family of states")
    _system_args(p)
    p.add_argument("--family", default="equilibrium", choices=["equilibrium", "tilt_spin"],
                   help="equilibrium: a = L3*, b = Gamma3*; tilt_spin: a = tilt, b = L3(0)")
    p.add_argument("--a", required=True, help="LO,HI,N of the first family parameter")
    p.add_argument("--b", required=True, help="LO,HI,N of the second family parameter")
    p.add_argument("--t-final", type=float, default=100.0)
    p.add_argument("--dt", type=float, default=0.02, help="RK4 step")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--stem", default="stability_map")
    p.add_argument("--dask", help="dask scheduler address, or 'local' for a LocalCluster")
    p.set_defaults(func=cmd_map)
    p = sub.add_parser("reproduce", help="regenerate the thesis' results")
    p.add_argument("--out", default="rpgeom-results")
    p.add_argument("--t-final", type=float, default=200.0)
    p.add_argument("--n-out", type=int, default=2000)
    p.add_argument("--map-resolution", type=int, default=96,
                   help="cells per side of the stability maps (0: no maps)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_reproduce)
    p = sub.add_parser("check", help="validate a TOML system file")
    p.add_argument("path")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_check)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.func(args)
    except UsageError as err:
        print(f"rpgeom: error: {err}", file=sys.stderr)
        return 2
    except (ValueError, KeyError, TypeError, FileExistsError, FileNotFoundError) as err:
        msg = err.args[0] if isinstance(err, KeyError) and err.args else str(err)
        print(f"rpgeom: error: {msg}".splitlines()[0], file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
