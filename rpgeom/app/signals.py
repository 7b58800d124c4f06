"""Signals of the ``rpgeom`` command: SIGTERM and SIGHUP are handled like SIGINT.

Python turns SIGINT into :class:`KeyboardInterrupt`; every long run (a batch, a map, the
reproduction) catches it, keeps what is finished, writes it marked as partial and removes
its temporary files. :func:`install` makes SIGTERM (``kill``, a job scheduler's stop) and
SIGHUP (a closed terminal) raise :class:`Interrupted`, a ``KeyboardInterrupt``, so they take
the same path instead of killing the process between a temporary file and its rename.

The exit status of an interrupted command is ``128 + signal number``, as a shell reports a
signal death: 130 (SIGINT), 143 (SIGTERM), 129 (SIGHUP), and 142 (SIGALRM) when the
command's wall-clock budget ``RPGEOM_MAX_WALL_SECONDS`` runs out (:func:`wall_budget`).
A closed output pipe
(``rpgeom systems --json | head``) is a quiet exit with 141 (``128 + SIGPIPE``).

Only the command installs handlers (:func:`rpgeom.app.console.main`); the library never
changes a process's signal disposition. This module imports nothing but the standard
library, so the handlers are in place before rpgeom's heavy imports start.
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

__all__ = ["Interrupted", "install", "interrupted_status", "quiet_broken_pipe",
           "EXIT_BROKEN_PIPE", "wall_budget", "interrupt_message", "block"]

#: Exit status after a closed output pipe: 128 + SIGPIPE (13).
EXIT_BROKEN_PIPE = 128 + 13

_received: list[int] = []
_budget: list[int] = []


class Interrupted(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised where SIGINT would raise :class:`KeyboardInterrupt`."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"{signal.Signals(signum).name} received")
        self.signum = signum


def _raise(signum: int, frame: FrameType | None) -> None:
    _received.append(signum)
    raise Interrupted(signum)


def _note_sigint(signum: int, frame: FrameType | None) -> None:
    _received.append(signum)
    raise KeyboardInterrupt


def install() -> None:
    """Make SIGINT, SIGTERM and SIGHUP raise in the main thread (recording which came)."""
    signal.signal(signal.SIGINT, _note_sigint)
    for name in ("SIGTERM", "SIGHUP"):  # SIGHUP does not exist on Windows
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), _raise)


@contextmanager
def wall_budget(seconds: int) -> Iterator[None]:
    """Stop the block after ``seconds`` of wall-clock time (0: never), by SIGALRM, which
    takes SIGINT's path: long runs keep and write what is finished, marked partial, and the
    command exits 142 (128 + SIGALRM) with one line naming the budget. The timer and the
    handler are restored when the block ends (``main`` may run in a longer process)."""
    if not (seconds > 0 and hasattr(signal, "setitimer")):
        yield
        return
    previous = signal.signal(signal.SIGALRM, _raise)
    _budget.append(seconds)
    signal.setitimer(signal.ITIMER_REAL, float(seconds))
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


def interrupt_message() -> str:
    """The one line an interrupted command prints."""
    if _received and hasattr(signal, "SIGALRM") and _received[0] == signal.SIGALRM:
        return (f"rpgeom: stopped: the wall-clock budget of {_budget[-1]} s ran out "
                "(RPGEOM_MAX_WALL_SECONDS); what was finished is written, marked partial")
    return "rpgeom: interrupted"


def block() -> None:
    """Block SIGINT, SIGTERM, SIGHUP and SIGALRM in this thread (a finished command)."""
    if hasattr(signal, "pthread_sigmask"):
        names = ("SIGINT", "SIGTERM", "SIGHUP", "SIGALRM")
        signal.pthread_sigmask(signal.SIG_BLOCK,
                               {getattr(signal, n) for n in names if hasattr(signal, n)})


def interrupted_status() -> int:
    """The exit status of an interrupted command: 128 + the first signal received."""
    return 128 + (_received[0] if _received else signal.SIGINT)


def quiet_broken_pipe() -> int:
    """After a closed output pipe: point stdout at /dev/null (so the interpreter's final
    flush cannot fail again and print a traceback) and return :data:`EXIT_BROKEN_PIPE`."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout without a file descriptor (a test's capture)
        pass
    return EXIT_BROKEN_PIPE
