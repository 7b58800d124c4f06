"""Construction cost of the matrix Lie-algebra families beside the previous so(n) loop (not a test).

Run ``python benchmarks/bench_matrix_family.py`` (with rpgeom importable). Every row runs in a
fresh Python subprocess (imports done before the clock starts), so the peak figures are the
row's own:

* ``time``: wall clock of the row's work, best of ``REPEAT`` subprocesses;
* ``traced peak``: ``tracemalloc`` peak of Python and numpy allocations during the work;
* ``maxrss``: the subprocess's peak resident set (``resource.getrusage``), imports included.

Rows: ``algebras.get(family, n=...)`` (the ``LieAlgebra`` object, lazy constants) and, where
marked, ``alg.representation.structure_constants()`` (the exact int64 table); the exact sympy
table materialised for so(30) (``dict(alg.constants)``, dimension 435, below the exact budget);
and the peer, the previous ``catalogue.so_n`` (a Python loop over all pairs building sympy
constants, then ``LieAlgebra`` re-proving antisymmetry and Jacobi) for so(20). The previous
implementation took about 131 s for so(80), so that row is not repeated here.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPEAT = 3
ROOT = Path(__file__).resolve().parent.parent

_OLD_SO_N = '''
import sympy
from rpgeom.algebras.lie_algebra import LieAlgebra

def old_so_n(n):
    pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
    index = {p: m for m, p in enumerate(pairs)}

    def e(a, b):
        if a == b:
            return None
        return (index[(a, b)], 1) if a < b else (index[(b, a)], -1)

    table = {}
    for p, (a, b) in enumerate(pairs):
        for q, (c, d) in enumerate(pairs):
            acc = {}
            for cond, (x, y), s in (((b == c), (a, d), 1), ((a == c), (b, d), -1),
                                    ((b == d), (a, c), -1), ((a == d), (b, c), 1)):
                if cond:
                    r = e(x, y)
                    if r is not None:
                        acc[r[0]] = acc.get(r[0], 0) + s * r[1]
            for k, v in acc.items():
                if v:
                    table[(p, q, k)] = sympy.Integer(v)
    return LieAlgebra(table, basis=[f"M{a}_{b}" for a, b in pairs], dim=len(pairs))
'''

_RUNNER = '''
import json, resource, sys, time, tracemalloc
from rpgeom import algebras
{setup}
tracemalloc.start()
t0 = time.perf_counter()
{work}
elapsed = time.perf_counter() - t0
_, peak = tracemalloc.get_traced_memory()
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({{"time": elapsed, "peak": peak, "rss": rss, "info": info}}))
'''

_NEW = "alg = algebras.get({family!r}, n={n})\n"
_SC = ("sc = alg.representation.structure_constants()\n"
       "info = f'dim {alg.dim}, {len(sc.i)} nonzero C'\n")
_DIM = "info = f'dim {alg.dim}'\n"

ROWS = [
    ("so(80)  object", "", _NEW.format(family="so", n=80) + _DIM),
    ("so(80)  object + structure_constants()", "", _NEW.format(family="so", n=80) + _SC),
    ("su(64)  object", "", _NEW.format(family="su", n=64) + _DIM),
    ("su(64)  object + structure_constants()", "", _NEW.format(family="su", n=64) + _SC),
    ("su(128) object + structure_constants()", "", _NEW.format(family="su", n=128) + _SC),
    ("so(30)  object + exact sympy table", "",
     _NEW.format(family="so", n=30) + "t = dict(alg.constants)\ninfo = f'dim {alg.dim}, "
     "{len(t)} nonzero C'\n"),
    ("so(20)  new: object + exact sympy table", "",
     _NEW.format(family="so", n=20) + "t = dict(alg.constants)\ninfo = f'dim {alg.dim}, "
     "{len(t)} nonzero C'\n"),
    ("so(20)  previous so_n loop (peer)", _OLD_SO_N,
     "alg = old_so_n(20)\ninfo = f'dim {alg.dim}, {len(alg.constants)} nonzero C'\n"),
]


def run_row(setup: str, work: str) -> dict[str, object]:
    """One fresh subprocess; returns its JSON report."""
    code = _RUNNER.format(setup=setup, work=work)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    return json.loads(out.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def main() -> None:
    print(f"{'row':<42} {'time [s]':>9} {'traced peak [MB]':>17} {'maxrss [MB]':>12}  info")
    for label, setup, work in ROWS:
        runs = [run_row(setup, work) for _ in range(REPEAT)]
        best = min(runs, key=lambda r: float(r["time"]))  # type: ignore[arg-type]
        peak = max(float(r["peak"]) for r in runs) / 2**20  # type: ignore[arg-type]
        rss = max(float(r["rss"]) for r in runs) / 2**10  # type: ignore[arg-type]
        print(f"{label:<42} {float(best['time']):>9.3f} {peak:>17.1f} {rss:>12.1f}  "  # type: ignore[arg-type]
              f"{best['info']}")


if __name__ == "__main__":
    main()
