"""Metriplectic field of so(n) (Euclidean metric): operator curvature vs materialized sparse R.

Prints, for each n, the dimension, the nonzero structure constants, the time of one
evaluation of the dissipative field R^{ijkl} dH_j dS_k dH_l by the operator curvature
(rpgeom.geometry.operator_curvature), and -- where R is still affordable -- the time to materialize
the exact sparse R (TensorCurvature, sparse backend), one evaluation by contracting that R, and the
maximal difference between the two fields. Run: python benchmarks/bench_contraction.py
"""

from __future__ import annotations

import time

import numpy as np

from rpgeom import ContravariantLeviCivita, EuclideanMetric, LiePoisson, algebras


def best(f, repeat=5):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return min(times), out


def main() -> None:
    print(__doc__.strip().splitlines()[0])
    print(f"{'n':>4} {'dim':>6} {'nnz(C)':>9} {'contract [ms]':>14} {'build R [s]':>12} "
          f"{'nnz(R)':>10} {'R-contract [ms]':>16} {'max |diff|':>11}")
    rng = np.random.default_rng(0)
    for n in (10, 20, 30, 45, 60, 80):
        alg = algebras.get("so", n=n)
        dim = alg.dim
        conn = ContravariantLeviCivita(LiePoisson(alg), EuclideanMetric(dim))
        lc = conn.curvature("operator")
        z = rng.normal(size=dim)
        dh, ds = z / rng.uniform(1, 2, size=dim), z
        t_c, v_c = best(lambda lc=lc, dh=dh, ds=ds: lc.metriplectic_field(dh, ds))
        row = f"{n:>4} {dim:>6} {len(alg.constants):>9} {1e3 * t_c:>14.3f}"
        if n <= 30:
            t0 = time.perf_counter()
            r = ContravariantLeviCivita(LiePoisson(alg), EuclideanMetric(dim))
            sr = r.exact("lowered")  # the sparse R^{ijkl} of the sparse backend
            t_build = time.perf_counter() - t0
            i, j, k, l = sr.coords.T
            vals = sr.values / sr.denominator
            def r_field(i=i, j=j, k=k, l=l, vals=vals, dh=dh, ds=ds, dim=dim):
                return np.bincount(i, vals * dh[j] * ds[k] * dh[l], minlength=dim)

            t_r, v_r = best(r_field)
            diff = float(np.abs(v_r - v_c).max())
            row += f" {t_build:>12.3f} {sr.nnz:>10} {1e3 * t_r:>16.3f} {diff:>11.2e}"
        else:
            row += f" {'-':>12} {'-':>10} {'-':>16} {'-':>11}"
        print(row, flush=True)
    print("contraction cost grows with nnz(C) ~ dim^1.5 for so(n); R with nnz(R) ~ dim^2.1")


if __name__ == "__main__":
    main()
