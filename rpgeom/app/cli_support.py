"""What every ``rpgeom`` subcommand shares: argument parsing helpers, building the system,
printing text or JSON, and :class:`UsageError` (one line, exit status 2)."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from typing import Any

__all__ = ["UsageError", "parse_floats", "parse_range", "parameter_values", "system_options",
           "system_from_args", "emit", "add_system_arguments"]


class UsageError(Exception):
    """A bad argument: reported in one line, exit status 2."""


def parse_floats(text: str, what: str) -> list[float]:
    """Comma-separated finite numbers (``"1,0,4.2"``)."""
    try:
        vals = [float(x) for x in text.split(",") if x.strip() != ""]
    except ValueError:
        raise UsageError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise UsageError(f"{what} must be finite numbers, got {text!r}")
    return vals


def parse_range(text: str, what: str) -> Any:
    """``LO,HI,N`` as ``numpy.linspace(LO, HI, N)``."""
    import numpy as np

    vals = parse_floats(text, what)
    if len(vals) != 3 or vals[2] < 1 or vals[2] != int(vals[2]) or not vals[1] > vals[0]:
        raise UsageError(f"{what} must be LO,HI,N with LO < HI and an integer N >= 1, got {text!r}")
    return np.linspace(vals[0], vals[1], int(vals[2]))


def _pairs(items: Sequence[str] | None, flag: str) -> list[tuple[str, str]]:
    out = []
    for item in items or []:
        name, eq, value = item.partition("=")
        if not eq or not name.strip():
            raise UsageError(f"{flag} expects NAME=VALUE, got {item!r}")
        out.append((name.strip(), value.strip()))
    return out


def parameter_values(items: Sequence[str] | None) -> dict[str, float]:
    """``--set NAME=VALUE`` (repeatable): parameter values, numbers only."""
    out: dict[str, float] = {}
    for name, value in _pairs(items, "--set"):
        try:
            out[name] = float(value)
        except ValueError:
            raise UsageError(f"--set {name}: {value!r} is not a number") from None
    return out


def _option_value(text: str) -> Any:
    # integers stay integers (e.g. a dimension), then floats, booleans, else the string
    for convert in (int, float):
        try:
            return convert(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def system_options(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword options of the system factory: ``--option NAME=VALUE`` and ``--entropy``.

    Values are read as an int, a float, ``true``/``false``, or else a string.
    """
    opts = {name: _option_value(value) for name, value in
            _pairs(getattr(args, "option", None), "--option")}
    if getattr(args, "entropy", None):
        if "entropy" in opts and opts["entropy"] != args.entropy:
            raise UsageError("--entropy and --option entropy=... disagree")
        opts["entropy"] = args.entropy
    return opts


def system_from_args(args: argparse.Namespace) -> Any:
    """The system of a subcommand: a registered name with options, or ``--file``."""
    from rpgeom import systems

    opts = system_options(args)
    if getattr(args, "file", None):
        from rpgeom.io.system_file import load_system

        if opts:
            raise UsageError("--option/--entropy apply to registered systems, not to --file")
        return load_system(args.file).with_parameters(**parameter_values(args.set))
    if not args.system:
        raise UsageError("give a system name (see 'rpgeom systems') or --file")
    if args.system not in systems.names():
        systems.REGISTRY.entry(args.system)  # raises the "did you mean" KeyError
    return systems.get(args.system, **opts, **parameter_values(args.set))


def emit(args: argparse.Namespace, data: dict[str, Any], text: str) -> None:
    """Print ``data`` as stable JSON with ``--json``, else ``text``."""
    if getattr(args, "json", False):
        print(json.dumps(data, indent=2, sort_keys=True))
    else:
        print(text)


def add_system_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments naming a system: ``SYSTEM``, ``--file``, ``--set``, ``--option``."""
    p.add_argument("system", nargs="?", help="registered system name (see 'rpgeom systems')")
    p.add_argument("--file", help="a TOML system file instead of a registered name")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="parameter value")
    p.add_argument("--option", action="append", metavar="NAME=VALUE",
                   help="option of the system's factory (e.g. entropy=log; see "
                        "'rpgeom systems'); repeatable")
    p.add_argument("--entropy", metavar="KIND",
                   help="shorthand for --option entropy=KIND")
    p.add_argument("--json", action="store_true", help="machine-readable output")
