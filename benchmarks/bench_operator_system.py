"""OperatorSystem: the rhs as the doors call it, beside the numpy operator curvature, and MX vs SX.

Table 1, for so(10), so(20), so(30), su(8) (a Manakov-type H, a BasisWeight metric with unequal
weights, S = -C - lam C^2): one evaluation of

* ``rhs``: the model's SX function (one call of the MX graph) called from Python;
* ``rhs_graph``: the same field as one MX function (CasADi's virtual machine);
* ``compiled``: ``rhs`` generated as C, compiled (-O3) and loaded, as the integrators and
  batches run it (called from Python; the compile time is printed once);
* ``numpy``: ``OperatorCurvature.vector_field(z, dH, dS, s)`` of the same algebra and metric
  (``model.curvature``), dH and dS formed from z in numpy: the same formula, numpy matrices.

Table 2, for so(10) and so(30): build and evaluation time of the field and of its dense
Jacobian, as MX graphs (what the model uses) and expanded to SX scalar graphs. The SX Jacobian
of so(30) is built only with ``--sx-jacobian-30`` (it has tens of millions of nodes).

Run: python benchmarks/bench_operator_system.py [--sx-jacobian-30]
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one BLAS thread: a shared 2-core machine

import sys  # noqa: E402
import time  # noqa: E402

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from rpgeom import BasisWeight, OperatorSystem, algebras  # noqa: E402
from rpgeom.compile.cache import cached_function  # noqa: E402

LAM, S = 0.3, 0.1


def race(candidates, rounds=30, inner=5):
    """Best time per call of each candidate, measured round-robin."""
    out = {k: float("inf") for k in candidates}
    for _ in range(rounds):
        for k, f in candidates.items():
            t = time.perf_counter()
            for _ in range(inner):
                f()
            out[k] = min(out[k], (time.perf_counter() - t) / inner)
    return out


def model(family, n):
    alg = algebras.get(family, n=n)
    rep = alg.representation
    rng = np.random.default_rng(1)
    return OperatorSystem(f"{family}{n}", alg, BasisWeight(rep, rng.uniform(0.5, 2, rep.dim)),
                          rng.uniform(0.5, 2.0, rep.dim), entropy="-C - lam*C**2",
                          parameters={"s": S, "lam": LAM}, dissipation_scale="s")


def numpy_field(m):
    curv, a, gram = m.curvature, m.hamiltonian, np.asarray(m.representation.gram, float)

    def field(z):
        c = 0.5 * float(z @ (z / gram))
        return curv.vector_field(z, a * z, (-1 - 2 * LAM * c) * z / gram, S)

    return field


def table_rhs():
    print("Table 1: one rhs evaluation (best of 30 x 5, round-robin), ms; 'compile s' is\n"
          "  the C generation + compilation of rhs ('hit': found in the cache); 'rel diff' the\n"
          "  largest |CasADi - numpy| over the three CasADi columns, relative to max |zdot|")
    print(f"  {'algebra':<8} {'dim':>5} {'rhs':>9} {'rhs_graph':>10} {'compiled':>9} "
          f"{'numpy':>9} {'numpy/rhs':>10} {'compile s':>10} {'rel diff':>10}")
    for family, n in (("so", 10), ("so", 20), ("so", 30), ("su", 8)):
        m = model(family, n)
        z = np.random.default_rng(2).normal(size=m.dim)
        p = m.parameter_vector
        t0 = time.perf_counter()
        lib = cached_function(m.rhs)
        compile_s = f"{time.perf_counter() - t0:.1f}" + (" hit" if lib and lib.cache_hit else "")
        fn = numpy_field(m)
        compiled = lib.function if lib is not None else m.rhs
        ref = fn(z)
        diff = max(np.abs(np.asarray(f(z, p)).ravel() - ref).max()
                   for f in (m.rhs, m.rhs_graph, compiled)) / np.abs(ref).max()
        t = race({"rhs": lambda m=m, z=z, p=p: m.rhs(z, p),
                  "graph": lambda m=m, z=z, p=p: m.rhs_graph(z, p),
                  "compiled": lambda c=compiled, z=z, p=p: c(z, p),
                  "numpy": lambda f=fn, z=z: f(z)})
        print(f"  {family}({n})".ljust(10) + f" {m.dim:>5} {1e3 * t['rhs']:>9.3f} "
              f"{1e3 * t['graph']:>10.3f} {1e3 * t['compiled']:>9.3f} {1e3 * t['numpy']:>9.3f} "
              f"{t['numpy'] / t['rhs']:>10.2f} {compile_s:>10} {diff:>10.1e}")


def timed(build):
    t = time.perf_counter()
    out = build()
    return out, time.perf_counter() - t


def table_mx_sx(sx_jacobian_30):
    print("\nTable 2: MX graph (the model) vs SX scalar graph: build s, eval ms, instructions")
    print(f"  {'algebra':<8} {'what':<12} {'build s':>9} {'eval ms':>10} {'instructions':>13}")
    for n in (10, 30):
        m = model("so", n)
        z = np.random.default_rng(2).normal(size=m.dim)
        funs = m.functions
        fields, t_mx = timed(lambda funs=funs: funs.fields)
        sx, t_sx = timed(funs.expanded_fields)
        jac_mx, t_jmx = timed(lambda funs=funs: funs.field_jacobians)
        rows = [("field MX", fields, t_mx), ("field SX", sx, t_sx),
                ("jac MX", jac_mx, t_jmx)]
        if n == 10 or sx_jacobian_30:
            zs = sx.sx_in()[0]
            out = sx(zs)
            jac_sx, t_jsx = timed(lambda zs=zs, out=out: ca.Function("jac_sx", [zs], [
                ca.jacobian(out[0], zs), ca.jacobian(out[1], zs)]))
            rows.append(("jac SX", jac_sx, t_jsx))
        for what, f, build in rows:
            ev = race({"f": lambda f=f, z=z: f(z)}, rounds=3 if "jac" in what else 20,
                      inner=1)["f"]
            print(f"  so({n})".ljust(10) + f" {what:<12} {build:>9.3f} {1e3 * ev:>10.3f} "
                  f"{f.n_instructions():>13}")
        if n == 30 and not sx_jacobian_30:
            print("  so(30)   jac SX       not built (pass --sx-jacobian-30)")


if __name__ == "__main__":
    table_rhs()
    table_mx_sx("--sx-jacobian-30" in sys.argv)
