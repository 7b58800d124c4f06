"""The ``rpgeom`` command (thin: parse, call the library, print).

Every subcommand prints human-readable text by default and stable, strict JSON with
``--json``. Exit status: 0 success; 1 a result that is not a success (a simulation that
did not complete, a relaxation that did not converge); 2 a refused input, in exactly one
line on stderr naming the problem (never a traceback); 70 an internal error (a bug in
rpgeom, e.g. a ``TypeError`` from library code: a short request for a bug report, then the
traceback); 128 + the signal number when interrupted (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP:
see :mod:`rpgeom.app.signals`), after writing whatever is finished, marked as partial; 141
when the output pipe is closed.
The subcommands live in :mod:`rpgeom.app.geometry_commands` (``algebras``, ``curvature``) and
:mod:`rpgeom.app.system_commands` (the rest); the shared helpers in
:mod:`rpgeom.app.cli_support`.
"""

from __future__ import annotations

import argparse
import re
import sys
import traceback
import warnings
from collections.abc import Sequence
from typing import Any, NoReturn

from rpgeom.app import certify_command
from rpgeom.app import geometry_commands as geo
from rpgeom.app import system_commands as sc
from rpgeom.app.cli_support import (
    EXIT_INTERRUPTED,
    UsageError,
    add_json_argument,
    add_system_arguments,
    sample_count,
)
from rpgeom.app.euler2d_command import add_euler2d_command
from rpgeom.app.signals import (
    interrupt_message,
    interrupted_status,
    quiet_broken_pipe,
    wall_budget,
)
from rpgeom.compile.target import TARGETS
from rpgeom.core.interrupts import interrupted_by_signal
from rpgeom.core.limits import LimitsError, limits
from rpgeom.dynamics.solvers import DEFAULT_SOLVER, SOLVERS

