r"""Compiled ODE integration on the desktop, with an on-disk cache of the compiled code.

:func:`compiled_integrator` builds a CasADi integrator for
:math:`\dot z = f(z, p)` with the ``erk`` plugin (CasADi >= 3.8): the adaptive
Runge–Kutta pair of order 5(4), or the classical RK4 with fixed steps.  It
generates C for the *whole* integrator (step-size control included), compiles
it with ``gcc -O3 -fno-semantic-interposition`` and loads it back with
:func:`casadi.external`, so one call integrates the full output grid in C.

Why not CasADi's own ``"jit": True``?  It gives the same machine code, but it
recompiles on every construction (measured with CasADi 3.8.2: ~0.7 s for the
heavy top each time, even with ``jit_options={"temp_suffix": False, "name":
...}``, which only fixes the file name).  Here the library is stored in a cache
directory under the SHA-256 of the generated C source and the compiler flags,
so a second construction of the same integrator (same expressions, options,
grid and CasADi version) loads it in about a millisecond.  ``backend="jit"``
still selects CasADi's JIT, for comparison.

Compiling, caching, verifying and loading are :func:`rpgeom.compile.cache.cached_function`
(the cache directory, the digest beside each library, the rebuild of a damaged one);
the compiler and the flag policy (flags that relax IEEE arithmetic, ``-ffast-math``,
``-Ofast``, ..., are refused) are :mod:`rpgeom.compile.toolchain`.  The ``erk``
integrator itself is built by :func:`erk_integrator`, which the batches use too.
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from rpgeom.compile.cache import (
    cache_directory,
    cached_function,
    stamp_unchanged,
    unchanged_since_verified,
    verified_stamp,
)
from rpgeom.compile.toolchain import DEFAULT_FLAGS, check_flags, find_compiler

#: Default tolerances of the adaptive integrators (CVODES and erk, single runs and batches).
ADAPTIVE_RTOL, ADAPTIVE_ATOL = 1e-10, 1e-12

__all__ = ["ADAPTIVE_RTOL", "ADAPTIVE_ATOL", "CompiledIntegrator", "compiled_integrator",
           "cache_directory", "DEFAULT_FLAGS",
           "buffered_call", "BufferedCall", "erk_integrator", "erk_options",
           "whole_grid_integrator"]

_FUNCTION_PREFIX = "rpgeom_integrator"

#: In-process memo of loaded integrators: key -> ((rhs, monitors), integrator).  The key
#: names both by ``id`` and the entry keeps them alive, so the ids cannot be reused meanwhile.
_LOADED: dict[tuple[Any, ...], tuple[tuple[ca.Function, ca.Function | None],
                                     CompiledIntegrator]] = {}
_LOADED_SIZE = 256


@dataclass(frozen=True)
class CompiledIntegrator:
    """An integrator over a fixed output grid.

    Attributes
    ----------
    function : casadi.Function
        The CasADi integrator, ``(x0, p, ...) -> (xf, ...)``; ``xf`` has one
        column per grid point.
    grid : numpy.ndarray
        Output times.
    compiled : bool
        Whether ``function`` runs compiled C (False after the no-compiler
        fallback or with ``compile=False``).
    cache_hit : bool
        Whether the compiled library came from the cache (nothing compiled).
    library : pathlib.Path or None
        The cached shared library, if any.
    """

    function: ca.Function
    grid: np.ndarray
    compiled: bool
    cache_hit: bool
    library: Path | None

    def __call__(self, z0: Sequence[float] | np.ndarray,
                 p: Sequence[float] | np.ndarray) -> np.ndarray:
        """Integrate from ``z0`` at ``grid[0]``; row ``k`` is the state at ``grid[k]``."""
        xf = self.function(x0=ca.DM(np.asarray(z0, dtype=float)),
                           p=ca.DM(np.asarray(p, dtype=float)))["xf"]
        return np.array(xf).T

    def integrate(self, z0: np.ndarray, p: np.ndarray) -> np.ndarray:
        """As calling it, through :func:`buffered_call` (no DM conversions: ~1 µs of call
        overhead instead of ~0.2 ms for a thousand samples).  A failure raises
        :class:`RuntimeError` with CasADi's message.
        """
        z = np.ascontiguousarray(z0, dtype=float)
        out = buffered_call(self.function, {"x0": z, "p": p}, {"xf": (self.grid.size, z.size)})
        if out is None:
            return self(z, p)  # the ordinary call raises with CasADi's message
        return out["xf"]


def buffered_call(f: ca.Function, args: Mapping[str, Any],
                  outputs: Mapping[str, tuple[int, ...]]) -> dict[str, np.ndarray] | None:
    """Evaluate ``f`` through CasADi's buffer interface, writing straight into numpy arrays.

    ``args`` maps input names to arrays or numbers (a column-major ``n x m`` CasADi matrix
    is the row-major ``(m, n)`` array, so pass ``zs`` of shape ``(samples, dim)`` for a
    ``dim x samples`` input); inputs left out are zero.  ``outputs`` maps the output names
    wanted to the shapes of the returned arrays (same convention).  Returns None if the
    evaluation failed (CasADi's return flag), without its message.
    """
    buf, trigger = f.buffer()
    b: Any = buf  # the stubs want (i, buffer, size); SWIG takes the size from the buffer
    keep: list[Any] = [np.ascontiguousarray(a, dtype=float).reshape(-1) for a in args.values()]
    for name, a in zip(args, keep, strict=True):
        b.set_arg(f.index_in(name), memoryview(a))
    out: dict[str, Any] = {name: np.empty(shape) for name, shape in outputs.items()}
    for name, a in out.items():
        b.set_res(f.index_out(name), memoryview(a))
    trigger()
    return None if b.ret() != 0 else out


class BufferedCall:
    """:func:`buffered_call` of one function with fixed inputs and outputs, for repeated calls.

    The input and output indices are looked up once, and the CasADi buffers (each with its
    own work memory) are kept in a pool: a call takes one (or makes one if every buffer is
    in use by another thread), sets every input and output, evaluates and puts it back.
    ``call(args, outs)`` writes into the given arrays (C-contiguous float64, the layout of
    :func:`buffered_call`) and returns whether the evaluation succeeded.
    """

    def __init__(self, f: ca.Function, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        self.function = f
        self._in = [f.index_in(n) for n in inputs]
        self._out = [f.index_out(n) for n in outputs]
        self._free: list[tuple[Any, Any]] = []

    def call(self, args: Sequence[Any], outs: Sequence[Any]) -> bool:
        try:
            buf, trigger = self._free.pop()  # atomic: no two threads share a buffer
        except IndexError:
            buf, trigger = self.function.buffer()
        b: Any = buf
        for i, a in zip(self._in, args, strict=True):
            b.set_arg(i, memoryview(a))
        for i, a in zip(self._out, outs, strict=True):
            b.set_res(i, memoryview(a))
        trigger()
        ok = b.ret() == 0
        self._free.append((buf, trigger))
        return ok


def erk_integrator(name: str, rhs: ca.Function, t0: float, grid: Sequence[float] | np.ndarray,
                   opts: dict[str, Any]) -> ca.Function:
    r"""CasADi's ``erk`` integrator of :math:`\dot z = f(z, p)` over the output ``grid``.

    Parameters
    ----------
    name : str
        Name of the CasADi function.
    rhs : casadi.Function
        ``rhs(z, p) -> zdot`` (SX or MX).
    t0 : float
        Initial time.
    grid : sequence of float
        Output times.
    opts : dict
        Integrator options, e.g. from :func:`erk_options`.

    Returns
    -------
    casadi.Function
        ``(x0, p, ...) -> (xf, ...)``, ``xf`` with one column per grid point.
    """
    sym = rhs.sx_in() if rhs.is_a("SXFunction") else rhs.mx_in()
    # all SX or all MX, but the stubs' overloads cannot express "one of the two"
    dae: dict[str, Any] = {"x": sym[0], "p": sym[1], "ode": rhs.call(sym)[0]}
    return ca.integrator(name, "erk", dae, float(t0), [float(t) for t in grid], opts)


def erk_options(method: str, rtol: float, atol: float, step_size: float | None,
                max_num_steps: int) -> dict[str, Any]:
    """Options of the ``erk`` plugin for the methods ``"erk"`` and ``"rk4"``.

    ``"erk"``: the adaptive Runge–Kutta 5(4) pair (``method="rk45"``) with error control
    ``|err_i| <= atol + rtol |z_i|`` and at most ``max_num_steps`` steps per output
    interval (``step_size`` switches it to fixed steps); ``"rk4"``: classical RK4 with
    fixed steps of at most ``step_size``.  See :mod:`rpgeom.dynamics.methods`.
    """
    if method == "erk":
        opts: dict[str, Any] = {"method": "rk45", "reltol": float(rtol), "abstol": float(atol),
                                "max_num_steps": int(max_num_steps)}
        if step_size is not None:
            opts["step_size"] = float(step_size)
        return opts
    if method == "rk4":
        if step_size is None or step_size <= 0:
            raise ValueError("method='rk4' takes fixed steps: give step_size > 0")
        return {"method": "rk4", "step_size": float(step_size)}
    raise ValueError(f"method must be 'erk' (adaptive RK 5(4)) or 'rk4', got {method!r}")


def compiled_integrator(
    rhs: ca.Function,
    *,
    grid: Sequence[float] | np.ndarray,
    method: str = "erk",
    rtol: float = ADAPTIVE_RTOL,
    atol: float = ADAPTIVE_ATOL,
    step_size: float | None = None,
    t0: float | None = None,
    max_num_steps: int = 1_000_000,
    compile: bool = True,
    backend: str = "cache",
    cache_dir: str | os.PathLike | None = None,
    compiler: str | None = None,
    flags: Sequence[str] = DEFAULT_FLAGS,
    monitors: ca.Function | None = None,
) -> CompiledIntegrator:
    r"""Build a (compiled) CasADi ``erk`` integrator of :math:`\dot z = f(z, p)`.

    Parameters
    ----------
    rhs : casadi.Function
        ``rhs(z, p) -> zdot``.
    grid : sequence of float
        Output times (increasing); the integration starts at ``t0``.
    method : {"erk", "rk4"}
        ``"erk"``: adaptive Runge–Kutta 5(4) with error control
        ``|err_i| <= atol + rtol |z_i|``; ``"rk4"``: classical RK4 with fixed
        steps of at most ``step_size`` per output interval.
    rtol, atol : float
        Tolerances of ``"erk"``.
    step_size : float, optional
        Required for ``"rk4"``; for ``"erk"`` it switches to fixed steps.
    t0 : float, optional
        Initial time, default ``grid[0]``.
    max_num_steps : int
        ``"erk"``: maximum steps per output interval.
    compile : bool
        False: return the uncompiled CasADi integrator (the reference).
    backend : {"cache", "jit"}
        ``"cache"``: generate C, compile into the cache, load with
        :func:`casadi.external`.  ``"jit"``: CasADi's JIT (``"jit": True,
        "compiler": "shell"``), which recompiles every time.
    cache_dir : path-like, optional
        Default :func:`cache_directory`.
    compiler : str, optional
        Compiler command, default ``gcc`` (else ``cc``) on PATH.
    flags : sequence of str
        Compiler flags, default ``("-O3", "-fno-semantic-interposition")``.
    monitors : casadi.Function, optional
        ``monitors(z, p) -> (m_1, ...)``, scalar outputs: the function then also returns
        every ``m_k`` at the initial state and at every grid point (outputs named as in
        ``monitors``, ``1 x (len(grid) + 1)``), evaluated in the same compiled call.

    Returns
    -------
    CompiledIntegrator

    Warns
    -----
    RuntimeWarning
        If no C compiler is found (and the library is not cached): the
        uncompiled integrator is returned instead, which gives the same
        results more slowly.

    Raises
    ------
    rpgeom.compile.cache.CacheError
        If the cache directory (or the library's path in it) cannot be used.
    """
    # a cheap in-process key first (the arguments as given, the cache location): on a hit
    # nothing is rebuilt, regenerated or hashed (the C source alone costs ms)
    times = np.asarray(grid, dtype=float).ravel()
    key = (id(rhs), id(monitors), method, rtol, atol, step_size, t0, max_num_steps, compile,
           backend,
           os.fspath(cache_dir) if cache_dir else os.environ.get("RPGEOM_CACHE_DIR"),
           os.environ.get("HOME"), compiler, tuple(flags), times.tobytes())
    hit = _LOADED.get(key)
    if (hit is not None and hit[0] == (rhs, monitors) and hit[1].library is not None
            and unchanged_since_verified(hit[1].library)):
        return hit[1]
    if not isinstance(rhs, ca.Function) or rhs.n_in() != 2:
        raise TypeError("rhs must be a casadi.Function rhs(z, p) -> zdot")
    if backend not in ("cache", "jit"):
        raise ValueError(f"backend must be 'cache' or 'jit', got {backend!r}")
    flags = check_flags(flags)
    if times.size == 0 or np.any(np.diff(times) <= 0):
        raise ValueError("grid must be a non-empty increasing sequence of times")
    start = float(times[0] if t0 is None else t0)
    opts = erk_options(method, rtol, atol, step_size, max_num_steps)

    def uncompiled() -> CompiledIntegrator:
        f = erk_integrator(_FUNCTION_PREFIX, rhs, start, times, opts)
        return CompiledIntegrator(f if monitors is None else _monitored(f, monitors),
                                  times, compiled=False, cache_hit=False, library=None)

    if not compile:
        return uncompiled()
    if backend == "jit":
        cc = find_compiler(compiler)
        if cc is None:
            return _fallback(uncompiled, compiler)
        jit = {"jit": True, "compiler": "shell",
               "jit_options": {"compiler": cc, "flags": list(flags), "verbose": False}}
        f = erk_integrator(_FUNCTION_PREFIX, rhs, start, times, {**opts, **jit})
        return CompiledIntegrator(f if monitors is None else _monitored(f, monitors),
                                  times, compiled=True, cache_hit=False, library=None)
    cached = cached_function(uncompiled().function, cache_dir=cache_dir, compiler=compiler,
                             flags=flags)
    if cached is None:
        return _fallback(uncompiled, compiler)
    result = CompiledIntegrator(cached.function, times, compiled=True,
                                cache_hit=cached.cache_hit, library=cached.library)
    if len(_LOADED) >= _LOADED_SIZE:
        _LOADED.clear()
    # what a hit returns
    _LOADED[key] = ((rhs, monitors), dataclasses.replace(result, cache_hit=True))
    return result


def _monitored(integ: ca.Function, monitors: ca.Function) -> ca.Function:
    """``(x0, p) -> (xf, m_1, ...)``: ``integ``'s samples and ``monitors`` mapped over the
    initial state and every sample (``p`` shared), one graph."""
    if monitors.n_in() != 2 or any(monitors.numel_out(k) != 1 for k in range(monitors.n_out())):
        raise ValueError("monitors must be a casadi.Function monitors(z, p) -> scalars")
    x0 = ca.MX.sym("x0", integ.size1_in("x0"))
    p = ca.MX.sym("p", integ.size1_in("p"))
    xf = integ(x0=x0, p=p)["xf"]
    n = xf.size2() + 1
    mapped = monitors.map(f"{monitors.name()}_map", "serial", n, [1], [])
    out = mapped.call([ca.horzcat(x0, xf), p])
    names = [monitors.name_out(k) for k in range(monitors.n_out())]
    if "xf" in names:
        raise ValueError("monitors must not have an output named 'xf'")
    return ca.Function(f"{integ.name()}_monitored", [x0, p], [xf, *out], ["x0", "p"],
                       ["xf", *names])


#: The integrators of :func:`whole_grid_integrator`: a key of scalars (the grid is uniform:
#: its size and end name it) -> (rhs, monitors, integrator, its BufferedCall, the library's
#: path and verified stamp); the entry keeps the two functions its key names by ``id`` alive.
_WHOLE: dict[tuple[Any, ...], tuple[Any, ...]] = {}


def whole_grid_integrator(rhs: ca.Function, monitors: ca.Function, grid: np.ndarray,
                          method: str, rtol: float, atol: float, step_size: float | None,
                          max_num_steps: int = 1_000_000
                          ) -> tuple[CompiledIntegrator, BufferedCall]:
    """:func:`compiled_integrator` of ``rhs`` with ``monitors`` over the uniform ``grid``
    (``grid[0]`` the start, ``grid[1:]`` the outputs; ``"erk"``: at most ``max_num_steps``
    steps per output interval) and its :class:`BufferedCall`,
    looked up first by a key of a few scalars: a hit costs a dict lookup and one ``stat``
    (the library unchanged since it was verified).  A process keeps using a library it has
    loaded and verified when ``RPGEOM_CACHE_DIR`` changes (the same code; the directory
    only decides where a library is compiled or looked up).
    """
    key = (id(rhs), id(monitors), method, rtol, atol, step_size, grid.size, float(grid[0]),
           float(grid[-1]), max_num_steps)
    hit = _WHOLE.get(key)
    if hit is not None and hit[0] is rhs and hit[1] is monitors and stamp_unchanged(*hit[4]):
        return hit[2], hit[3]
    ci = compiled_integrator(rhs, grid=grid[1:] - grid[0], t0=0.0, method=method, rtol=rtol,
                             atol=atol, step_size=step_size, monitors=monitors,
                             max_num_steps=max_num_steps)
    f = ci.function
    call = BufferedCall(f, ["x0", "p"], [f.name_out(k) for k in range(f.n_out())])
    stamp = None if ci.library is None else verified_stamp(ci.library)
    if stamp is not None:
        if len(_WHOLE) >= _LOADED_SIZE:
            _WHOLE.clear()
        _WHOLE[key] = (rhs, monitors, dataclasses.replace(ci, cache_hit=True), call, stamp)
    return ci, call


def _fallback(uncompiled, compiler: str | None) -> CompiledIntegrator:
    warnings.warn(
        f"no C compiler ({compiler or 'gcc/cc'}) on PATH: using the uncompiled CasADi "
        "integrator (same results, slower)",
        RuntimeWarning,
        stacklevel=3,
    )
    return uncompiled()
