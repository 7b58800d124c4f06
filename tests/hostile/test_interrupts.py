"""SIGINT to a running ``rpgeom``: exit 130, no traceback, and whatever is written says it
is partial (``complete: false``, "interrupted after N of M"); unfinished cells are never
counted as an outcome. Each test interrupts the real console script a few seconds in."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

RPGEOM = shutil.which("rpgeom")
CMD = [RPGEOM] if RPGEOM else [sys.executable, "-m", "rpgeom"]


def _interrupt(argv: list[str], cwd: Path, after_s: float, env: dict[str, str] | None = None,
               marker: Path | None = None) -> subprocess.CompletedProcess:
    """Run ``rpgeom argv``; send SIGINT ``after_s`` seconds after ``marker`` exists (or
    after the start); return the finished process."""
    proc = subprocess.Popen([*CMD, *argv], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg", **(env or {})})
    start = time.monotonic()
    while marker is not None and not marker.exists() and time.monotonic() - start < 20:
        time.sleep(0.05)
    time.sleep(after_s)
    proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory):
    """A compile cache with the heavy top's batch kernel, so the interrupt hits the run."""
    cache = tmp_path_factory.mktemp("cache")
    out = tmp_path_factory.mktemp("warm")
    env = {**os.environ, "RPGEOM_CACHE_DIR": str(cache), "MPLBACKEND": "Agg"}
    # the kernel of a map depends on --t-final (its steps per check interval are folded in):
    # warm it with the interrupted map's t-final, one cell
    subprocess.run([*CMD, "map", "heavy_top", "--a", "0.5,1,1", "--b", "0.5,1,1", "--t-final",
                    "400", "--out", str(out)], check=True, capture_output=True, env=env)
    return {"RPGEOM_CACHE_DIR": str(cache)}


def test_sigint_map_writes_a_partial_map(tmp_path, warm_cache):
    out = tmp_path / "out"
    proc = _interrupt(["map", "heavy_top", "--a", "0.25,8,150", "--b", "0.25,5,150",
                       "--t-final", "400", "--out", str(out), "--json"], tmp_path, 3.0,
                      warm_cache)
    assert proc.returncode == 130, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    data = json.loads(proc.stdout)
    cells = 150 * 150
    assert data["complete"] is False
    assert 0 <= data["completed_cells"] < cells
    summary = (out / "stability_map_summary.txt").read_text()
    assert f"INTERRUPTED after {data['completed_cells']} of {cells} cells" in summary
    with np.load(out / "stability_map.npz") as npz:
        outcome = npz["outcome"]
        status = npz["status"]
    unfinished = status == "interrupted"
    assert unfinished.sum() == cells - data["completed_cells"]
    assert set(np.unique(outcome[unfinished])) <= {"interrupted"}
    # fractions are over the computed cells only: unfinished cells are no outcome
    if data["completed_cells"]:
        assert abs(sum(data["fractions"].values()) - 1.0) < 1e-9
        assert data["fractions"].get("invalid", 0.0) < 0.5


@pytest.mark.parametrize("delay", [1.5, "in-map"])
def test_sigint_reproduce_exits_130_without_traceback(tmp_path, warm_cache, delay):
    """Early (figures) and inside the first stability map (its batch keeps the finished
    chunks: the map it saves says it is partial, and no report is written from it)."""
    out = tmp_path / "r"
    marker = out / "figure7_invariants.png" if delay == "in-map" else None
    proc = _interrupt(["reproduce", "--out", str(out), "--map-resolution", "150",
                       "--t-final", "20", "--n-out", "50"], tmp_path,
                      0.5 if marker else float(delay), warm_cache, marker=marker)
    assert proc.returncode == 130, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert "KeyboardInterrupt" not in proc.stderr
    assert not (out / "report.json").exists()
    summary = out / "map_linear_summary.txt"
    if summary.exists():
        assert "INTERRUPTED after" in summary.read_text()


BATCH_SCRIPT = """
import signal, sys, time
# Python's SIGINT handler: a process started from a test worker may inherit SIGINT ignored
signal.signal(signal.SIGINT, signal.default_int_handler)
import numpy as np
from rpgeom import simulate_batch, systems
s = systems.get("heavy_top")
z0 = np.tile([1.0, 0.0, 4.2, 1.0, 0.0, 2.8], (4000, 1))
simulate_batch(s, z0[:4], 0.1, method="rk4", dt=0.02)       # compile first

def ready(done, total):  # inside the batch, after its first chunk: interrupt now
    if done and not ready.said:
        ready.said = True
        open(sys.argv[1], "w").close()
ready.said = False

res = simulate_batch(s, z0, 400.0, method="rk4", dt=0.02, chunk_size=8, progress=ready)
print(res.completed, len(res), int(np.sum(res.status == "interrupted")))
"""


