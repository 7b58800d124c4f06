"""Benchmark of heavy-top right-hand sides and of the figure-1 trajectory.

Run ``python benchmarks/bench_rhs.py`` (with rpgeom importable, e.g.
``PYTHONPATH=.``).  Everything in the printed tables is measured in the same
run; times are the best of several repetitions.

Part 1, ns per call of the metriplectic heavy-top vector field
    (a) plain numpy (``np.cross``, as one would write it), (b) the CasADi SX
    Function from Python, both ``f(z, p)`` and the preallocated
    ``f.buffer()`` call, (c0) the C exported by :func:`rpgeom.compile.codegen.export_c`
    of a hand-built CasADi RHS, (c) that of the system's ``rhs``, (d) a hand-written C
    RHS, (e) the system's ``jac`` and (f) a hand-written Jacobian, in one C driver.  The
    driver is compiled with ``gcc -O2``, the RHS in its own translation unit
    so that neither variant can be inlined and hoisted out of the loop, and
    cycles through 64 states.

Part 2, the figure-1 trajectory
    z0 = L(1, 0, 4.2), Gamma(1, 0, 2.8), I1 = 1, I3 = 2, xi = 1, lam = 0.1,
    t in [0, 200] with 201 output times, rtol 1e-10, atol 1e-12.  Errors are
    the max-norm of the final state against scipy DOP853 at rtol 1e-13,
    atol 1e-15.  Integrator construction is excluded from the timings (the
    compiled path's construction time is printed separately).

Rows (c) and (e) are the ``rhs`` and ``jac`` of the registered heavy top (what
``rpgeom codegen`` writes, the one expression ``simulate`` and batches use); the rest
builds the heavy top directly in CasADi, so part 2 depends only on rpgeom.compile.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from rpgeom.compile.codegen import export_c  # noqa: E402
from rpgeom.compile.compiled import compiled_integrator  # noqa: E402

Z0 = np.array([1.0, 0.0, 4.2, 1.0, 0.0, 2.8])
P = np.array([1.0, 2.0, 1.0, 0.1])  # I1, I3, xi, lam
T_END, RTOL, ATOL = 200.0, 1e-10, 1e-12
GRID = np.linspace(0.0, T_END, 201)


def casadi_rhs() -> ca.Function:
    z, p = ca.SX.sym("z", 6), ca.SX.sym("p", 4)
    L, G = z[:3], z[3:]
    w = ca.vertcat(L[0] / p[0], L[1] / p[0], L[2] / p[1])
    dl = (ca.cross(L, w) + p[2] * ca.vertcat(G[1], -G[0], 0)
          + p[3] * (ca.dot(w, w) * G - ca.dot(w, G) * w))
    return ca.Function("rhs", [z, p], [ca.vertcat(dl, ca.cross(G, w))], ["z", "p"], ["zdot"])


def numpy_rhs(t, z, p=P):
    L, G = z[:3], z[3:]
    w = np.array([L[0] / p[0], L[1] / p[0], L[2] / p[1]])
    dl = np.cross(L, w) + p[2] * np.array([G[1], -G[0], 0.0]) + p[3] * ((w @ w) * G - (w @ G) * w)
    return np.concatenate([dl, np.cross(G, w)])


def numpy_components_rhs(t, z, p=P):
    L, G = z[:3], z[3:]
    w = L / np.array([p[0], p[0], p[1]])
    lw = np.array([L[1] * w[2] - L[2] * w[1], L[2] * w[0] - L[0] * w[2], L[0] * w[1] - L[1] * w[0]])
    gw = np.array([G[1] * w[2] - G[2] * w[1], G[2] * w[0] - G[0] * w[2], G[0] * w[1] - G[1] * w[0]])
    dl = lw + p[2] * np.array([G[1], -G[0], 0.0]) + p[3] * ((w @ w) * G - (w @ G) * w)
    return np.concatenate([dl, gw])


def scalar_rhs(t, z, i1=1.0, i3=2.0, xi=1.0, lam=0.1):
    l1, l2, l3, g1, g2, g3 = z
    w1, w2, w3 = l1 / i1, l2 / i1, l3 / i3
    ww = w1 * w1 + w2 * w2 + w3 * w3
    wg = w1 * g1 + w2 * g2 + w3 * g3
    return [
        l2 * w3 - l3 * w2 + xi * g2 + lam * (ww * g1 - wg * w1),
        l3 * w1 - l1 * w3 - xi * g1 + lam * (ww * g2 - wg * w2),
        l1 * w2 - l2 * w1 + lam * (ww * g3 - wg * w3),
        g2 * w3 - g3 * w2,
        g3 * w1 - g1 * w3,
        g1 * w2 - g2 * w1,
    ]


def best_ns(fn, number, repeat=5):
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e9


def best_s(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


HAND_C = r"""
/* Hand-written metriplectic heavy-top RHS and Jacobian: z = (L, G), p = (I1, I3, xi, lam). */
void hand_rhs(const double *z, const double *p, double *out)
{
    const double w1 = z[0] / p[0], w2 = z[1] / p[0], w3 = z[2] / p[1];
    const double ww = w1 * w1 + w2 * w2 + w3 * w3;
    const double wg = w1 * z[3] + w2 * z[4] + w3 * z[5];
    out[0] = z[1] * w3 - z[2] * w2 + p[2] * z[4] + p[3] * (ww * z[3] - wg * w1);
    out[1] = z[2] * w1 - z[0] * w3 - p[2] * z[3] + p[3] * (ww * z[4] - wg * w2);
    out[2] = z[0] * w2 - z[1] * w1 + p[3] * (ww * z[5] - wg * w3);
    out[3] = z[4] * w3 - z[5] * w2;
    out[4] = z[5] * w1 - z[3] * w3;
    out[5] = z[3] * w2 - z[4] * w1;
}

