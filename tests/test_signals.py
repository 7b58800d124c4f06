"""Interrupts held across compiled code (rpgeom.core.interrupts) and the command's signal
handling (rpgeom.app.signals)."""

from __future__ import annotations

import os
import signal

import pytest

from rpgeom.app import signals
from rpgeom.core.interrupts import held_interrupts, interrupted_by_signal


def test_an_interrupt_inside_the_block_is_delivered_after_it():
    # Python's own SIGINT handler (a test worker process may have set SIGINT aside)
    saved = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        reached_end = False
        with pytest.raises(KeyboardInterrupt):
            with held_interrupts():
                os.kill(os.getpid(), signal.SIGINT)
                for _ in range(1000):  # bytecodes run: an undeferred handler would fire here
                    pass
                reached_end = True
        assert reached_end
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    finally:
        signal.signal(signal.SIGINT, saved)


def test_the_command_handlers_turn_sigterm_into_an_interrupt_with_its_status():
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    signals._received.clear()
    try:
        signals.install()
        with pytest.raises(signals.Interrupted) as info:
            with held_interrupts():
                os.kill(os.getpid(), signal.SIGTERM)
        assert isinstance(info.value, KeyboardInterrupt) and info.value.signum == signal.SIGTERM
        assert signals.interrupted_status() == 143
    finally:
        for s, h in saved.items():
            signal.signal(s, h)
        signals._received.clear()
    assert signals.interrupted_status() == 130  # nothing received: SIGINT's status


def test_an_interrupt_surfacing_as_another_error_is_recognised():
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise SystemError("returned a result with an exception set") from None
    except SystemError as err:
        assert interrupted_by_signal(err)  # the context keeps the interrupt
    assert not interrupted_by_signal(ValueError("x"))


def test_a_checkout_named_rpgeom_in_the_current_directory_is_named(tmp_path):
    """`python -m rpgeom` from a directory holding a clone called rpgeom: one line, exit 2."""
    import subprocess
    import sys

    (tmp_path / "rpgeom" / "docs").mkdir(parents=True)  # a checkout: no __init__.py at its top
    proc = subprocess.run([sys.executable, "-m", "rpgeom", "--version"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"rpgeom: error: the directory {tmp_path / 'rpgeom'} shadows the installed rpgeom "
        "package (a checkout named 'rpgeom' in the current directory?); run from another "
        "directory"]
