r"""Checks of computed samples, vectorised: finite, bounded, inside the state domain.

:func:`check_rows` finds the first sample of a run that diverged or left the domain with
numpy over the whole array and one mapped CasADi call per constraint;
:func:`check_invariants` the first sample where an invariant (H, S, a Casimir) is not
finite, which a :class:`~rpgeom.dynamics.trajectory.Trajectory` applies when it is built;
:func:`mapped` keeps the mapped functions (and :func:`memo` any other object built from a
CasADi function) in process, so a second trajectory of the same system builds nothing.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Mapping
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from rpgeom.compile.cache import CacheError, cached_function
from rpgeom.compile.compiled import BufferedCall
from rpgeom.compile.toolchain import CompilationError
from rpgeom.dynamics.status import COMPLETED, DIVERGED, FAILED, LEFT_DOMAIN

if TYPE_CHECKING:
    from rpgeom.dynamics.model import NumericModel

__all__ = ["check_rows", "check_invariants", "classify_stop", "evaluate_rows", "first_line",
           "mapped", "memo"]

#: In-process memo: key -> (the objects the key names by id, kept alive; the value).
_MEMO: dict[Hashable, tuple[tuple[Any, ...], Any]] = {}
_MEMO_SIZE = 512


def memo(owners: tuple[Any, ...], extra: Hashable, build: Callable[[], Any]) -> Any:
    """``build()``, once per ``(owners, extra)``; ``owners`` are matched by identity.

    The memo keeps ``owners`` alive, so an ``id`` in a key is never reused by another
    object while its entry exists (the memo is cleared when it grows past its size).
    """
    key = (tuple(id(o) for o in owners), extra)
    hit = _MEMO.get(key)
    if hit is not None and all(a is b for a, b in zip(hit[0], owners, strict=True)):
        return hit[1]
    if len(_MEMO) >= _MEMO_SIZE:
        _MEMO.clear()
    value = build()
    _MEMO[key] = (owners, value)
    return value


def mapped(fun: ca.Function, n: int) -> ca.Function:
    """``fun(z, p)`` mapped over ``n`` columns of ``z`` with one shared ``p`` (memoised)."""
    return memo((fun,), ("map", int(n)), lambda: fun.map(f"{fun.name()}_map", "serial",
                                                         int(n), [1], []))


def _compiled_map(fun: ca.Function, n: int) -> tuple[ca.Function, BufferedCall, list[int]]:
    """:func:`mapped`, compiled through the cache when a compiler is there, with its
    :class:`BufferedCall` and the output sizes (memoised)."""
    def build() -> tuple[ca.Function, BufferedCall, list[int]]:
        m = fun.map(f"rpgeom_map_{fun.name()}", "serial", int(n), [1], [])
        try:
            cached = cached_function(m)
        except (CompilationError, CacheError):
            cached = None
        f = m if cached is None else cached.function
        names = [f.name_out(k) for k in range(f.n_out())]
        return f, BufferedCall(f, [f.name_in(0), f.name_in(1)], names), \
            [fun.numel_out(k) for k in range(fun.n_out())]

    return memo((fun,), ("compiled_map", int(n)), build)


def evaluate_rows(fun: ca.Function, zs: np.ndarray, p: np.ndarray) -> list[np.ndarray]:
    """Every output of ``fun(z, p)`` at every row of ``zs`` (``p`` shared), in one compiled
    call: output ``k`` as an array of shape ``(rows,)`` (scalar outputs) or ``(rows, size)``.
    """
    zs = np.ascontiguousarray(zs, dtype=float)
    n = zs.shape[0]
    if n == 0:
        return [np.zeros((0,) if fun.numel_out(k) == 1 else (0, fun.numel_out(k)))
                for k in range(fun.n_out())]
    f, call, sizes = _compiled_map(fun, n)
    if all(size == 1 for size in sizes):  # the usual case: one (outputs, rows) block
        block = np.empty((len(sizes), n))
        outs = list(block)
    else:
        outs = [np.empty((n,) if size == 1 else (n, size)) for size in sizes]
    if call.call([zs, np.ascontiguousarray(p, dtype=float)], outs):
        return outs
    # not expected of these plain expressions; the ordinary call says why
    res = f(zs.T, p)
    res = res if isinstance(res, (list, tuple)) else [res]
    return [np.asarray(v).T.reshape(o.shape) for v, o in zip(res, outs, strict=True)]


def check_rows(system: NumericModel, ts: np.ndarray, zs: np.ndarray, p: np.ndarray,
               max_norm: float) -> tuple[int, str, str]:
    """Index of the first bad row of ``zs`` (or its length), with the status and message.

    A row is bad if it is not finite or its Euclidean norm exceeds ``max_norm``
    (diverged), else if a state constraint is not > 0 there (left the domain; the
    first such constraint is named).
    """
    zs = np.asarray(zs, dtype=float).reshape(-1, system.dim)
    n = zs.shape[0]
    limit = max_norm * max_norm
    if n and not system.state_constraints and math.isfinite(limit):
        # the usual case, one pass: |z|^2 is NaN or inf exactly for a non-finite row, and
        # the max of the squares is NaN if any is (then the row is found below)
        if np.einsum("ij,ij->i", zs, zs).max() <= limit:
            return n, COMPLETED, ""
    with np.errstate(invalid="ignore", over="ignore"):
        if math.isfinite(max_norm * max_norm):
            # |z|^2 is NaN or inf exactly for a non-finite row (or beyond max_norm anyway)
            diverged = ~(np.einsum("ij,ij->i", zs, zs) <= max_norm * max_norm)
        else:
            diverged = ~np.all(np.isfinite(zs), axis=1) | (np.hypot.reduce(zs, axis=1) > max_norm)
    first = int(np.argmax(diverged)) if diverged.any() else n
    status, msg = (COMPLETED, "") if first == n else (
        DIVERGED, f"the state diverged (|z| > {max_norm:g} or not finite) at t = {ts[first]:.6g}")
    for c, f in zip(system.state_constraints, system.constraint_functions, strict=True):
        if first == 0:
            break
        values = evaluate_rows(f, zs[:first], p)[0]
        outside = ~(values > 0)
        if outside.any():
            first = int(np.argmax(outside))
            status, msg = LEFT_DOMAIN, (f"the trajectory left the domain ({c.description}) "
                                        f"at t = {ts[first]:.6g}")
    if status == DIVERGED and first > 0 and system.state_constraints \
            and not np.all(np.isfinite(zs[first])):
        # a step across a boundary where the field is undefined (sqrt, log of a negative
        # number) lands on NaN: the run left the domain, it did not blow up
        hit = _boundary_ahead(system, zs[first - 1], p, float(ts[first] - ts[first - 1]))
        if hit is not None:
            status, msg = LEFT_DOMAIN, (f"the trajectory left the domain ({hit[0].description}) "
                                        f"between t = {ts[first - 1]:.6g} and "
                                        f"t = {ts[first]:.6g}, where the state is not finite")
    return first, status, msg


def check_invariants(ts: np.ndarray, invariants: Mapping[str, np.ndarray]
                     ) -> tuple[int, str, str]:
    r"""Index of the first sample where an invariant is not finite (or the number of samples),
    with the status and message of a run that stops there.

    The states of a run are checked by :func:`check_rows`; an invariant can still be NaN
    at a finite state outside the set where it is defined (:math:`\lambda\log(\Gamma\cdot L)`
    at :math:`\Gamma\cdot L < 0`, a system without a declared domain) or infinite at its
    boundary. A NaN makes the status ``left_domain`` (the state left the set where that
    invariant is defined), an infinity ``diverged``; the message names the invariant,
    its value and the time (``"the initial state"`` for index 0). The usual case costs
    one sum per invariant.
    """
    n = len(ts)
    first, name = n, ""
    with np.errstate(over="ignore", invalid="ignore"):
        for key, values in invariants.items():
            v = np.asarray(values)
            # a sum is finite only if every entry is (an overflow only sends it to the
            # exact check)
            if v.size == 0 or math.isfinite(v.sum()):
                continue
            bad = ~np.isfinite(v[:first])
            if bad.any():
                first, name = int(np.argmax(bad)), key
    if first == n:
        return n, COMPLETED, ""
    value = float(np.asarray(invariants[name])[first])
    when = "the initial state" if first == 0 else f"t = {float(ts[first]):.6g}"
    if math.isnan(value):
        return first, LEFT_DOMAIN, (f"the invariant {name} is not finite ({name} = nan) at "
                                    f"{when}: the state is outside the set where {name} is "
                                    "defined (declare the domain: state_constraints, or "
                                    "[domain] in a system file)")
    return first, DIVERGED, f"the invariant {name} diverged ({name} = {value}) at {when}"


def _boundary_ahead(system: NumericModel, z: np.ndarray, p: np.ndarray, horizon: float
                    ) -> tuple[Any, float, float] | None:
    """``(constraint, value, rate)`` of the first state constraint that is not > 0 at ``z`` or
    that the flow drives to zero within ``5 * horizon`` (``c / |dc/dt|``), else None."""
    f_here = np.asarray(system.rhs(z, p)).reshape(-1)
    # the constraint's own input symbols: any model's constraint functions (SX or MX) work
    for c, f in zip(system.state_constraints, system.constraint_functions, strict=True):
        v = float(f(z, p))
        zs, ps = f.mx_in()
        grad = np.asarray(ca.Function("g", [zs, ps], [ca.gradient(f(zs, ps), zs)])(z, p))
        rate = float(grad.reshape(-1) @ f_here)
        if not v > 0 or (rate < 0 and v / -rate < 5 * horizon):
            return c, v, rate
    return None


def classify_stop(system: NumericModel, z0: np.ndarray, z: np.ndarray, p: np.ndarray,
                   t: float, reason: str, scale: float) -> tuple[str, str]:
    """Why an integrator could not go on from ``z`` at ``t``: boundary, blow-up or failure.

    The solver stalls *before* a boundary where the field is singular (e.g. at
    :math:`\\Gamma\\cdot L = 0` for :math:`C = \\lambda\\log x`): a constraint value ``c``
    that the flow drives to zero within a few time ``scale`` s (``c / |dc/dt|``) counts.
    """
    hit = _boundary_ahead(system, z, p, scale)
    if hit is not None:
        c, v, rate = hit
        v0 = float(system.constraint_functions[system.state_constraints.index(c)](z0, p))
        eta = "" if v <= 0 or rate >= 0 else f", reaching 0 at about t = {t + v / -rate:.6g}"
        return LEFT_DOMAIN, (f"the trajectory runs into the boundary of the domain "
                             f"({c.description}; value {v:.3g}, initially {v0:.3g}, "
                             f"rate {rate:.3g}{eta}); stopped at t = {t:.6g}")
    # hypot: |z| of a state near 1e300 without overflowing in the squares
    n0, n = float(np.hypot.reduce(np.asarray(z0))), float(np.hypot.reduce(np.asarray(z)))
    if n > 1e3 * max(1.0, n0):
        return DIVERGED, (f"the state blows up (|z| = {n:.3g} at t = {t:.6g}; the solution "
                            "appears to escape in finite time)")
    return FAILED, f"the integrator failed at t = {t:.6g}: {reason}"


def first_line(err: Exception, default: str) -> str:
    text = str(err).strip()
    return text.splitlines()[-1] if text else default