/* d out / d z, dense 6 x 6, column-major (CasADi's layout): J(r, c) = J[r + 6 c].
   Written out entry by entry, common factors by hand, the symmetric top's zeros dropped. */
#define J_(r, c) jac[(r) + 6 * (c)]
void hand_jac(const double *z, const double *p, double *jac)
{
    const double d1 = 1.0 / p[0], d3 = 1.0 / p[1], xi = p[2], lam = p[3];
    const double L0 = z[0], L1 = z[1], L2 = z[2], G0 = z[3], G1 = z[4], G2 = z[5];
    const double w0 = L0 * d1, w1 = L1 * d1, w2 = L2 * d3;
    const double ww = w0 * w0 + w1 * w1 + w2 * w2, wg = w0 * G0 + w1 * G1 + w2 * G2;
    const double ld1 = lam * d1, ld3 = lam * d3, a0 = 2.0 * w0, a1 = 2.0 * w1, a2 = 2.0 * w2;
    const double lw0 = lam * w0, lw1 = lam * w1, lw2 = lam * w2;
    J_(0, 0) = ld1 * (a0 * G0 - G0 * w0 - wg);
    J_(1, 0) = ld1 * (a0 * G1 - G0 * w1) + L2 * d1 - w2;
    J_(2, 0) = ld1 * (a0 * G2 - G0 * w2);
    J_(3, 0) = 0.0; J_(4, 0) = G2 * d1; J_(5, 0) = -G1 * d1;
    J_(0, 1) = ld1 * (a1 * G0 - G1 * w0) + w2 - L2 * d1;
    J_(1, 1) = ld1 * (a1 * G1 - G1 * w1 - wg);
    J_(2, 1) = ld1 * (a1 * G2 - G1 * w2);
    J_(3, 1) = -G2 * d1; J_(4, 1) = 0.0; J_(5, 1) = G0 * d1;
    J_(0, 2) = ld3 * (a2 * G0 - G2 * w0) + L1 * d3 - w1;
    J_(1, 2) = ld3 * (a2 * G1 - G2 * w1) + w0 - L0 * d3;
    J_(2, 2) = ld3 * (a2 * G2 - G2 * w2 - wg);
    J_(3, 2) = G1 * d3; J_(4, 2) = -G0 * d3; J_(5, 2) = 0.0;
    J_(0, 3) = lam * ww - lw0 * w0; J_(1, 3) = -lw0 * w1 - xi; J_(2, 3) = -lw0 * w2;
    J_(3, 3) = 0.0; J_(4, 3) = -w2; J_(5, 3) = w1;
    J_(0, 4) = xi - lw1 * w0; J_(1, 4) = lam * ww - lw1 * w1; J_(2, 4) = -lw1 * w2;
    J_(3, 4) = w2; J_(4, 4) = 0.0; J_(5, 4) = -w0;
    J_(0, 5) = -lw2 * w0; J_(1, 5) = -lw2 * w1; J_(2, 5) = lam * ww - lw2 * w2;
    J_(3, 5) = -w1; J_(4, 5) = w0; J_(5, 5) = 0.0;
}
"""

DRIVER_C = r"""
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "heavy_top.h"

