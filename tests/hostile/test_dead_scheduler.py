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
    assert took < 120  # the time of the connection alone is the next test's


def test_the_connection_gives_up_after_its_timeout():
    import distributed  # noqa: F401  (imported first: seconds on a loaded machine)
    import numpy as np
    import pytest

    from rpgeom import systems
    from rpgeom.batch.dask_runner import run_on_dask

    address = f"tcp://127.0.0.1:{_closed_port()}"
    start = time.monotonic()
    with pytest.raises(OSError, match="did not answer within"):
        run_on_dask(address, systems.get("rigid_body"), {}, np.zeros((1, 3)), np.zeros((1, 4)),
                    [0], 1, 1, lambda lo, res: None)
    assert time.monotonic() - start < CONNECT_TIMEOUT + 5  # dask's default would be 30 s
