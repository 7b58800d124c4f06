"""Benchmark of certified stability (not a test): ``python benchmarks/bench_certify.py``.

Heavy top, I1 = 1, I3 = 2, xi = 1, lam = 1, the three entropies:

* ``certify`` of the sleeping top z* = (0, 0, 5, 0, 0, 3): the first call in the process
  (cold: derivatives, equations, admissibility are built) and the best of 5 later calls at
  other states (warm: 0, 0, L, 0, 0, 3 for L = 5.1, 5.2, ...);
* ``stability_criterion`` of the ``equilibrium`` family (symbolic, cold);
* ``basin`` on the level set of z* (Gröbner eliminant, exact root isolation) and
  ``basin.contains`` of one state of that level set (simulation + Krawczyk path).

* the certified layer of a 256 x 256 map of the ``equilibrium`` family
  (:func:`rpgeom.app.certified_map.certify_cells`, exact per cell; the sampled map itself is
  timed by ``rpgeom map ... --certify``, see benchmarks/README or the issue's report).

Targets (issue 21): one certificate <= 1 s, a basin on one level set <= 10 s.
"""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np

import rpgeom
from rpgeom.app.certified_map import certify_cells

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


def map_layer() -> None:
    top = rpgeom.systems.get("heavy_top", entropy="linear")
    ga, gb = np.linspace(1, 8, 256), np.linspace(0.5, 5, 256)
    shape = (ga.size, gb.size)
    stand_in = SimpleNamespace(at_equilibria=True, family="equilibrium", grid_a=ga, grid_b=gb,
                               linear=np.full(shape, "n/a", dtype=object),
                               returned=np.zeros(shape, bool),
                               outcome=np.full(shape, "upright", dtype=object))
    cells, dt = _timed(certify_cells, top, stand_in)
    print(f"certified layer of a 256 x 256 map (linear entropy): {dt:.2f} s, "
          f"{int((cells.verdict == 'stable').sum())} cells certified stable")


if __name__ == "__main__":
    map_layer()
    main()
