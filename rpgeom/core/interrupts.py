"""Interrupts held across a call into compiled code and replayed after it.

A Python signal handler runs between bytecodes. When CasADi's C++ calls back into Python
(a SWIG wrapper's ``__array__`` while numpy converts a result, for instance) and the
handler raises there, the C++ side does not propagate the exception: it surfaces later as a
``SystemError: ... returned a result with an exception set`` and the interrupt is lost
(a long batch would then fail as a bug instead of keeping its finished chunks).
:func:`held_interrupts` records SIGINT, SIGTERM and SIGHUP during such a block and, once it
is over, replays the first one to the handler that was in place: whatever that handler does
(raise ``KeyboardInterrupt``, or the default action of SIGTERM) happens at a safe point. The
delay is one block (one chunk of a batch: milliseconds to a second).

Only the main thread can set handlers; elsewhere the block runs unchanged.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

__all__ = ["held_interrupts", "INTERRUPT_SIGNALS", "interrupted_by_signal"]

#: The signals a long run treats as a request to stop (SIGALRM: the command's wall-clock
#: budget; SIGHUP and SIGALRM do not exist on Windows).
INTERRUPT_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGALRM")
                          if hasattr(signal, n))


@contextmanager
def held_interrupts() -> Iterator[None]:
    """Run the block with interrupts recorded, not delivered; replay the first one after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        pending.append(signum)

    previous = {sig: signal.signal(sig, hold) for sig in INTERRUPT_SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if pending:
            _replay(pending[0], previous[pending[0]])


def _replay(signum: int, handler: Any) -> None:
    if callable(handler):  # Python's default_int_handler raises KeyboardInterrupt
        handler(signum, None)
    elif handler == signal.SIG_DFL:  # e.g. SIGTERM with no handler: terminate, as it would have
        signal.raise_signal(signum)
    # SIG_IGN, or None (a handler not set from Python): the signal is ignored, as it would be


def interrupted_by_signal(err: BaseException) -> bool:
    """Whether ``err`` is, or was raised while handling, a ``KeyboardInterrupt`` (an
    interrupt that surfaced as another exception from inside compiled code)."""
    seen: set[int] = set()
    e: BaseException | None = err
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False