void hand_rhs(const double *z, const double *p, double *out);
void hand_jac(const double *z, const double *p, double *out);

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double zs[64][6];
static const double p[4] = {1.0, 2.0, 1.0, 0.1};
static double out[36], ref[36];
static const casadi_real *arg[HEAVY_TOP_MAX_SZ_ARG];
static casadi_real *res[HEAVY_TOP_MAX_SZ_RES];
static casadi_int iw[HEAVY_TOP_MAX_SZ_IW + 1];
static casadi_real w[HEAVY_TOP_MAX_SZ_W + 1];

typedef int (*gen_fn)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int);
typedef void (*hand_fn)(const double *, const double *, double *);

/* best-of-7 ns per call of the generated and the hand-written function, alternated */
static void measure(const char *label, gen_fn gen, hand_fn hand, int n_out, long n)
{
    long i;
    int r, k;
    double best_gen = 1e30, best_hand = 1e30, sum = 0.0, t0, t1, diff = 0.0;
    arg[0] = zs[5];
    gen(arg, res, iw, w, 0);
    for (k = 0; k < n_out; ++k) ref[k] = out[k];
    hand(zs[5], p, out);
    for (k = 0; k < n_out; ++k) diff = fmax(diff, fabs(out[k] - ref[k]));
    for (r = 0; r < 7; ++r) {
        t0 = now();
        for (i = 0; i < n; ++i) {
            arg[0] = zs[i & 63];
            gen(arg, res, iw, w, 0);
            sum += out[0];
        }
        t1 = now();
        if (t1 - t0 < best_gen) best_gen = t1 - t0;
        t0 = now();
        for (i = 0; i < n; ++i) {
            hand(zs[i & 63], p, out);
            sum += out[0];
        }
        t1 = now();
        if (t1 - t0 < best_hand) best_hand = t1 - t0;
    }
    printf("%s_generated %.4f\n%s_hand %.4f\n%s_maxdiff %.3g\nchecksum_%s %.6g\n", label,
           1e9 * best_gen / (double)n, label, 1e9 * best_hand / (double)n, label, diff,
           label, sum);
}

