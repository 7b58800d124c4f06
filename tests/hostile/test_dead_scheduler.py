"""A dask scheduler address that does not answer is one line within seconds, not dask's
30 s default wait (rpgeom.batch.dask_runner.CONNECT_TIMEOUT)."""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time

from rpgeom.batch.dask_runner import CONNECT_TIMEOUT

RPGEOM = shutil.which("rpgeom")
CMD = [RPGEOM] if RPGEOM else [sys.executable, "-m", "rpgeom"]


def _closed_port() -> int:
    with socket.socket() as s:  # bound then closed: nothing listens there
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_dead_scheduler_is_refused_quickly(tmp_path):
    address = f"tcp://127.0.0.1:{_closed_port()}"
    start = time.monotonic()
    proc = subprocess.run([*CMD, "map", "heavy_top", "--a", "0.25,8,3", "--b", "0.25,5,3",
                           "--t-final", "2", "--out", str(tmp_path / "m"), "--dask", address],
                          capture_output=True, text=True, timeout=120)
    took = time.monotonic() - start
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines == [f"rpgeom: error: dask scheduler '{address}' did not answer within "
                     f"{CONNECT_TIMEOUT:g} s (OSError)"], proc.stderr
    # imports (dask's take seconds on a loaded machine) + the timeout, well below dask's 30 s
    assert took < 30, took
