"""What every ``rpgeom`` subcommand shares: argument parsing helpers, building the system,
printing text or JSON, and :class:`UsageError` (one line, exit status 2)."""

from __future__ import annotations

import argparse
import inspect
import json
import math
from collections.abc import Sequence
from typing import Any

from rpgeom.algebras.catalogue import check_number_text
from rpgeom.core.limits import limits

__all__ = ["UsageError", "parse_floats", "parse_number", "parse_range", "parameter_values",
           "system_options", "system_from_args", "emit", "strict_json", "add_system_arguments",
           "output_file", "output_dir", "plain_stem", "check_map_budget", "sample_count",
           "EXIT_INTERRUPTED", "add_json_argument"]

#: Exit status of an interrupted run (Ctrl-C), after writing what is finished, marked partial.
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """A bad argument: reported in one line, exit status 2."""


def parse_number(text: str, what: str, listed: bool = False) -> float:
    """One finite number; refused: empty, longer than ``max_number_text``, not finite.

    ``listed``: the number is a field of a comma-separated list (the message says so).
    """
    try:
        # the one length budget for number text; a float may have any double's exponent
        t = check_number_text(text, what, exact=False)
    except ValueError as err:
        raise UsageError(str(err)) from None
    try:
        value = float(t)
    except ValueError:
        expected = " must be comma-separated numbers" if listed else ""
        raise UsageError(f"{what}{expected}: {t!r} is not a number") from None
    if not math.isfinite(value):
        raise UsageError(f"{what}: {t!r} is not a finite number")
    return value


def parse_floats(text: str, what: str) -> list[float]:
    """Comma-separated finite numbers (``"1,0,4.2"``); an empty field is refused."""
    fields = text.split(",")
    if any(not f.strip() for f in fields):
        raise UsageError(f"{what} must be comma-separated numbers with no empty field, got "
                         f"{_short(text)}")
    return [parse_number(f, what, listed=True) for f in fields]


def _short(text: str, width: int = 60) -> str:
    return repr(text if len(text) <= width else text[: width - 3] + "...")


def parse_range(text: str, what: str) -> Any:
    """``LO,HI,N`` as ``numpy.linspace(LO, HI, N)`` (N an integer >= 1)."""
    import numpy as np

    vals = parse_floats(text, what)
    if len(vals) != 3 or vals[2] < 1 or vals[2] != int(vals[2]) or not vals[1] > vals[0]:
        raise UsageError(f"{what} must be LO,HI,N with LO < HI and an integer N >= 1, got "
                         f"{_short(text)}")
    most = limits().max_grid_cells  # checked before any allocation
    if vals[2] > most:
        raise UsageError(f"{what}: N = {int(vals[2])} exceeds the grid budget "
                         f"({most} cells, RPGEOM_MAX_GRID_CELLS)")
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
        if name in out:
            raise UsageError(f"--set {name} given twice")
        out[name] = parse_number(value, f"--set {name}")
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
    opts: dict[str, Any] = {}
    for name, value in _pairs(getattr(args, "option", None), "--option"):
        if name in opts:
            raise UsageError(f"--option {name} given twice")
        if len(value) > limits().max_number_text:
            raise UsageError(f"--option {name}: value of {len(value)} characters (limit "
                             f"{limits().max_number_text}, RPGEOM_MAX_NUMBER_TEXT)")
        opts[name] = _option_value(value)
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
    entry = systems.REGISTRY.entry(args.system)  # an unknown name: the "did you mean" KeyError
    params = parameter_values(args.set)
    _check_factory_names(entry, [*opts, *params])
    return systems.get(args.system, **opts, **params)


def _check_factory_names(entry: Any, names: Sequence[str]) -> None:
    # refused here, at the input boundary: the registry's TypeError for an unknown keyword
    # is a programming error in library code, and the command reports those as bugs
    if any(p.kind == p.VAR_KEYWORD for p in inspect.signature(entry.factory).parameters.values()):
        return
    accepted = entry.parameters
    for name in names:
        if name not in accepted:
            raise UsageError(f"system {entry.name!r} has no parameter {name!r} "
                             f"(parameters: {', '.join(accepted) or 'none'})")


