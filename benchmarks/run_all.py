"""Run every benchmark script in this directory and print its tables.

``python benchmarks/run_all.py [--quick]``: runs bench_curvature.py, bench_rhs.py and
bench_batch.py (whichever exist; then any other ``bench_*.py``), each in its own
process with this checkout on PYTHONPATH, and prints their output in order, followed
by a one-line status per script. Extra arguments are passed to every script. Exit code:
the number of scripts that failed.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PREFERRED = ("bench_curvature.py", "bench_rhs.py", "bench_batch.py")


def scripts() -> list[Path]:
    found = {p.name: p for p in sorted(HERE.glob("bench_*.py"))}
    first = [found.pop(n) for n in PREFERRED if n in found]
    return first + list(found.values())


def main(argv: list[str]) -> int:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE.parent), env.get("PYTHONPATH", "")]).rstrip(
        os.pathsep)
    results = []
    for script in scripts():
        print(f"\n{'=' * 78}\n{script.name}\n{'=' * 78}", flush=True)
        t = time.perf_counter()
        proc = subprocess.run([sys.executable, str(script), *argv], env=env, cwd=HERE.parent)
        results.append((script.name, proc.returncode, time.perf_counter() - t))
    print(f"\n{'=' * 78}\nsummary")
    for name, rc, secs in results:
        print(f"  {name:24s} {'ok' if rc == 0 else f'FAILED (exit {rc})':18s} {secs:7.1f} s")
    if not results:
        print("  no bench_*.py scripts found")
    return sum(rc != 0 for _, rc, _ in results)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
