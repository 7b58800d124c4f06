"""The inputs of a batch: initial states, parameter rows, the domain mask (validated)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy

if TYPE_CHECKING:
    from rpgeom.dynamics.model import NumericModel

__all__ = ["initial_states", "parameter_rows", "in_domain"]


def initial_states(system: NumericModel, z0s: Any) -> np.ndarray:
    """Initial states as a finite ``(N, n)`` array (a single ``(n,)`` state is accepted)."""
    z = np.asarray(z0s, dtype=float)
    if z.ndim == 1:
        z = z[None, :]
    if z.ndim != 2 or z.shape[1] != system.dim:
        raise ValueError(f"z0s must have shape (N, {system.dim}) "
                         f"({', '.join(system.state_names)}), got {np.shape(z0s)}")
    if z.shape[0] == 0:
        raise ValueError("z0s is empty")
    bad = np.flatnonzero(~np.all(np.isfinite(z), axis=1))
    if bad.size:
        raise ValueError(f"initial state {bad[0]} is not finite: {z[bad[0]]}")
    return z


def parameter_rows(system: NumericModel, params: Any, n_traj: int) -> np.ndarray:
    """Parameter rows ``(N, n_p)`` from None, a vector, an array or a name -> value(s) mapping.

    Rows must be finite and satisfy the system's parameter constraints.
    """
    names = system.parameter_names
    base = system.parameter_vector
    if params is None:
        p = np.tile(base, (n_traj, 1))
    elif isinstance(params, Mapping):
        unknown = [k for k in params if k not in names]
        if unknown:
            raise KeyError(f"system {system.name!r} has no parameter {unknown[0]!r} "
                           f"(parameters: {', '.join(names)})")
        p = np.tile(base, (n_traj, 1))
        for k, v in params.items():
            v = np.asarray(v, dtype=float)
            if v.ndim > 1 or (v.ndim == 1 and v.size != n_traj):
                raise ValueError(f"parameter {k}: give a number or {n_traj} values")
            p[:, names.index(k)] = v
    else:
        p = np.asarray(params, dtype=float)
        if p.ndim == 1:
            if p.size != len(names):
                raise ValueError(f"a parameter vector has {len(names)} entries "
                                 f"({', '.join(names)}), got {p.size}")
            p = np.tile(p, (n_traj, 1))
        elif p.shape != (n_traj, len(names)):
            raise ValueError(f"params must have shape ({n_traj}, {len(names)}) "
                             f"({', '.join(names)}), got {p.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(p), axis=1))
    if bad.size:
        raise ValueError(f"parameter row {bad[0]} is not finite: {p[bad[0]]}")
    # parameter constraints are optional in the model protocol (rpgeom.dynamics.model)
    for c in getattr(system, "parameter_constraints", ()):
        fn = sympy.lambdify(system.parameter_symbols, c.expression, "numpy")  # type: ignore[attr-defined]
        val = np.broadcast_to(np.asarray(fn(*p.T), dtype=float), (n_traj,))
        bad = np.flatnonzero(~(val > 0))
        if bad.size:
            raise ValueError(f"invalid parameters in row {bad[0]}: {c.description} "
                             f"(got {c.expression} = {val[bad[0]]:g})")
    return np.ascontiguousarray(p)


def in_domain(system: NumericModel, z: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``(N,)`` mask of the states inside every state constraint."""
    ok = np.ones(z.shape[0], dtype=bool)
    for f in system.constraint_functions:
        val = np.asarray(f.map(z.shape[0])(z.T, p.T)).reshape(-1)
        ok &= val > 0
    return ok