def strict_json(data: Any) -> tuple[Any, list[str]]:
    """``data`` with every non-finite float replaced by ``None``; also the paths replaced.

    JSON has no NaN or infinity (strict parsers reject Python's ``NaN``/``Infinity``).
    """
    replaced: list[str] = []

    def walk(value: Any, path: str) -> Any:
        if isinstance(value, float) and not math.isfinite(value):
            replaced.append(path or "/")
            return None
        if isinstance(value, dict):
            return {k: walk(v, f"{path}/{k}") for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [walk(v, f"{path}/{i}") for i, v in enumerate(value)]
        return value

    return walk(data, ""), replaced


def emit(args: argparse.Namespace, data: dict[str, Any], text: str) -> None:
    """Print ``data`` as stable, strict JSON with ``--json``, else ``text``.

    Non-finite numbers become ``null``, listed (as JSON pointers) under
    ``"non_finite"``.
    """
    if getattr(args, "json", False):
        clean, replaced = strict_json(data)
        if replaced:
            clean["non_finite"] = replaced
        print(json.dumps(clean, indent=2, sort_keys=True, allow_nan=False, default=str))
    else:
        print(text)


def add_json_argument(p: argparse.ArgumentParser) -> None:
    """``--json``: strict JSON on stdout instead of text."""
    p.add_argument("--json", action="store_true",
                   help="print machine-readable JSON instead of text (default: text)")


def add_system_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments naming a system: ``SYSTEM``, ``--file``, ``--set``, ``--option``."""
    p.add_argument("system", nargs="?", help="registered system name (see 'rpgeom systems')")
    p.add_argument("--file", help="a TOML system file instead of a registered name "
                   "(see docs/tutorial_system_file.rst)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="parameter value, a finite number; repeatable (default: the "
                        "system's own values)")
    p.add_argument("--option", action="append", metavar="NAME=VALUE",
                   help="option of the system's factory (e.g. entropy=log; see "
                        "'rpgeom systems'); repeatable (default: the factory's defaults)")
    p.add_argument("--entropy", metavar="KIND",
                   help="shorthand for --option entropy=KIND (default: the system's entropy)")
    add_json_argument(p)


def output_file(path: str | None, flag: str) -> str | None:
    """``path`` of an output file if it can be written safely (checked before any work).

    Refused in one line: an empty path, a directory, a symbolic link, a device or other
    non-regular file, a parent that is missing or not a directory
    (:func:`rpgeom.core.files.check_output_path`).
    """
    if path is None:
        return None
    from rpgeom.core.files import OutputPathError, check_output_path

    try:
        check_output_path(path)
    except OutputPathError as exc:
        raise UsageError(f"{flag} {exc}") from None
    return path


def output_dir(path: str, flag: str, names: Sequence[str] = ()) -> str:
    """``path`` of an output directory that ``names`` will be written into, checked before
    the run (:func:`rpgeom.core.files.check_output_dir`: nothing is computed or created for
    a path that would be refused at the end)."""
    from rpgeom.core.files import OutputPathError, check_output_dir

    if not path:
        raise UsageError(f"{flag}: empty output directory")
    try:
        check_output_dir(path, names)
    except OutputPathError as err:
        raise UsageError(f"{flag} {err}") from None
    return path


def plain_stem(stem: str, flag: str = "--stem") -> str:
    """A file name stem inside the output directory: not empty, no ``/``, not ``.``/``..``,
    not hidden, no control characters."""
    if (not stem or "/" in stem or "\\" in stem or stem in (".", "..")
            or stem.startswith(".") or not stem.isprintable() or len(stem) > 200):
        raise UsageError(f"{flag} must be a plain file name (no '/', not empty, not starting "
                         f"with '.'), got {_short(stem)}")
    return stem


def check_map_budget(cells_a: int, cells_b: int, t_final: float, dt: float) -> None:
    """Refuse a map whose grid (``cells_a x cells_b`` > ``max_grid_cells``) or step count
    (``t_final / dt`` > ``max_steps``) exceeds its budget, before anything is allocated."""
    lim = limits()
    if not (math.isfinite(t_final) and t_final > 0):
        raise UsageError(f"--t-final must be a finite number > 0, got {t_final}")
    if not (math.isfinite(dt) and dt > 0):
        raise UsageError(f"--dt must be a finite number > 0, got {dt}")
    if cells_a * cells_b > lim.max_grid_cells:
        raise UsageError(f"a grid of {cells_a} x {cells_b} cells exceeds the budget of "
                         f"{lim.max_grid_cells} cells (RPGEOM_MAX_GRID_CELLS)")
    steps = t_final / dt
    if steps > lim.max_steps:
        raise UsageError(f"--t-final / --dt = {steps:.3g} steps per cell exceeds the budget of "
                         f"{lim.max_steps} (RPGEOM_MAX_STEPS)")


def sample_count(text: str) -> int:
    """``--n-out``: an integer from 2 to ``max_samples`` (an argparse ``type``)."""
    lim = limits()
    if len(text.strip()) > lim.max_number_text:
        raise argparse.ArgumentTypeError(f"a number of {len(text.strip())} characters")
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{_short(text)} is not an integer") from None
    if not 2 <= n <= lim.max_samples:
        raise argparse.ArgumentTypeError(f"{n} is not between 2 and {lim.max_samples} "
                                         "(RPGEOM_MAX_SAMPLES)")
    return n
