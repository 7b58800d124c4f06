"""The metriplectic field -g#R(dH, dS)dH of the operator curvature, as a user calls it.

For so(80) and su(64): OperatorCurvature.for_matrices(...).metriplectic_field_matrix (matrix
in, dual matrix out) and the coordinate-level metriplectic_field (coordinates in and out),
beside (a) a direct numpy implementation of the same formula written here (the general
Koszul formula R(h,s)h = G(h,G(s,h)) - G(s,G(h,h)) - G(sign[h,s],h) with the metric
operator's apply/solve, and the double bracket 1/4 [[H,S],H] for the trace form),
(b) one N x N commutator and (c) the bincount path (structure-constant backend) for
so(40)/so(80). Then su(128) (dim 16,383): time per evaluation and peak memory.
Target (issue 25, item 3): the library rows <= 12x one commutator of the representation's
dtype; each library row says met or missed (and by how much). Products per evaluation: the
library's skew-Hermitian form (rpgeom.geometry.skew_field) 10 for a general metric, 2 for a
certified bi-invariant one (the double bracket); the direct formula (a) 40, (a') 4.
Run: python benchmarks/bench_operator_field.py
"""

from __future__ import annotations

import os

# the bincount rows need the exact so(80) table (dimension 3160), above the default budget
os.environ.setdefault("RPGEOM_MAX_ALGEBRA_DIM", "4000")
# one BLAS thread: on a shared 2-core machine threaded BLAS at N <= 128 mostly measures
# contention; every row uses the same setting, so the ratios compare like with like
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import subprocess  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402

import numpy as np  # noqa: E402

from rpgeom import BasisWeight, OperatorCurvature, TraceForm, algebras  # noqa: E402


def best(f, repeat=30):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def race(candidates, rounds=40, inner=5):
    """Best time per call of each candidate, measured round-robin (a burst of load on the
    shared machine hits all candidates alike instead of one row)."""
    out = {k: float("inf") for k in candidates}
    for _ in range(rounds):
        for k, f in candidates.items():
            t = time.perf_counter()
            for _ in range(inner):
                f()
            out[k] = min(out[k], (time.perf_counter() - t) / inner)
    return out


def direct_field(h, s, apply, solve, sign=-1):
    """The general formula in plain numpy: five Γ, Γ(a,b) = sign/2 ([a,b] - solve(coad))."""
    def dag(x):
        return x.T if x.dtype.kind == "f" else x.conj().T

    def gam(a, b):
        ga, gb = apply(a), apply(b)
        co = dag(b) @ ga - ga @ dag(b) + dag(a) @ gb - gb @ dag(a)
        return 0.5 * sign * (a @ b - b @ a - solve(co))

    hs = h @ s - s @ h
    r = gam(h, gam(s, h)) - gam(s, gam(h, h)) - gam(sign * hs, h)
    return -apply(r)


def double_bracket(h, s):
    hs = h @ s - s @ h
    return 0.25 * (hs @ h - h @ hs)


TARGET = 12.0  # x one commutator (issue 25, item 3)


def row(label, t, ref_direct, ref_comm):
    verdict = ""
    if not label.startswith("("):  # a library row: against the target
        ratio = t / ref_comm
        verdict = ("  target <= 12x: met" if ratio <= TARGET else
                   f"  target <= 12x: MISSED by {ratio / TARGET:.2f}x")
        SUMMARY.append((ratio <= TARGET, ratio))
    print(f"  {label:<52} {1e3 * t:>9.3f} ms {t / ref_direct:>9.2f}x {t / ref_comm:>9.1f}x"
          f"{verdict}")


SUMMARY: list[tuple[bool, float]] = []


def load() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "uptime unavailable"


