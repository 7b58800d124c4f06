"""The ``rpgeom`` command (thin: parse, call the library, print).

Every subcommand prints human-readable text by default and stable JSON with
``--json``. Bad arguments exit with status 2 and a one-line message, never a traceback.
The subcommands live in :mod:`rpgeom.app.geometry_commands` (``algebras``,
``curvature``) and :mod:`rpgeom.app.system_commands` (the rest); the shared helpers in
:mod:`rpgeom.app.cli_support`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from rpgeom.app import geometry_commands as geo
from rpgeom.app import system_commands as sc
from rpgeom.app.cli_support import UsageError, add_system_arguments
from rpgeom.dynamics.methods import SIMULATE_METHODS

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="rpgeom", description="Riemann–Poisson geometry and "
                                 "metriplectic dynamics")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("algebras", help="list registered Lie algebras")
    p.add_argument("--json", action="store_true")
    p.add_argument("--describe", metavar="NAME", help="centre, derived algebra, coordinate "
                   "ideals, direct summands and semisimplicity of NAME (or NAME:key=value)")
    p.set_defaults(func=geo.cmd_algebras)
    p = sub.add_parser("systems", help="list registered systems")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=sc.cmd_systems)
    p = sub.add_parser("curvature", help="curvature components and identity checks")
    p.add_argument("algebra", nargs="?", help="NAME or NAME:key=value,... (e.g. so:n=4)")
    p.add_argument("--metric", default="euclidean", help="euclidean | killing | diag:a,b,...")
    p.add_argument("--file", help="a TOML system file")
    p.add_argument("--set", action="append", metavar="NAME=VALUE")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=geo.cmd_curvature)
    p = sub.add_parser("bracket", help="metriplectic bracket matrix and equations of motion")
    add_system_arguments(p)
    p.add_argument("--latex", action="store_true", help="print LaTeX (align environments)")
    p.set_defaults(func=sc.cmd_bracket)
    p = sub.add_parser("simulate", help="integrate a system")
    add_system_arguments(p)
    p.add_argument("--z0", required=True, help="initial state a,b,c,...")
    p.add_argument("--t-final", type=float, required=True)
    p.add_argument("--method", default="cvodes", choices=list(SIMULATE_METHODS))
    p.add_argument("--rtol", type=float, default=1e-10)
    p.add_argument("--atol", type=float, default=1e-12)
    p.add_argument("--n-out", type=int, default=1000)
    p.add_argument("--out", help="write the trajectory as CSV")
    p.add_argument("--plot", help="write a PNG of the state components")
    p.add_argument("--allow-indefinite", action="store_true", help=sc.ALLOW_INDEFINITE_HELP)
    p.set_defaults(func=sc.cmd_simulate)
    p = sub.add_parser("stability", help="relaxed equilibrium and linear stability")
    add_system_arguments(p)
    p.add_argument("--z0", help="relax from this state")
    p.add_argument("--equilibrium", help="linearize at this state")
    p.set_defaults(func=sc.cmd_stability)
    p = sub.add_parser("codegen", help="export C code")
    add_system_arguments(p)
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--precision", default="double", choices=["double", "single"])
    p.add_argument("--force", action="store_true", help="overwrite files rpgeom did not write")
    p.add_argument("--allow-indefinite", action="store_true", help=sc.ALLOW_INDEFINITE_HELP)
    p.set_defaults(func=sc.cmd_codegen)
    p = sub.add_parser("map", help="stability-region map of a two-parameter family of states")
    add_system_arguments(p)
    p.add_argument("--family", default="equilibrium",
                   help="a state family of the system (the heavy top: equilibrium, "
                        "a = L3*, b = Gamma3*; tilt_spin, a = tilt, b = L3(0))")
    p.add_argument("--a", required=True, help="LO,HI,N of the first family parameter")
    p.add_argument("--b", required=True, help="LO,HI,N of the second family parameter")
    p.add_argument("--t-final", type=float, default=100.0)
    p.add_argument("--dt", type=float, default=0.02, help="RK4 step")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--stem", default="stability_map")
    p.add_argument("--dask", help="dask scheduler address, or 'local' for a LocalCluster")
    p.add_argument("--allow-indefinite", action="store_true", help=sc.ALLOW_INDEFINITE_HELP)
    p.set_defaults(func=sc.cmd_map)
    p = sub.add_parser("reproduce", help="regenerate the thesis' results")
    p.add_argument("--out", default="rpgeom-results")
    p.add_argument("--t-final", type=float, default=200.0)
    p.add_argument("--n-out", type=int, default=2000)
    p.add_argument("--map-resolution", type=int, default=96,
                   help="cells per side of the stability maps (0: no maps)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=sc.cmd_reproduce)
    p = sub.add_parser("check", help="validate a TOML system file")
    p.add_argument("path")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=sc.cmd_check)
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
