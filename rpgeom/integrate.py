r"""Simulation of metriplectic systems: CasADi integrators and a structure-preserving step.

Methods
-------
``"cvodes"`` (default)
    SUNDIALS CVODES through CasADi, Adams–Moulton multistep (the heavy top is not
    stiff; BDF is slower and less accurate there), adaptive to ``rtol``/``atol``.
``"erk"``
    CasADi's adaptive Runge–Kutta 5(4) integrator, generated as C for the whole
    integration loop and compiled (cached by source hash; see :mod:`rpgeom.compiled`).
    Falls back, with a warning, to the same integrator uncompiled when no C compiler is
    found.
``"midpoint"``
    Implicit midpoint rule :math:`z_1 = z_0 + h f(\tfrac{z_0+z_1}{2})` with a fixed step
    ``dt``, solved by CasADi's Newton rootfinder to ``newton_tol``. It conserves every
    quadratic invariant of the flow up to the solver tolerance and rounding (for the
    heavy top: :math:`H` and :math:`|\Gamma|^2`).

A trajectory that leaves the state domain (e.g. :math:`\Gamma\cdot L \le 0` for a
logarithmic entropy), diverges (non-finite or :math:`|z| >` ``max_norm``) or whose
integrator fails stops there: the result keeps the part computed, ``status`` says
what happened and at which time, and no NaN is ever returned as a state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, final

import casadi as ca
import numpy as np

if TYPE_CHECKING:
    from .system import MetriplecticSystem

__all__ = ["Trajectory", "simulate", "METHODS"]

METHODS = ("cvodes", "erk", "midpoint")


@final
@dataclass(frozen=True, eq=False)
class Trajectory:
    """A computed trajectory.

    Attributes
    ----------
    t : (m,) array
    z : (m, n) array, rows are states at ``t``
    state_names : list of str
    invariants : dict name -> (m,) array (H, S and the monitored Casimirs)
    conserved : list of str, the names the flow must keep
    status : ``"ok"``, ``"left_domain"``, ``"diverged"`` or ``"failed"``
    message : str, what happened (and when) if not ok
    stats : dict, solver statistics
    """

    t: np.ndarray
    z: np.ndarray
    state_names: list[str]
    invariants: dict[str, np.ndarray]
    conserved: list[str]
    status: str = "ok"
    message: str = ""
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def final(self) -> np.ndarray:
        return self.z[-1]

    @property
    def entropy(self) -> np.ndarray:
        return self.invariants["S"]

    def drift(self, name: str, relative: bool = False) -> float:
        """Maximal :math:`|I(t) - I(0)|` along the trajectory (relative to :math:`|I(0)|` if asked)."""
        v = self.invariants[name]
        d = float(np.max(np.abs(v - v[0])))
        return d / abs(float(v[0])) if relative and v[0] != 0 else d

    def max_drifts(self) -> dict[str, float]:
        """Maximal absolute drift of each conserved invariant."""
        return {n: self.drift(n) for n in self.conserved}

    def entropy_monotone(self, tol: float = 1e-9) -> bool:
        """Whether S never decreases by more than ``tol * max(1, |S|)`` between samples."""
        s = self.entropy
        return bool(np.all(np.diff(s) >= -tol * max(1.0, float(np.abs(s).max()))))

    def to_csv(self, path: Any) -> None:
        """Write t, states and invariants as CSV (atomically: temp file then rename)."""
        import os
        import tempfile

        cols = ["t", *self.state_names, *self.invariants]
        data = np.column_stack([self.t, self.z, *self.invariants.values()])
        path = os.fspath(path)
        d = os.path.dirname(os.path.abspath(path))
        fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(",".join(cols) + "\n")
                np.savetxt(fh, data, delimiter=",", fmt="%.17g")
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise


def _grid(t_final: float, n_out: int) -> np.ndarray:
    return np.linspace(0.0, t_final, n_out + 1)


def simulate(system: MetriplecticSystem, z0: Sequence[float], t_final: float, *,
             method: str = "cvodes", rtol: float = 1e-10, atol: float = 1e-12,
             n_out: int = 1000, dt: float | None = None, newton_tol: float = 1e-15,
             max_norm: float = 1e8, segments: int = 20,
             params: dict[str, float] | None = None) -> Trajectory:
    """Integrate ``system`` from ``z0`` over ``[0, t_final]``.

    Parameters
    ----------
    method : {"cvodes", "erk", "midpoint"}
    rtol, atol : tolerances of CVODES.
    n_out : number of output intervals (``n_out + 1`` samples including t = 0).
    dt : step of the midpoint rule (default ``t_final / n_out / 10``).
    newton_tol : absolute tolerance of the midpoint rule's Newton solve.
    max_norm : a state with larger Euclidean norm counts as diverged.
    segments : CVODES is run segment by segment so a failure keeps what was computed.
    params : parameter values overriding the system's.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r} (methods: {', '.join(METHODS)})")
    if not (isinstance(t_final, (int, float)) and math.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final must be a positive finite number, got {t_final!r}")
    if not (rtol > 0 and atol > 0):
        raise ValueError(f"tolerances must be positive (rtol={rtol}, atol={atol})")
    if n_out < 1:
        raise ValueError(f"n_out must be >= 1, got {n_out}")
    if params:
        system = system.with_parameters(**params)
    z = system.check_state(z0)
    p = system.parameter_vector
    grid = _grid(float(t_final), int(n_out))
    if method in ("cvodes", "erk"):
        run = _run_cvodes if method == "cvodes" else _run_erk
        ts, zs, status, msg, stats = run(system, z, p, grid, rtol, atol, segments, max_norm)
    else:
        h = float(dt) if dt is not None else float(t_final) / n_out / 10
        if not (h > 0 and math.isfinite(h)):
            raise ValueError(f"dt must be positive, got {dt!r}")
        ts, zs, status, msg, stats = _run_midpoint(system, z, p, grid, h, newton_tol, max_norm)
    inv = system.invariants.map(len(ts))(np.asarray(zs).T, np.tile(p[:, None], (1, len(ts))))
    invariants = {n: np.asarray(v).reshape(-1) for n, v in zip(system.invariant_names, inv,
                                                                strict=True)}
    return Trajectory(np.asarray(ts), np.asarray(zs), system.state_names, invariants,
                      list(system.conserved), status, msg, stats)


def _check_rows(system: MetriplecticSystem, ts: np.ndarray, zs: np.ndarray, p: np.ndarray,
                max_norm: float) -> tuple[int, str, str]:
    """Index of the first bad row (or len), with the status and message."""
    for r in range(zs.shape[0]):
        row = zs[r]
        if not np.all(np.isfinite(row)) or float(np.linalg.norm(row)) > max_norm:
            return r, "diverged", (f"the state diverged (|z| > {max_norm:g} or not finite) "
                                   f"at t = {ts[r]:.6g}")
        for c, f in zip(system.state_constraints, system._constraint_functions, strict=True):
            if not float(f(row, p)) > 0:
                return r, "left_domain", (f"the trajectory left the domain ({c.description}) "
                                          f"at t = {ts[r]:.6g}")
    return zs.shape[0], "ok", ""


def _run_segments(system: MetriplecticSystem, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                  segments: int, max_norm: float, make: Any, stats: dict[str, Any]
                  ) -> tuple[list[float], list[np.ndarray], str, str, dict[str, Any]]:
    """Run an integrator segment by segment; ``make(local_grid)`` gives ``f(z, p) -> (m, n)``.

    Segments keep what was computed when the integrator fails, and let every sample be
    checked (finite, bounded, inside the domain) before it is accepted.
    """
    n = len(grid) - 1
    per = max(1, math.ceil(n / max(1, segments)))
    ts, zs = [float(grid[0])], [z0.copy()]
    cache: dict[int, Any] = {}
    k = 0
    z = z0
    while k < n:
        m = min(per, n - k)
        # the grid is uniform, so segments of equal length share one integrator
        if m not in cache:
            cache[m] = make(grid[k + 1:k + m + 1] - grid[k])
        try:
            out = cache[m](z, p)
        except RuntimeError as err:
            first = str(err).strip().splitlines()[-1] if str(err).strip() else "integrator error"
            return ts, zs, "failed", (f"{stats['method']} failed between t = {grid[k]:.6g} and "
                                      f"t = {grid[k + m]:.6g}: {first}"), stats
        seg_t = grid[k + 1:k + m + 1]
        bad, status, msg = _check_rows(system, seg_t, out, p, max_norm)
        ts.extend(float(t) for t in seg_t[:bad])
        zs.extend(out[:bad])
        if status != "ok":
            return ts, zs, status, msg, stats
        z = out[-1]
        k += m
    return ts, zs, "ok", "", stats


def _run_cvodes(system: MetriplecticSystem, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                rtol: float, atol: float, segments: int, max_norm: float
                ) -> tuple[list[float], list[np.ndarray], str, str, dict[str, Any]]:
    zs_sym = ca.SX.sym("z", system.dim)
    ps_sym = ca.SX.sym("p", len(p))
    dae = {"x": zs_sym, "p": ps_sym, "ode": system.rhs(zs_sym, ps_sym)}
    opts = {"abstol": atol, "reltol": rtol, "linear_multistep_method": "adams",
            "max_num_steps": 1_000_000}
    stats: dict[str, Any] = {"method": "cvodes", "rtol": rtol, "atol": atol}

    def make(local: np.ndarray) -> Any:
        f = ca.integrator("F", "cvodes", dae, 0.0, list(local), opts)
        return lambda z, pp: np.asarray(f(x0=z, p=pp)["xf"]).T

    return _run_segments(system, z0, p, grid, segments, max_norm, make, stats)


def _run_erk(system: MetriplecticSystem, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
             rtol: float, atol: float, segments: int, max_norm: float
             ) -> tuple[list[float], list[np.ndarray], str, str, dict[str, Any]]:
    from .compiled import compiled_integrator

    stats: dict[str, Any] = {"method": "erk", "rtol": rtol, "atol": atol}

    def make(local: np.ndarray) -> Any:
        ci = compiled_integrator(system.rhs, grid=list(local), t0=0.0, method="erk",
                                 rtol=rtol, atol=atol)
        stats["compiled"] = ci.compiled
        stats["cache_hit"] = ci.cache_hit
        return lambda z, pp: np.asarray(ci.function(x0=z, p=pp)["xf"]).T

    return _run_segments(system, z0, p, grid, segments, max_norm, make, stats)


def midpoint_solver(system: MetriplecticSystem, newton_tol: float = 1e-15) -> ca.Function:
    """``step(z0, p, h) -> z1`` of the implicit midpoint rule via CasADi's Newton rootfinder."""
    # Unknown: the increment d = z1 - z0. It is small, so the Newton residual is
    # measured (and rounded) on the scale of one step, not of the state.
    d = ca.SX.sym("d", system.dim)
    z0 = ca.SX.sym("z0", system.dim)
    p = ca.SX.sym("p", len(system.parameters))
    h = ca.SX.sym("h")
    res = d - h * system.rhs(z0 + d / 2, p)
    g = ca.Function("g", [d, ca.vertcat(z0, p, h)], [res])
    rf = ca.rootfinder("midpoint_newton", "newton", g,
                       {"abstol": newton_tol, "abstolStep": 1e-17, "max_iter": 50,
                        "error_on_fail": True})
    guess = h * system.rhs(z0, p)
    return ca.Function("midpoint", [z0, p, h], [z0 + rf(guess, ca.vertcat(z0, p, h))],
                       ["z", "p", "dt"], ["z_next"])


def _run_midpoint(system: MetriplecticSystem, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                  h: float, newton_tol: float, max_norm: float
                  ) -> tuple[list[float], list[np.ndarray], str, str, dict[str, Any]]:
    step = midpoint_solver(system, newton_tol)
    out_dt = grid[1] - grid[0]
    sub = max(1, int(round(out_dt / h)))
    h_eff = out_dt / sub
    # one output interval = `sub` midpoint steps, unrolled by mapaccum inside CasADi
    block = step.mapaccum("block", sub, [0], [0])
    ts, zs = [float(grid[0])], [z0.copy()]
    stats: dict[str, Any] = {"method": "midpoint", "dt": h_eff, "n_steps": 0,
                             "newton_tol": newton_tol}
    z = z0
    n = len(grid) - 1
    chunk = 50
    k = 0
    while k < n:
        m = min(chunk, n - k)
        rows = []
        try:
            for _ in range(m):
                traj = np.asarray(block(z, ca.repmat(p, 1, sub), ca.repmat(h_eff, 1, sub)))
                z = traj[:, -1]
                rows.append(z.copy())
                if not np.all(np.isfinite(z)):
                    break
        except RuntimeError as err:
            seg_t = grid[k + 1:k + 1 + len(rows)]
            bad, _, _ = _check_rows(system, seg_t, np.array(rows).reshape(-1, system.dim), p,
                                    max_norm)
            ts.extend(float(t) for t in seg_t[:bad])
            zs.extend(rows[:bad])
            msg = str(err).strip().splitlines()[-1] if str(err).strip() else "Newton failed"
            return ts, zs, "failed", (f"the midpoint Newton solve failed after t = {ts[-1]:.6g}: "
                                      f"{msg}"), stats
        seg_t = grid[k + 1:k + 1 + len(rows)]
        arr = np.array(rows).reshape(-1, system.dim)
        bad, status, msg = _check_rows(system, seg_t, arr, p, max_norm)
        ts.extend(float(t) for t in seg_t[:bad])
        zs.extend(arr[:bad])
        stats["n_steps"] += bad * sub
        if status != "ok":
            return ts, zs, status, msg, stats
        k += m
    return ts, zs, "ok", "", stats