def test_sigint_batch_keeps_finished_chunks(tmp_path, warm_cache):
    marker = tmp_path / "ready"
    proc = subprocess.Popen([sys.executable, "-W", "ignore", "-c", BATCH_SCRIPT, str(marker)],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, **warm_cache})
    start = time.monotonic()
    while not marker.exists() and time.monotonic() - start < 60:
        time.sleep(0.05)
    assert marker.exists(), "the batch never reported its first chunk"
    time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert proc.returncode == 0, err[-2000:]
    completed, total, interrupted = map(int, out.split())
    assert total == 4000 and completed < total
    assert interrupted == total - completed


# --- SIGTERM and SIGHUP take SIGINT's path (rpgeom.app.signals): exit 128 + signal number ---

@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_the_imports_is_an_interrupt(tmp_path, sig):
    """0.4 s in, the command is still importing sympy and CasADi: the handlers are installed
    before those imports, so this is an ordinary interrupt, not a traceback or a signal death."""
    proc = subprocess.Popen([*CMD, "reproduce", "--out", str(tmp_path / "r")], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.4)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err[-2000:]
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert "rpgeom: interrupted" in err


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_write_a_partial_map(tmp_path, warm_cache, sig):
    out = tmp_path / "out"
    proc = subprocess.Popen([*CMD, "map", "heavy_top", "--a", "0.25,8,150", "--b", "0.25,5,150",
                             "--t-final", "400", "--out", str(out), "--json"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg", **warm_cache})
    time.sleep(3.0)
    proc.send_signal(sig)
    stdout, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err[-2000:]
    assert "Traceback" not in err
    data = json.loads(stdout)
    assert data["complete"] is False
    assert "INTERRUPTED after" in (out / "stability_map_summary.txt").read_text()
    assert not list(out.glob(".*tmp*")), "a temporary file was left behind"


@pytest.mark.parametrize("delay", [1.2, 1.8, 2.4, 3.0])
def test_sigterm_at_any_moment_leaves_no_temporary_file(tmp_path, warm_cache, delay):
    """A small map: the signal lands during the imports, the run or the writing of the files
    (the moment varies with the machine's load; every delay must end cleanly)."""
    out = tmp_path / "m"
    proc = subprocess.Popen([*CMD, "map", "heavy_top", "--a", "0.25,8,3", "--b", "0.25,5,3",
                             "--t-final", "400", "--out", str(out)], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg", **warm_cache})
    time.sleep(delay)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode in (0, 143), err[-2000:]  # 0: it finished before the signal
    assert "Traceback" not in err
    left = [p.name for p in out.glob(".*")] if out.exists() else []
    assert not left, f"left behind: {left}"


def test_a_closed_pipe_is_a_quiet_exit(tmp_path):
    """`rpgeom systems --json | head -0`: the reader is gone before anything is written."""
    with subprocess.Popen([*CMD, "systems", "--json"], cwd=tmp_path, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True) as proc:
        proc.stdout.close()  # as `head` does once it has what it wants
        err = proc.stderr.read()
        proc.wait(timeout=60)
    assert proc.returncode == 141, err
    assert err == ""


def test_the_wall_clock_budget_stops_a_map_like_an_interrupt(tmp_path, warm_cache):
    """RPGEOM_MAX_WALL_SECONDS: the map stops, writes what is finished marked partial, and
    says which budget ran out (exit 128 + SIGALRM)."""
    out = tmp_path / "out"
    proc = subprocess.run([*CMD, "map", "heavy_top", "--a", "0.25,8,150", "--b", "0.25,5,150",
                           "--t-final", "400", "--out", str(out), "--json"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120,
                          env={**os.environ, "MPLBACKEND": "Agg", **warm_cache,
                               "RPGEOM_MAX_WALL_SECONDS": "6"})
    assert proc.returncode == 128 + signal.SIGALRM, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert ("rpgeom: stopped: the wall-clock budget of 6 s ran out (RPGEOM_MAX_WALL_SECONDS)"
            in proc.stderr)
    data = json.loads(proc.stdout)
    assert data["complete"] is False and data["completed_cells"] < 150 * 150
    assert "INTERRUPTED after" in (out / "stability_map_summary.txt").read_text()
    assert not list(out.glob(".*"))