__all__ = ["main", "build_parser", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INTERNAL",
           "EXIT_INTERRUPTED"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
#: An internal error: an exception no input check raises (a ``TypeError`` from library code,
#: an ``AttributeError``, ...) is a bug in rpgeom, not a refused input. 70 is sysexits.h's
#: EX_SOFTWARE, distinct from 1 (a result that is not a success) and 2 (refused input).
EXIT_INTERNAL = 70

#: Options whose value is a number or a comma-separated list of numbers: a value that
#: starts with ``-`` (``--z0 -1,0,4.2``, ``--a -inf,1,3``) is taken as the value.
_NUMERIC_OPTIONS = frozenset({"--z0", "--equilibrium", "--a", "--b", "--t-final", "--dt",
                              "--rtol", "--atol", "--n-out", "--map-resolution", "--metric"})
_NEGATIVE_VALUE = re.compile(r"-(?:[0-9.]|inf|nan)", re.IGNORECASE)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr, exit status 2."""

    def error(self, message: str) -> NoReturn:
        text = " ".join(message.split())
        self.exit(EXIT_USAGE, f"{self.prog}: error: {text} (see '{self.prog} --help')\n")


def _version() -> str:
    from rpgeom import __version__

    return f"rpgeom {__version__}"


def _add_geometry(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("algebras", help="list registered Lie algebras")
    add_json_argument(p)
    p.add_argument("--describe", metavar="NAME", help="centre, derived algebra, coordinate "
                   "ideals, direct summands and semisimplicity of NAME (or NAME:key=value)")
    p.set_defaults(func=geo.cmd_algebras)
    p = sub.add_parser("systems", help="list registered systems")
    add_json_argument(p)
    p.set_defaults(func=sc.cmd_systems)
    p = sub.add_parser("curvature", help="curvature components and identity checks")
    p.add_argument("algebra", nargs="?", help="NAME or NAME:key=value,... (e.g. so:n=4)")
    p.add_argument("--metric", default="euclidean", help="the metric on the dual of the "
                   "algebra: euclidean | killing | diag:a,b,... with exact entries "
                   "(default: %(default)s)")
    p.add_argument("--file", help="a TOML system file (its algebra and metric) instead of "
                   "ALGEBRA")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="parameter value of the --file system; repeatable (default: the "
                        "file's values)")
    add_json_argument(p)
    p.set_defaults(func=geo.cmd_curvature)


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bracket", help="metriplectic bracket matrix and equations of motion")
    add_system_arguments(p)
    p.add_argument("--latex", action="store_true",
                   help="print LaTeX (align environments) instead of text (default: text)")
    p.set_defaults(func=sc.cmd_bracket)
    p = sub.add_parser("simulate", help="integrate a system")
    add_system_arguments(p)
    p.add_argument("--z0", required=True, metavar="A,B,...",
                   help="initial state, one number per state component (required; a "
                        "negative first value is fine: --z0 -1,0,2)")
    p.add_argument("--t-final", type=float, required=True, metavar="T",
                   help="integrate from t = 0 to T (required)")
    p.add_argument("--method", default=DEFAULT_SOLVER, choices=list(SOLVERS),
                   help="integration method, a solver of rpgeom.dynamics.solvers "
                        "(default: %(default)s)")
    p.add_argument("--rtol", type=float, default=1e-10,
                   help="relative tolerance of adaptive methods (default: %(default)g)")
    p.add_argument("--atol", type=float, default=1e-12,
                   help="absolute tolerance of adaptive methods (default: %(default)g)")
    p.add_argument("--n-out", type=sample_count, default=1000, metavar="N",
                   help="number of output samples, evenly spaced in t (default: %(default)s)")
    p.add_argument("--out", metavar="FILE.csv",
                   help="also write the trajectory as CSV to this file (default: none)")
    p.add_argument("--plot", metavar="FILE.png",
                   help="also write a PNG of the state components (default: none)")
    p.add_argument("--allow-indefinite", action="store_true", help=sc.ALLOW_INDEFINITE_HELP)
    p.set_defaults(func=sc.cmd_simulate)
    p = sub.add_parser("stability", help="relaxed equilibrium and linear stability")
    add_system_arguments(p)
    p.add_argument("--z0", metavar="A,B,...",
                   help="relax to an equilibrium from this state (give this or --equilibrium)")
    p.add_argument("--equilibrium", metavar="A,B,...",
                   help="linearize at this state (give this or --z0)")
    p.add_argument("--allow-indefinite", action="store_true", help=sc.ALLOW_INDEFINITE_HELP)
    p.set_defaults(func=sc.cmd_stability)
    certify_command.extend_stability(p)  # --certify, --basin-z0


def _add_codegen(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("codegen", help="export C code")
    add_system_arguments(p)
    p.add_argument("--out", required=True, help="output directory (required; created if "
                   "missing)")
    p.add_argument("--target", default="host", choices=sorted(TARGETS),
                   help="machine the C is for: host (double, run-time parameters) or "
                        "cortex-m4f (float, parameters baked in) (default: %(default)s)")
    p.add_argument("--precision", default=None, choices=["double", "single"],
                   help="C floating-point type of the generated code (default: the "
                        "target's)")
    p.add_argument("--bake", action=argparse.BooleanOptionalAction, default=None,
                   help="compile the parameter values in as constants, reciprocals "
                        "precomputed (default: the target's; cortex-m4f bakes)")
    p.add_argument("--force", action="store_true", help="overwrite files rpgeom did not write")
    p.add_argument("--allow-indefinite", action="store_true", help=sc.ALLOW_INDEFINITE_HELP)
    p.set_defaults(func=sc.cmd_codegen)


def _add_map(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("map", help="stability-region map of a two-parameter family of states")
    add_system_arguments(p)
    p.add_argument("--family", default="equilibrium",
                   help="a state family of the system (the heavy top: equilibrium, "
                        "a = L3*, b = Gamma3*; tilt_spin, a = tilt, b = L3(0)) "
                        "(default: %(default)s)")
    p.add_argument("--a", required=True, metavar="LO,HI,N",
                   help="N values from LO to HI of the first family parameter (required)")
    p.add_argument("--b", required=True, metavar="LO,HI,N",
                   help="N values from LO to HI of the second family parameter (required)")
    p.add_argument("--t-final", type=float, default=100.0, metavar="T",
                   help="integrate every cell to this time (default: %(default)s)")
    p.add_argument("--dt", type=float, default=0.02,
                   help="fixed RK4 step (default: %(default)s)")
    p.add_argument("--out", required=True, help="output directory (required)")
    p.add_argument("--stem", default="stability_map",
                   help="file name stem of the outputs inside --out: a plain name, no '/' "
                        "(default: %(default)s)")
    p.add_argument("--dask", help="dask scheduler address, or 'local' for a LocalCluster "
                   "(default: run in this process)")
    p.add_argument("--allow-indefinite", action="store_true", help=sc.ALLOW_INDEFINITE_HELP)
    p.set_defaults(func=sc.cmd_map)
    certify_command.extend_map(p)  # --certify


def _add_reproduce(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("reproduce", help="regenerate the thesis' results")
    p.add_argument("--out", default="rpgeom-results",
                   help="output directory of the report and figures (default: %(default)s)")
    p.add_argument("--t-final", type=float, default=200.0, metavar="T",
                   help="integration time of the figures' runs (default: %(default)s)")
    p.add_argument("--n-out", type=sample_count, default=2000, metavar="N",
                   help="output samples per run (default: %(default)s)")
    p.add_argument("--map-resolution", type=int, default=96, metavar="N",
                   help="cells per side of the stability maps, 0 for no maps "
                        "(default: %(default)s)")
    add_json_argument(p)
    p.set_defaults(func=sc.cmd_reproduce)
    p = sub.add_parser("check", help="validate a TOML system file")
    p.add_argument("path", help="the system file (a regular file)")
    add_json_argument(p)
    p.set_defaults(func=sc.cmd_check)


def build_parser() -> argparse.ArgumentParser:
    """The parser of the ``rpgeom`` command and its subcommands."""
    ap = _Parser(prog="rpgeom", description="Riemann–Poisson geometry and metriplectic "
                 "dynamics. Exit status: 0 success, 1 a result that is not a success, 2 a "
                 "refused input (one line on stderr), 70 an internal error (a bug: please "
                 "report it), 130 interrupted.")
    ap.add_argument("--version", action="version", version=_version(),
                    help="print the version and exit")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_geometry(sub)
    _add_simulate(sub)
    _add_codegen(sub)
    _add_map(sub)
    _add_reproduce(sub)
    add_euler2d_command(sub)
    return ap


def join_negative_values(argv: Sequence[str]) -> list[str]:
    """``["--z0", "-1,0"]`` -> ``["--z0=-1,0"]`` for the numeric options (argparse would
    take ``-1,0`` for an option)."""
    out: list[str] = []
    it = iter(range(len(argv)))
    for i in it:
        arg = argv[i]
        if (arg in _NUMERIC_OPTIONS and i + 1 < len(argv)
                and _NEGATIVE_VALUE.match(argv[i + 1])):
            out.append(f"{arg}={argv[i + 1]}")
            next(it, None)
        else:
            out.append(arg)
    return out


def _one_line(err: BaseException) -> str:
    msg = err.args[0] if isinstance(err, KeyError) and err.args else str(err)
    msg = " ".join(str(msg).split()) or type(err).__name__
    return msg if len(msg) <= 500 else msg[:497] + "..."


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    try:
        limits()  # the environment's limits, read once: a bad RPGEOM_* variable stops here
    except LimitsError as err:
        print(f"rpgeom: error: {_one_line(err)}", file=sys.stderr)
        return EXIT_USAGE
    parser = build_parser()
    args = parser.parse_args(join_negative_values(sys.argv[1:] if argv is None else argv))
    try:
        with warnings.catch_warnings(), wall_budget(limits().max_wall_seconds):
            # the command's policy, whatever filters the caller set: a library warning is one
            # line on stderr (shown once), never an exception in place of the result
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning  # restored when the block ends
            args.func(args)
    except KeyboardInterrupt:  # SIGINT, and SIGTERM/SIGHUP/SIGALRM through rpgeom.app.signals
        print(interrupt_message(), file=sys.stderr)
        return interrupted_status()
    except BrokenPipeError:  # `rpgeom systems --json | head`: the reader is gone, say nothing
        return quiet_broken_pipe()
    except UsageError as err:
        print(f"rpgeom: error: {_one_line(err)}", file=sys.stderr)
        return EXIT_USAGE
    except (ValueError, KeyError, OSError, ArithmeticError) as err:
        print(f"rpgeom: error: {_one_line(err)}", file=sys.stderr)
        return EXIT_USAGE
    except RecursionError:
        print("rpgeom: error: input nested too deeply", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError:
        print("rpgeom: error: out of memory (the input exceeds what this machine can hold; "
              "see the budgets in docs/validation.rst)", file=sys.stderr)
        return EXIT_USAGE
    except Exception as err:  # every input check raises one of the above: anything else is a bug
        if interrupted_by_signal(err):  # an interrupt surfacing from inside compiled code
            print(interrupt_message(), file=sys.stderr)
            return interrupted_status()
        _report_internal_error()
        return EXIT_INTERNAL
    return EXIT_OK


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: Any = None, line: str | None = None) -> None:
    """A library warning (e.g. the gate's AdmissibilityWarning) as one line on stderr."""
    print(f"rpgeom: warning: {' '.join(str(message).split())}", file=sys.stderr)


def _report_internal_error() -> None:
    # a TypeError (or any exception no input check raises) from library code is a bug; saying
    # "error: <message>" with exit 2 would blame the input and hide it
    print("rpgeom: internal error (a bug in rpgeom, not a problem with your input); please "
          "report it with the command line and the traceback below", file=sys.stderr)
    traceback.print_exc(file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
