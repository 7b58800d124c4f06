"""The ``rpgeom`` console script's entry point.

Signal handling (:mod:`rpgeom.app.signals`) is installed first, then the command line
interface is imported: importing sympy and CasADi takes about a second, and a SIGINT or
SIGTERM in that second is an interrupted command (exit 130/143, one line, no traceback)
like one that comes later.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from rpgeom.app import signals

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Install the signal handlers, import the CLI and run ``argv``; return the exit status."""
    signals.install()
    try:
        from rpgeom.app.cli import main as run
    except KeyboardInterrupt:
        print("rpgeom: interrupted", file=sys.stderr)
        return signals.interrupted_status()
    status = run(argv)
    try:
        sys.stdout.flush()  # here, not in the interpreter's shutdown, where it cannot be caught
    except BrokenPipeError:
        return signals.quiet_broken_pipe()
    return status