def matrix_rows(family, n, rng):
    rep = algebras.get(family, n=n).representation
    h, s = (rng.normal(size=rep.dim) for _ in range(2))
    H, S = rep.to_matrix(h), rep.to_matrix(s)
    print(f"{family}({n}): N = {rep.n}, dim = {rep.dim}; columns: time, / direct numpy, "
          "/ one commutator")
    weights = rng.uniform(1, 2, size=rep.dim)
    for metric in (TraceForm(), BasisWeight(rep, weights)):
        op = OperatorCurvature.for_matrices(rep, metric)
        name = type(metric).__name__
        err = np.abs(op.metriplectic_field_matrix(H, S)
                     - direct_field(H, S, metric.apply, metric.solve)).max()
        cands = {
            f"metriplectic_field_matrix, {name}": lambda op=op: op.metriplectic_field_matrix(H, S),
            f"metriplectic_field (coordinates), {name}": lambda op=op: op.metriplectic_field(h, s),
            f"(a) direct numpy general formula, {name}":
                lambda m=metric: direct_field(H, S, m.apply, m.solve),
            "(b) one commutator HS - SH": lambda: H @ S - S @ H,
        }
        if name == "TraceForm":
            cands["(a') direct double bracket 1/4[[H,S],H]"] = lambda: double_bracket(H, S)
        t = race(cands)
        t_direct = t[f"(a) direct numpy general formula, {name}"]
        t_comm = t["(b) one commutator HS - SH"]
        print(f"  [{name}] max |library - direct| = {err:.1e}")
        for label, value in t.items():
            row(label, value, t_direct, t_comm)


def bincount_rows(n, rng):
    alg = algebras.get("so", n=n)
    rep = alg.representation
    t0 = time.perf_counter()
    sc = OperatorCurvature.for_algebra(alg)  # Euclidean: no n x n products, as before
    t_build = time.perf_counter() - t0
    mat = OperatorCurvature.for_matrices(rep)
    h, s = (rng.normal(size=rep.dim) for _ in range(2))
    t = race({"sc": lambda: sc.metriplectic_field(h, s),
              "mat": lambda: mat.metriplectic_field(h, s)}, rounds=5, inner=2)
    t_sc, t_mat = t["sc"], t["mat"]
    # so(n)'s basis has <E_k, E_k>_F = 2: the trace form is twice the Euclidean cometric, Γ
    # and R do not change under a constant scale, the field -g#R scales with g
    err = np.abs(2 * sc.metriplectic_field(h, s) - mat.metriplectic_field(h, s)).max()
    print(f"  (c) so({n}) bincount, Euclidean (nnz C = {len(alg.constants)}, built in "
          f"{t_build:.1f} s): {1e3 * t_sc:8.2f} ms; matrix backend (coordinates) "
          f"{1e3 * t_mat:6.3f} ms: {t_sc / t_mat:6.1f}x faster; max |2 old - new| {err:.1e}")


def large_row(rng):
    rep = algebras.get("su", n=128).representation
    op = OperatorCurvature.for_matrices(rep)
    H, S = (rep.to_matrix(rng.normal(size=rep.dim)) for _ in range(2))
    op.metriplectic_field_matrix(H, S)
    t = race({"field": lambda: op.metriplectic_field_matrix(H, S),
              "comm": lambda: H @ S - S @ H}, rounds=10, inner=2)
    t, t_comm = t["field"], t["comm"]
    tracemalloc.start()
    op.metriplectic_field_matrix(H, S)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    matrix = H.nbytes
    print(f"su(128): N = {rep.n}, dim = {rep.dim}: {1e3 * t:.2f} ms per evaluation "
          f"({t / t_comm:.1f}x one commutator, target <= 50 ms); peak memory "
          f"{peak / 2**20:.2f} MiB = {peak / matrix:.1f} N x N matrices "
          f"(a dim^2 array would be {rep.dim**2 * 8 / 2**30:.1f} GiB)")


def main() -> None:
    print(__doc__.strip().splitlines()[0])
    print(f"load: {load()}")
    rng = np.random.default_rng(0)
    for family, n in (("so", 80), ("su", 64)):
        matrix_rows(family, n, rng)
    print("bincount path (the structure-constant backend) vs the matrix backend:")
    for n in (40, 80):
        bincount_rows(n, rng)
    large_row(rng)
    met = sum(ok for ok, _ in SUMMARY)
    worst = max(r for _, r in SUMMARY)
    print(f"target <= 12x one commutator (so(80), su(64); trace form and BasisWeight; matrix "
          f"and coordinates): {met} of {len(SUMMARY)} rows met, worst {worst:.1f}x"
          f" -- {'met' if met == len(SUMMARY) else 'MISSED'}")
    print(f"load after: {load()}")


if __name__ == "__main__":
    main()
