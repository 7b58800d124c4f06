"""Benchmark of rpgeom as a user calls it, beside its peers, in one run (not a test).

Run ``python benchmarks/bench_as_called.py`` (with rpgeom importable). Every figure in a
table is measured in the same process, interleaved, best of ``REPEAT`` runs.

Part 1, the figure-1 trajectory: the heavy top from ``rpgeom_systems`` (C = lam x,
lam = 0.1), z0 = L(1, 0, 4.2), Gamma(1, 0, 2.8), t in [0, 200], the default output grid
(1001 samples), rtol 1e-10 / atol 1e-12.  Rows: ``top.simulate(...)`` as called (state
check, compiled-loop lookup, integration, sample checks, invariants, the Trajectory, the
entropy monitor) for the default method (``dopri5``: the compiled Dormand-Prince 5(4)
loop with dense output and the stiffness switch, the invariants evaluated in the same
call), ``cvodes``, ``erk`` and ``midpoint``; the integrators alone on the same grid (the
compiled dopri5 loop: no checks, no invariants, no lookup; the bare CasADi integrators,
the result left as CasADi's DM, not converted to numpy); scipy DOP853 with a numpy RHS;
numba Dormand-Prince 5(4) (the same pair; its error test is the max norm and it ends a
step at every sample, where dopri5 uses DOPRI5's RMS norm and interpolates) and numba RK4
(dt 0.02, the midpoint's step).  Errors: largest deviation on the grid from scipy DOP853
at rtol 1e-13.  The numba rows are skipped, with the reason printed, when numba is not
installed (``pip install rpgeom[bench]``).

Part 1, warm: the default ``simulate``, its loop alone and numba DP5(4) again, each call
repeated 100 times in a row (three interleaved rounds, best): the cost in a user's loop,
where the interleaved rows above start every call with cold caches.

Part 1b, the stiff heavy top (lam = 1e8, t = 10): ``simulate()`` with defaults (Hairer's
stiffness test switches to CVODES BDF, stats say where), ``method='cvodes'``, and
``method='erk'`` (no stiffness test: it fails at its step budget), each timed once, warm.

Part 2, the right-hand side ``rpgeom codegen`` writes (``top.rhs``: the system's own SX
function) against the hand-written C RHS, both in the C loop of ``bench_rhs.py``.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "systems"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_rhs  # noqa: E402

from rpgeom import systems  # noqa: E402
from rpgeom.compile.compiled import compiled_integrator  # noqa: E402
from rpgeom.compile.dopri import dopri_loop  # noqa: E402

REPEAT = 7
Z0 = np.array([1.0, 0.0, 4.2, 1.0, 0.0, 2.8])
T_END, RTOL, ATOL, N_OUT = 200.0, 1e-10, 1e-12, 1000
GRID = np.linspace(0.0, T_END, N_OUT + 1)

try:
    import numba
    NUMBA_REASON = ""
except ImportError:  # the bench extra is not installed
    numba = None
    NUMBA_REASON = "numba is not installed (pip install 'rpgeom[bench]')"


def _numba_integrators():
    """(dp54(z0, grid, rtol, atol), rk4(z0, grid, dt)) compiled by numba."""
    njit = numba.njit(cache=False, fastmath=False)

    @njit
    def f(z, out):
        i1, i3, xi, lam = 1.0, 2.0, 1.0, 0.1
        w1, w2, w3 = z[0] / i1, z[1] / i1, z[2] / i3
        ww = w1 * w1 + w2 * w2 + w3 * w3
        wg = w1 * z[3] + w2 * z[4] + w3 * z[5]
        out[0] = z[1] * w3 - z[2] * w2 + xi * z[4] + lam * (ww * z[3] - wg * w1)
        out[1] = z[2] * w1 - z[0] * w3 - xi * z[3] + lam * (ww * z[4] - wg * w2)
        out[2] = z[0] * w2 - z[1] * w1 + lam * (ww * z[5] - wg * w3)
        out[3] = z[4] * w3 - z[5] * w2
        out[4] = z[5] * w1 - z[3] * w3
        out[5] = z[3] * w2 - z[4] * w1

    a = np.array([[0, 0, 0, 0, 0, 0], [1 / 5, 0, 0, 0, 0, 0], [3 / 40, 9 / 40, 0, 0, 0, 0],
                  [44 / 45, -56 / 15, 32 / 9, 0, 0, 0],
                  [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0],
                  [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0]])
    b5 = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0])
    b4 = np.array([5179 / 57600, 0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100,
                   1 / 40])

    @njit
    def dp54(z0, grid, rtol, atol):
        n = z0.size
        out = np.empty((grid.size, n))
        out[0] = z0
        k = np.zeros((7, n))
        y, yn, tmp = z0.copy(), np.empty(n), np.empty(n)
        t, h = grid[0], 1e-3
        for m in range(1, grid.size):
            while t < grid[m]:
                step = min(h, grid[m] - t)
                f(y, k[0])
                for s in range(1, 7):
                    for i in range(n):
                        acc = y[i]
                        for r in range(s):
                            acc += step * (a[s, r] if s < 6 else b5[r]) * k[r, i]
                        tmp[i] = acc
                    f(tmp, k[s])
                err = 0.0
                for i in range(n):
                    acc5, acc4 = y[i], y[i]
                    for r in range(7):
                        acc5 += step * b5[r] * k[r, i]
                        acc4 += step * b4[r] * k[r, i]
                    yn[i] = acc5
                    e = abs(acc5 - acc4) / (atol + rtol * max(abs(y[i]), abs(acc5)))
                    err = max(err, e)
                if err <= 1.0:
                    t += step
                    y[:] = yn
                h = step * min(5.0, max(0.2, 0.9 * (err + 1e-300) ** -0.2))
            out[m] = y
        return out

    @njit
    def rk4(z0, grid, dt):
        n = z0.size
        out = np.empty((grid.size, n))
        out[0] = z0
        y = z0.copy()
        k1, k2, k3, k4, tmp = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        for m in range(1, grid.size):
            sub = max(1, int(round((grid[m] - grid[m - 1]) / dt)))
            h = (grid[m] - grid[m - 1]) / sub
            for _ in range(sub):
                f(y, k1)
                tmp[:] = y + 0.5 * h * k1
                f(tmp, k2)
                tmp[:] = y + 0.5 * h * k2
                f(tmp, k3)
                tmp[:] = y + h * k3
                f(tmp, k4)
                y += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            out[m] = y
        return out

    return dp54, rk4


def _rows(top):
    """{label: callable returning the (1001, 6) samples}, all warmed up."""
    p = top.parameter_vector
    ci = compiled_integrator(top.rhs, grid=GRID[1:], t0=0.0, method="erk", rtol=RTOL,
                             atol=ATOL)
    z, pp = top.rhs.sx_in()
    cv = ca.integrator("F", "cvodes", {"x": z, "p": pp, "ode": top.rhs(z, pp)}, 0.0,
                       list(GRID[1:]), {"abstol": ATOL, "reltol": RTOL,
                                        "linear_multistep_method": "adams",
                                        "max_num_steps": 100_000})

    loop = dopri_loop(top.rhs, top.invariants)
    rows = {
        "simulate() default (dopri5), as called": lambda: top.simulate(Z0, T_END).z,
        "compiled dopri5 loop alone": lambda: loop.run(Z0, p, GRID, RTOL, ATOL).samples,
        "simulate(method='cvodes'), as called":
            lambda: top.simulate(Z0, T_END, method="cvodes").z,
        "CVODES integrator alone": lambda: cv(x0=Z0, p=p)["xf"],
        "simulate(method='erk'), as called": lambda: top.simulate(Z0, T_END, method="erk").z,
        "compiled erk integrator alone": lambda: ci.function(x0=Z0, p=p)["xf"],
        "simulate(method='midpoint'), as called":
            lambda: top.simulate(Z0, T_END, method="midpoint").z,
        "scipy DOP853 + numpy RHS": lambda: solve_ivp(
            bench_rhs.numpy_rhs, (0, T_END), Z0, method="DOP853", t_eval=GRID, rtol=RTOL,
            atol=ATOL).y.T,
    }
    if numba is not None:
        dp54, rk4 = _numba_integrators()
        rows["numba Dormand-Prince 5(4)"] = lambda: dp54(Z0, GRID, RTOL, ATOL)
        rows["numba RK4, dt 0.02"] = lambda: rk4(Z0, GRID, 0.02)
    for fn in rows.values():
        fn()
    return rows


def part1() -> dict[str, float]:
    top = systems.get("heavy_top", entropy="linear", I1=1, I3=2, xi=1, lam=0.1)
    ref = solve_ivp(lambda t, z: bench_rhs.scalar_rhs(t, z), (0, T_END), Z0, method="DOP853",
                    t_eval=GRID, rtol=1e-13, atol=1e-15).y.T
    rows = _rows(top)
    best = {k: np.inf for k in rows}
    for _ in range(REPEAT):  # interleaved: load changes hit every row alike
        for k, fn in rows.items():
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    print("Figure-1 trajectory as called, t = 200, 1001 samples, rtol 1e-10 / atol 1e-12")
    print(f"  {'work':<44}{'time [ms]':>11}{'max error on grid':>19}   (target <= 1e-8)")
    for k, fn in rows.items():
        got = fn()  # the integrators alone give CasADi's DM (not converted in the timing)
        got = np.vstack([Z0, np.asarray(got).T]) if isinstance(got, ca.DM) else got
        print(f"  {k:<44}{best[k] * 1e3:>11.3f}{np.abs(got - ref).max():>19.2e}")
    if NUMBA_REASON:
        print(f"  (numba rows skipped: {NUMBA_REASON})")
    mid = top.simulate(Z0, T_END, method="midpoint")
    drifts = {n: mid.drift(n, relative=True) for n in ("H", "Gamma^2")}
    b = best
    dflt, alone = b["simulate() default (dopri5), as called"], b["compiled dopri5 loop alone"]
    erk = b["simulate(method='erk'), as called"]
    print("  ratios:")
    _ratio("simulate default / compiled dopri5 loop alone", dflt / alone, 1.5)
    _ratio("simulate cvodes / CVODES alone", b["simulate(method='cvodes'), as called"]
           / b["CVODES integrator alone"], 1.5)
    _ratio("simulate erk / compiled erk alone", erk / b["compiled erk integrator alone"], 1.5)
    print(f"    {'scipy DOP853+numpy / simulate default':<46}"
          f"{b['scipy DOP853 + numpy RHS'] / dflt:6.0f}   (target >= 100)")
    _ratio("simulate midpoint / simulate erk",
           b["simulate(method='midpoint'), as called"] / erk, 3.0,
           f"; midpoint drifts H {drifts['H']:.1e}, |Gamma|^2 {drifts['Gamma^2']:.1e} "
           "(target <= 1e-12)")
    if numba is not None:
        peer = b["numba Dormand-Prince 5(4)"]
        _ratio("simulate default / numba DP5(4)", dflt / peer, 1.0)
        _ratio("compiled dopri5 loop alone / numba DP5(4)", alone / peer, 0.8)
        _ratio("simulate erk / numba DP5(4)", erk / peer, 3.0)
    return best


def part1_warm(top) -> None:
    """The default path, its loop and numba DP5(4), each call repeated (warm caches)."""
    if numba is None:
        return
    p = top.parameter_vector
    loop = dopri_loop(top.rhs, top.invariants)
    dp54, _ = _numba_integrators()
    rows = {"simulate() default (dopri5), as called": lambda: top.simulate(Z0, T_END),
            "compiled dopri5 loop alone": lambda: loop.run(Z0, p, GRID, RTOL, ATOL),
            "numba Dormand-Prince 5(4)": lambda: dp54(Z0, GRID, RTOL, ATOL)}
    best = dict.fromkeys(rows, np.inf)
    for _ in range(3):  # rounds interleaved; inside a round one row repeated 100 times
        for k, fn in rows.items():
            for _ in range(100):
                t0 = time.perf_counter()
                fn()
                best[k] = min(best[k], time.perf_counter() - t0)
    print("\nThe same, each call repeated (warm caches: a user's loop), best of 300")
    for k, v in best.items():
        print(f"  {k:<44}{v * 1e3:>11.3f}")
    peer = best["numba Dormand-Prince 5(4)"]
    _ratio("simulate default / numba DP5(4), warm",
           best["simulate() default (dopri5), as called"] / peer, 1.0)
    _ratio("compiled dopri5 loop alone / numba DP5(4), warm",
           best["compiled dopri5 loop alone"] / peer, 0.8)


def _ratio(label: str, value: float, target: float, tail: str = "") -> None:
    verdict = "met" if value <= target else f"missed by {100 * (value / target - 1):.0f} %"
    print(f"    {label:<46}{value:6.2f}   (target <= {target:g}: {verdict}){tail}")


def part1b() -> None:
    stiff = systems.get("heavy_top", lam=1e8)
    print("\nStiff heavy top, lam = 1e8, t = 10 (each run once, warm)")
    for label, kwargs in (("simulate() default (dopri5)", {}),
                          ("simulate(method='cvodes')", {"method": "cvodes"}),
                          ("simulate(method='erk')", {"method": "erk"})):
        stiff.simulate(Z0, 10.0, **kwargs)  # compile, load, the gate's proofs
        t0 = time.perf_counter()
        traj = stiff.simulate(Z0, 10.0, **kwargs)
        took = time.perf_counter() - t0
        switch = traj.stats.get("stiff_switch")
        note = (f"; switched to {switch['to']} at t = {switch['t']:.3g} after "
                f"{traj.stats['n_steps']} steps" if switch else "")
        print(f"  {label:<30}{took * 1e3:9.1f} ms  {traj.status}{note}"
              f"{'' if traj.ok else ': ' + traj.message[:90]}")


def part2() -> None:
    top = systems.get("heavy_top", entropy="linear", I1=1, I3=2, xi=1, lam=0.1)
    divs = sum(top.rhs.instruction_id(k) == ca.OP_DIV for k in range(top.rhs.n_instructions()))
    gen, hand = bench_rhs.c_loop_ns(top.rhs, 2_000_000)
    print()
    print("Heavy-top RHS in a C loop: what `rpgeom codegen` writes (top.rhs) vs hand-written C")
    print(f"  generated (top.rhs, {divs} divisions) {gen:8.2f} ns/call")
    print(f"  hand-written C (3 divisions)       {hand:8.2f} ns/call")
    print(f"  ratio {gen / hand:.2f}   (target <= 1.2)")


def main() -> None:
    t0 = time.perf_counter()
    print(f"load {os.getloadavg()[0]:.2f} (1-minute average) at the start")
    part1()
    part1_warm(systems.get("heavy_top", entropy="linear", I1=1, I3=2, xi=1, lam=0.1))
    part1b()
    part2()
    print(f"\n(total benchmark time {time.perf_counter() - t0:.1f} s, load "
          f"{os.getloadavg()[0]:.2f} at the end; machine shared, ratios measured in one run)")


if __name__ == "__main__":
    main()
