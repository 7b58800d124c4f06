"""The ``rpgeom`` console script's entry point.

Signal handling (:mod:`rpgeom.app.signals`) is installed first, then the command line
interface is imported: importing sympy and CasADi takes about a second, and a SIGINT or
SIGTERM in that second is an interrupted command (exit 130/143, one line, no traceback)
like one that comes later.

When the command is done, :func:`run` blocks the interrupt signals, flushes the standard
streams and ends the process with ``os._exit``: everything the command writes is written
(atomically) before ``main`` returns, and the interpreter's own shutdown -- which restores
the default signal dispositions, so a SIGTERM landing in it killed the process, and which
once aborted with "PyThreadState_Get ... finalizing" after an interrupt (a thread of a
C extension calling in) -- has nothing left to do for the command.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from rpgeom.app import signals

__all__ = ["main", "run"]


def _shadowing_directory() -> str | None:
    """The directory Python took for the package ``rpgeom`` when it is not this one.

    ``python -m rpgeom`` puts the current directory first on ``sys.path``; a directory named
    ``rpgeom`` there without an ``__init__.py`` (a git checkout of the project) becomes a
    namespace package that hides the installed one's top-level names."""
    package = sys.modules.get("rpgeom")
    mine = Path(__file__).resolve().parents[1]
    where = getattr(package, "__file__", None)
    if where is not None and Path(where).resolve().parent == mine:
        return None
    paths = list(getattr(package, "__path__", []))
    return str(paths[0]) if paths else "?"


def main(argv: Sequence[str] | None = None) -> int:
    """Install the signal handlers, import the CLI and run ``argv``; return the exit status."""
    signals.install()
    shadow = _shadowing_directory()
    if shadow is not None:
        print(f"rpgeom: error: the directory {shadow} shadows the installed rpgeom package "
              "(a checkout named 'rpgeom' in the current directory?); run from another "
              "directory", file=sys.stderr)
        return 2
    try:
        from rpgeom.app.cli import main as run_cli
    except KeyboardInterrupt:
        print("rpgeom: interrupted", file=sys.stderr)
        return signals.interrupted_status()
    status = run_cli(argv)
    try:
        sys.stdout.flush()  # here, not in the interpreter's shutdown, where it cannot be caught
    except BrokenPipeError:
        return signals.quiet_broken_pipe()
    return status


def run() -> NoReturn:
    """The console script: :func:`main`, then a prompt exit (see the module docstring)."""
    status = main()
    signals.block()  # from here on a signal changes nothing: the command has finished
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe or stream: nothing more can be said
            pass
    os._exit(status)
