"""Benchmark of certified stability (not a test): ``python benchmarks/bench_certify.py``.

Heavy top, I1 = 1, I3 = 2, xi = 1, lam = 1, the three entropies:

* ``certify`` of the sleeping top z* = (0, 0, 5, 0, 0, 3): the first call in the process
  (cold: derivatives, equations, admissibility are built) and the best of 5 later calls at
  other states (warm: 0, 0, L, 0, 0, 3 for L = 5.1, 5.2, ...);
* ``stability_criterion`` of the ``equilibrium`` family (symbolic, cold);
* ``basin`` on the level set of z* (Gröbner eliminant, exact root isolation) and
  ``basin.contains`` of one state of that level set (simulation + Krawczyk path).

Targets (issue 21): one certificate <= 1 s, a basin on one level set <= 10 s.
"""

from __future__ import annotations

import math
import time

import numpy as np

import rpgeom

Z_STAR = [0, 0, 5, 0, 0, 3]


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def _level_state() -> np.ndarray:
    g3 = 3 * math.cos(0.3)
    return np.array([0.2, 0, math.sqrt(4 * (37 / 4 - 0.02 - g3)), 3 * math.sin(0.3), 0, g3])


def main() -> None:
    print(f"{'entropy':<10} {'certify cold':>13} {'certify warm':>13} {'criterion':>10} "
          f"{'basin':>8} {'contains':>9}  verdict / S_crit / member")
    for entropy in ("linear", "log", "quadratic"):
        top = rpgeom.systems.get("heavy_top", entropy=entropy, lam=1.0)
        cert, cold = _timed(top.certify, Z_STAR)
        warm = min(_timed(top.certify, [0, 0, f"{5 + k / 10}", 0, 0, 3])[1] for k in range(1, 6))
        _, crit = _timed(top.stability_criterion, top.families["equilibrium"])
        b, tb = _timed(top.basin, Z_STAR)
        member, tc = _timed(b.contains, _level_state())
        print(f"{entropy:<10} {cold:>12.3f}s {warm:>12.3f}s {crit:>9.3f}s {tb:>7.2f}s "
              f"{tc:>8.2f}s  {cert.verdict} / {b.s_crit:.6g} / {member.certified}")


if __name__ == "__main__":
    main()
