"""The geometry subcommands of ``rpgeom``: ``algebras`` and ``curvature``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from rpgeom.app.cli_support import UsageError, emit, system_from_args

__all__ = ["cmd_algebras", "cmd_curvature", "metric_from_spec"]


def cmd_algebras(args: argparse.Namespace) -> None:
    from rpgeom import algebras

    if getattr(args, "describe", None) is not None:
        from rpgeom.algebras.graph import describe

        try:
            d = describe(algebras.parse_spec(args.describe))
        except (KeyError, TypeError, ValueError) as exc:
            raise UsageError(str(exc).strip("'\"")) from None
        emit(args, d.as_dict(), d.text())
        return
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

    emit(args, {"algebras": rows},
          "\n".join(f"{r['name']:<14} dim {r['dim']!s:<4} {r['description']}" + _params(r)
                    for r in rows))


def metric_from_spec(spec: str, dim: int, algebra: Any) -> Any:
    from rpgeom.geometry.metric import ConstantMetric, EuclideanMetric, KillingMetric

    if spec == "euclidean":
        return EuclideanMetric(dim)
    if spec == "killing":
        return KillingMetric(algebra)
    if spec.startswith("diag:"):
        from rpgeom.algebras.catalogue import check_number_text
        from rpgeom.core.exact import to_exact

        vals = [to_exact(check_number_text(v, "--metric diag entry"), "--metric diag entry")
                for v in spec[5:].split(",")]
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
        sysm = system_from_args(args)
        conn = sysm.connection
        name, metric_name = sysm.name, "from file"
    else:
        if not args.algebra:
            raise UsageError("give an algebra (see 'rpgeom algebras') or --file")
        alg = parse_spec(args.algebra)
        assert alg.dim is not None  # set by LieAlgebra.__post_init__
        poisson = LiePoisson(alg)
        conn = ContravariantLeviCivita(poisson, metric_from_spec(args.metric, alg.dim, alg))
        name, metric_name = args.algebra, args.metric
    # refused before any exact work: Bianchi II below needs DR, and each component costs
    # about 90 us of sympy printing, orbits and output (measured: ~1000 operations)
    work = conn.check_exact_work("derivative", per_component=1000)
    if work > 30_000_000:  # a few seconds or more: say so before starting (about 1e7 a second)
        print(f"rpgeom: curvature: exact work estimated at {work:.2g} operations (about "
              f"{work / 1e7:.0f} s on one core); RPGEOM_MAX_EXACT_WORK bounds it",
              file=sys.stderr, flush=True)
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
    emit(args, data, "\n".join(lines))