int main(int argc, char **argv)
{
    long n = argc > 1 ? atol(argv[1]) : 10000000L;
    int k, j;
    unsigned long s = 12345u;
    for (k = 0; k < 64; ++k)
        for (j = 0; j < 6; ++j) {
            s = s * 1103515245u + 12345u;
            zs[k][j] = (double)(s % 2000u) / 500.0 - 2.0;
        }
    arg[1] = p;
    res[0] = out;
    measure("rhs", heavy_top_rhs, hand_rhs, 6, n);
#ifdef WITH_JAC
    measure("jac", heavy_top_jac, hand_jac, 36, n / 2);
#endif
    return 0;
}
"""


def c_loop(functions: dict[str, ca.Function], calls: int) -> dict[str, float]:
    """ns per call in one C driver: ``{"rhs_generated", "rhs_hand", "rhs_maxdiff"}`` and, if
    ``functions`` has ``"jac"``, the same for the Jacobian (generated by
    :func:`rpgeom.compile.codegen.export_c`, hand-written in its own translation unit, gcc -O2)."""
    gcc = shutil.which("gcc")
    if gcc is None:
        raise RuntimeError("gcc not on PATH")
    with tempfile.TemporaryDirectory(prefix="rpgeom-bench-") as tmp:
        d = Path(tmp)
        export_c("heavy_top", functions, d, metadata={
            "state": ["L1", "L2", "L3", "G1", "G2", "G3"], "parameters": ["I1", "I3", "xi", "lam"]})
        (d / "hand.c").write_text(HAND_C)
        (d / "driver.c").write_text(DRIVER_C)
        exe = d / "driver"
        jac = ["-DWITH_JAC"] if "jac" in functions else []
        subprocess.run([gcc, "-std=c99", "-O2", *jac, f"-I{d}", str(d / "driver.c"),
                        str(d / "hand.c"), str(d / "heavy_top.c"), "-lm", "-o", str(exe)],
                       check=True)
        out = subprocess.run([str(exe), str(calls)], check=True, capture_output=True,
                             text=True).stdout
    values = {k: float(v) for k, v in (line.split() for line in out.strip().splitlines())}
    for key in ("rhs_maxdiff", "jac_maxdiff"):
        if values.get(key, 0.0) > 1e-12:
            raise AssertionError(f"generated and hand-written C disagree: {key} {values[key]}")
    return values


def c_loop_ns(rhs: ca.Function, calls: int) -> tuple[float, float]:
    """(generated, hand-written) ns per call of the RHS in the C loop."""
    v = c_loop({"rhs": rhs}, calls)
    return v["rhs_generated"], v["rhs_hand"]


def divisions(f: ca.Function) -> int:
    """Division instructions of an SX function (one per evaluation)."""
    return sum(f.instruction_id(k) == ca.OP_DIV for k in range(f.n_instructions()))


def heavy_top_system():
    """The registered heavy top (C = lam x) at p = P, or None without the plug-in."""
    try:
        sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "systems"))
        from rpgeom import systems
        return systems.get("heavy_top", entropy="linear", I1=1, I3=2, xi=1, lam=0.1)
    except (ImportError, KeyError):
        return None


def part1(rhs: ca.Function) -> None:
    z, p = Z0.copy(), P.copy()
    out = np.zeros(6)
    assert np.allclose(numpy_rhs(0, z), scalar_rhs(0, z))
    assert np.allclose(numpy_components_rhs(0, z), scalar_rhs(0, z))
    assert np.allclose(np.array(rhs(z, p)).ravel(), scalar_rhs(0, z))
    buf, evaluate = rhs.buffer()
    buf.set_arg(0, memoryview(z))
    buf.set_arg(1, memoryview(p))
    buf.set_res(0, memoryview(out))
    evaluate()
    assert np.allclose(out, scalar_rhs(0, z))

    rows = [
        ("(a) numpy RHS (np.cross)", best_ns(lambda: numpy_rhs(0, z), 20000)),
        ("    numpy RHS, cross products by hand", best_ns(lambda: numpy_components_rhs(0, z),
                                                           20000)),
        ("    scalar-float Python RHS", best_ns(lambda: scalar_rhs(0, z), 100000)),
        ("(b) CasADi SX Function, f(z, p)", best_ns(lambda: rhs(z, p), 5000)),
        ("(b) CasADi SX Function, f.buffer()", best_ns(evaluate, 200000)),
    ]
    top = heavy_top_system()
    calls = 5_000_000
    v = c_loop({"rhs": rhs}, calls)
    rows += [(f"(c0) C of a hand-built CasADi RHS ({divisions(rhs)} div)", v["rhs_generated"]),
             ("(d0) hand-written C RHS, driver of (c0)", v["rhs_hand"])]
    if top is not None:
        w = c_loop({"rhs": top.rhs, "jac": top.jac}, calls)
        gen, jac, jac_hand = w["rhs_generated"], w["jac_generated"], w["jac_hand"]
        rows += [(f"(c) `rpgeom codegen` rhs ({divisions(top.rhs)} div)", gen),
                 ("(d) hand-written C RHS (3 div), same driver", w["rhs_hand"]),
                 (f"(e) `rpgeom codegen` jac ({divisions(top.jac)} div)", jac),
                 ("(f) hand-written C Jacobian (2 div)", jac_hand)]
    print("Heavy-top RHS, ns per call (C rows: gcc -O2 drivers, best of 7, alternated)")
    print(f"  {'variant':<44}{'ns/call':>10}")
    for label, ns in rows:
        print(f"  {label:<44}{ns:>10.2f}")
    print(f"  ratio (c0)/(d0) = {v['rhs_generated'] / v['rhs_hand']:.2f}")
    if top is not None:
        print(f"  ratio (c)/(d)  = {gen / w['rhs_hand']:.2f}   (target <= 1.2)")
        print(f"  ratio (e)/(f)  = {jac / jac_hand:.2f}   (target <= 1.5)")
    else:
        print("  (c), (e) skipped: the rpgeom_systems plug-in (heavy_top) is not importable")


def part2(rhs: ca.Function) -> None:
    t_ref, ref = best_s(lambda: solve_ivp(scalar_rhs, (0, T_END), Z0, method="DOP853",
                                          rtol=1e-13, atol=1e-15, t_eval=GRID), 1)
    z_ref = ref.y.T  # (201, 6)

    def err(zs_grid):
        """(final-state error, max error over the output grid), max-norms."""
        d = np.abs(np.asarray(zs_grid) - z_ref)
        return float(d[-1].max()), float(d.max())

    results = []
    for label, fn in (("scipy DOP853, numpy RHS", numpy_rhs), ("scipy DOP853, scalar RHS",
                                                               scalar_rhs)):
        t, sol = best_s(lambda fn=fn: solve_ivp(fn, (0, T_END), Z0, method="DOP853", rtol=RTOL,
                                                atol=ATOL, t_eval=GRID), 3)
        results.append((label, t, err(sol.y.T)))

    zs, ps = ca.SX.sym("z", 6), ca.SX.sym("p", 4)
    dae = {"x": zs, "p": ps, "ode": rhs(zs, ps)}
    cvodes = ca.integrator("cvodes", "cvodes", dae, 0.0, list(GRID), {
        "reltol": RTOL, "abstol": ATOL, "linear_multistep_method": "adams",
        "max_num_steps": 1_000_000})
    t, out = best_s(lambda: cvodes(x0=Z0, p=P)["xf"], 5)
    results.append(("CasADi CVODES (Adams), uncompiled", t, err(np.array(out).T)))

    builds = {}
    for r_tol in (RTOL, RTOL / 10):
        t0 = time.perf_counter()
        integ = compiled_integrator(rhs, grid=GRID, rtol=r_tol, atol=r_tol * 1e-2)
        builds[r_tol] = (time.perf_counter() - t0, integ.cache_hit)
        integ(Z0, P)
        t, out = best_s(lambda integ=integ: integ(Z0, P), 20)
        results.append((f"compiled erk RK5(4), rtol {r_tol:.0e}", t, err(out)))

    print()
    print("Figure-1 trajectory, t in [0, 200], 201 outputs, rtol 1e-10 / atol 1e-12 unless noted")
    print(f"  reference: scipy DOP853 rtol 1e-13 atol 1e-15, scalar RHS ({t_ref:.2f} s)")
    print(f"  {'integrator':<40}{'time [ms]':>12}{'final error':>14}{'max on grid':>14}")
    for label, t, (e, e_grid) in results:
        print(f"  {label:<40}{t * 1e3:>12.3f}{e:>14.2e}{e_grid:>14.2e}")
    for r_tol, (t, hit) in builds.items():
        print(f"  compiled erk rtol {r_tol:.0e}: construction {t * 1e3:.0f} ms "
              f"({'cache hit' if hit else 'compiled now'})")

    (t_np, (e_np, _)), (t_sc, (e_sc, _)) = results[0][1:], results[1][1:]
    (t_c, (e_c, _)), (t_m, (e_m, _)) = results[3][1:], results[4][1:]
    print()
    print("Speed-ups of the compiled path")
    print(f"  same tolerances (rtol 1e-10):    {t_np / t_c:7.0f}x vs DOP853+numpy, "
          f"{t_sc / t_c:5.0f}x vs DOP853+scalar (error {e_c:.1e} vs {e_sc:.1e})")
    better = e_m <= max(e_np, e_sc) * 1.05
    print(f"  erk rtol 1e-11 (error {e_m:.1e}, {'<=' if better else '>'} DOP853's):"
          f" {t_np / t_m:5.0f}x vs DOP853+numpy, {t_sc / t_m:5.0f}x vs DOP853+scalar")
    print("  targets: >= 100x vs DOP853+numpy, >= 20x vs DOP853+scalar at equal or better "
          "accuracy")


def main() -> None:
    t0 = time.perf_counter()
    rhs = casadi_rhs()
    part1(rhs)
    part2(rhs)
    print(f"\n(total benchmark time {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
