"""``rpgeom stability SYSTEM --certify``: the energy–Casimir certificate on the command line.

With ``--certify`` the ``stability`` command prints the verdict of
:func:`rpgeom.dynamics.certificate.certify` at ``--equilibrium`` (exact: the numbers are read
as the decimals they are written as) or at the state relaxed from ``--z0`` (then solved only
within the tolerance, and said so): stable / unstable / undecided, the multipliers, the
projected Hessian's verdict and the witness direction; ``--json`` gives
:meth:`Certificate.to_json <rpgeom.dynamics.certificate.Certificate.to_json>`.
``--basin-z0 A,B,...`` adds the certified basin of the equilibrium on its level set
(:mod:`rpgeom.dynamics.basin`) and whether that state is certified to relax to it.
Without ``--certify`` the command is the linear-stability one, unchanged.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

from rpgeom.app.cli_support import UsageError, emit, parse_floats, system_from_args

__all__ = ["extend_stability", "extend_map", "cmd_certify", "cmd_certified_map"]


def extend_stability(p: argparse.ArgumentParser) -> None:
    """Add ``--certify`` and ``--basin-z0`` to the ``stability`` parser ``p`` (whose default
    ``func`` stays the command without ``--certify``)."""
    p.add_argument("--certify", action="store_true",
                   help="certify nonlinear stability (energy–Casimir test: verdict, "
                        "multipliers, witness) instead of the linear classification")
    p.add_argument("--basin-z0", metavar="A,B,...",
                   help="with --certify: also compute the certified basin on the level set of "
                        "the equilibrium and say whether this state is certified to relax to it")
    plain: Callable[[argparse.Namespace], None] = p.get_default("func")

    def dispatch(args: argparse.Namespace) -> None:
        if args.certify:
            cmd_certify(args)
        elif args.basin_z0:
            raise UsageError("--basin-z0 needs --certify")
        else:
            plain(args)
    p.set_defaults(func=dispatch)


def extend_map(p: argparse.ArgumentParser) -> None:
    """Add ``--certify`` to the ``map`` parser ``p``: the map, then its certified layer
    (:mod:`rpgeom.app.certified_map`) in the summary and the JSON."""
    p.add_argument("--certify", action="store_true",
                   help="also certify every cell (exact energy–Casimir criterion of the "
                        "family) and count contradictions with the sampled stability")
    plain: Callable[[argparse.Namespace], None] = p.get_default("func")
    p.set_defaults(func=lambda args: cmd_certified_map(args) if args.certify else plain(args))


def cmd_certified_map(args: argparse.Namespace) -> None:
    """``rpgeom map --certify``: the map of ``cmd_map`` and the certified cells."""
    from rpgeom.app.certified_map import certify_cells
    from rpgeom.app.cli_support import check_map_budget, output_dir, parse_range, plain_stem
    from rpgeom.app.stability_map import stability_map
    from rpgeom.dynamics.gate import admit_run

    s = system_from_args(args)
    admit_run(s, "map", args.allow_indefinite)
    ga, gb = parse_range(args.a, "--a"), parse_range(args.b, "--b")
    output_dir(args.out, "--out"), plain_stem(args.stem)
    check_map_budget(len(ga), len(gb), args.t_final, args.dt)
    extra = {"dask": args.dask} if args.dask else {}
    smap = stability_map(s, args.family, ga, gb, args.t_final, dt=args.dt,
                         allow_indefinite=args.allow_indefinite, **extra)
    try:
        cells = certify_cells(s, smap)
    except ValueError as exc:
        raise UsageError(f"{s.name}: --certify: {exc}") from None
    paths = smap.save(args.out, args.stem)
    data = {"system": s.name, "family": args.family, "shape": list(smap.shape),
            "fractions": smap.fractions(), "files": [str(p) for p in paths],
            "certified": {w: int((cells.verdict == w).sum())
                          for w in ("stable", "unstable", "undecided")},
            "contradictions": int(cells.contradictions.sum()),
            "criterion": cells.criterion.latex(), "summary": smap.summary() + cells.summary()}
    emit(args, data, smap.summary() + cells.summary()
         + "\n".join(f"wrote {p}" for p in paths))


def cmd_certify(args: argparse.Namespace) -> None:
    """Print the certificate (and, with ``--basin-z0``, the basin membership)."""
    s = system_from_args(args)
    if bool(args.z0) == bool(args.equilibrium):
        raise UsageError("give exactly one of --z0 (relax from it) or --equilibrium")
    if args.z0:
        eq = s.relax(parse_floats(args.z0, "--z0"), allow_indefinite=args.allow_indefinite)
        if not eq.converged:
            raise UsageError(f"{s.name}: no equilibrium reached from --z0: {eq.message}")
        z: list[Any] = [float(v) for v in eq.z]
    else:
        z = [x.strip() for x in args.equilibrium.split(",")]
        parse_floats(args.equilibrium, "--equilibrium")  # the usual error for a bad number
    try:
        cert = s.certify(z)
    except ValueError as exc:
        raise UsageError(f"{s.name}: cannot certify: {exc}") from None
    data = cert.to_json()
    text = [cert.summary()]
    if args.basin_z0:
        data["basin"], line = _basin(s, z, parse_floats(args.basin_z0, "--basin-z0"))
        text.append(line)
    emit(args, data, "\n".join(text))


def _basin(s: Any, z: list[Any], z0: list[float]) -> tuple[dict[str, Any], str]:
    try:
        b = s.basin(z)
    except ValueError as exc:
        return {"certified": False, "reason": str(exc)}, f"basin: not computed: {exc}"
    member = b.contains(z0)
    data = {"S_crit": b.s_crit, "p_crit": str(b.p_crit), "levels": {
        k: str(v) for k, v in b.levels.items()}, "certified": member.certified,
        "reason": member.reason}
    word = "certified to relax to z*" if member.certified else "not certified"
    return data, f"{b.summary()}\nz0: {word}: {member.reason}"
