"""Every case of the hostile-input corpus through the real console script.

Each case runs ``rpgeom <argv>`` in a fresh working directory, under a time limit of
10 s and an address-space limit of 2 GB, and must end in one of two ways:

* exit 0 or 1 with a result (something on stdout, or a file in the output directory);
* exit 2 with exactly one line on stderr that names the problem;

and never: a traceback, death by a signal, a time-out, the canary file (what a payload
that ran code would create), a changed or new file outside the output directory (the
corpus's own input files excepted), or a file replaced through a symbolic link.

This is a long suite (about 372 cases, several minutes on 2 cores): it is not collected by
the README's test command (``norecursedirs`` in pyproject) and runs as its own step of
``.ci/run``: ``pytest -q -n 2 tests/hostile``.
"""

from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from corpus import CANARY, Case, cases

TIME_LIMIT_S = 10
ADDRESS_SPACE = 2 * 1024 ** 3
RPGEOM = shutil.which("rpgeom")


def _limit() -> None:  # runs in the child before exec
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))


def _materialize(work: Path, case: Case) -> None:
    (work / "out").mkdir()
    for name, content in case.files.items():
        path = work / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if content == "fifo":
            os.mkfifo(path)
        elif content == "dir":
            path.mkdir()
        elif isinstance(content, str) and content.startswith("symlink:"):
            os.symlink(content.removeprefix("symlink:"), path)
        elif isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(str(content), encoding="utf-8", newline="")


def _snapshot(work: Path) -> dict[str, tuple]:
    """Everything outside out/: kind, size and content hash-free fingerprint."""
    seen = {}
    for root, dirs, files in os.walk(work, followlinks=False):
        rel = Path(root).relative_to(work)
        if rel.parts[:1] == ("out",):
            continue
        for name in dirs + files:
            if rel == Path(".") and name == "out":
                continue  # the output directory itself: its mtime changes when it is written
            p = Path(root) / name
            st = os.lstat(p)
            seen[str(rel / name)] = (st.st_mode, st.st_size, st.st_mtime_ns)
    return seen


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("rpgeom-cache")


@pytest.mark.parametrize("case", cases(), ids=lambda c: c.id)
def test_hostile_case(case: Case, tmp_path: Path, cache_dir: Path):
    work = tmp_path / "work"
    work.mkdir()
    _materialize(work, case)
    before = _snapshot(work)
    argv = [a.format(work=work, out=work / "out") for a in case.argv]
    cmd = [RPGEOM, *argv] if RPGEOM else [sys.executable, "-m", "rpgeom", *argv]
    env = {**os.environ, "RPGEOM_CACHE_DIR": str(cache_dir), "MPLBACKEND": "Agg",
           "MPLCONFIGDIR": str(tmp_path / "mpl")}
    try:
        proc = subprocess.run(cmd, cwd=work, capture_output=True, text=True, env=env,
                              timeout=TIME_LIMIT_S, preexec_fn=_limit, stdin=subprocess.DEVNULL,
                              errors="replace")
    except subprocess.TimeoutExpired:
        pytest.fail(f"{case.id}: no answer within {TIME_LIMIT_S} s")
    rc, err = proc.returncode, proc.stderr.strip()
    assert rc >= 0, f"{case.id}: killed by signal {-rc}\n{err[-2000:]}"
    assert "Traceback" not in proc.stderr, f"{case.id}: traceback\n{err[-3000:]}"
    assert rc in (0, 1, 2), f"{case.id}: exit {rc}\n{err[-2000:]}"
    assert rc == 2 or not case.refused, f"{case.id}: exit {rc}, not refused\n{err[-2000:]}"
    if rc == 2:
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1, f"{case.id}: exit 2 with {len(lines)} lines:\n{err[-2000:]}"
    else:
        produced = proc.stdout.strip() or any((work / "out").rglob("*"))
        assert produced, f"{case.id}: exit {rc} without a result"
    assert not (work / CANARY).exists() and not Path(CANARY).exists(), "payload ran code"
    after = _snapshot(work)
    changed = {k for k in set(before) | set(after) if before.get(k) != after.get(k)}
    assert not changed, f"{case.id}: wrote outside the output directory: {sorted(changed)}"
    victim = work / "victim.txt"
    if victim.exists():
        assert victim.read_text() == "keep me", f"{case.id}: wrote through a symlink"
