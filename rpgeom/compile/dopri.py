r"""A compiled Dormand–Prince 5(4) integrator with dense output and a stiffness test.

:func:`dopri_loop` writes one C file: the CasADi-generated C of the right-hand side
``rhs(z, p)`` and of the monitors ``monitors(z, p) -> (m_1, ...)`` (scalars, e.g. the
invariants), followed by the loop of :mod:`rpgeom.compile.dopri_c` (the method, its error
control, dense output and stiffness test are described there). The library is compiled
once into the compile cache (:func:`rpgeom.compile.c_library.c_library`: named by the
SHA-256 of the source, verified by its digest before it is loaded) and called through
:mod:`ctypes`: one call integrates the whole output grid and evaluates the monitors at
every sample.

Why not CasADi's ``erk`` plugin (:mod:`rpgeom.compile.compiled`)?  It ends a step at every
output time (a 1001-sample grid costs at least 1000 steps, however smooth the flow), it has
no stiffness test (a stiff problem grinds until the step budget is spent), and its loop is
CasADi's generic one. Here the outputs are interpolated (order 4, the order of the error
estimate) and the loop stops after 15 steps whose size stability, not accuracy, bounded.
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, final

import casadi as ca
import numpy as np

from rpgeom.compile.c_library import c_library, unchanged
from rpgeom.compile.dopri_c import DOPRI_LOOP, STATUS_NAMES
from rpgeom.compile.toolchain import DEFAULT_FLAGS

__all__ = ["DopriLoop", "DopriRun", "dopri_loop", "dopri_source", "MAX_DIM"]

_PREFIX = "rpgeom_dopri5"
#: The largest state dimension of the loop (its vectors live on the C stack: 14 x 8 bytes
#: each, 2.2 MB at this size).
MAX_DIM = 20_000
_INFO = 6  # the scalar entries of the loop's ``info`` before the state reached


def _renamed(fun: ca.Function, name: str) -> ca.Function:
    """``fun`` under the C name ``name`` (an SX function stays one graph of scalars)."""
    sym: Any = fun.sx_in() if fun.is_a("SXFunction") else fun.mx_in()
    return ca.Function(name, sym, fun.call(sym), fun.name_in(), fun.name_out())


def dopri_source(rhs: ca.Function, monitors: ca.Function, name: str = _PREFIX) -> str:
    """The C source of the loop over ``rhs`` with ``monitors``; its entry point is ``name``.

    Raises
    ------
    ValueError
        If ``rhs`` is not ``(z, p) -> zdot`` with a column ``zdot`` of the size of ``z``, or
        ``monitors`` not ``(z, p) -> scalars``.
    """
    n = rhs.numel_in(0)
    if n > MAX_DIM:
        raise ValueError(f"the loop keeps 14 state vectors on the stack: at most {MAX_DIM} "
                         f"states, got {n}")
    if rhs.n_in() != 2 or rhs.n_out() < 1 or rhs.numel_out(0) != n or rhs.size2_in(0) != 1:
        raise ValueError("rhs must be a casadi.Function rhs(z, p) -> zdot, zdot of z's size")
    if monitors.n_in() != 2 or any(monitors.numel_out(k) != 1 for k in range(monitors.n_out())):
        raise ValueError("monitors must be a casadi.Function monitors(z, p) -> scalars")
    f, g = _renamed(rhs, f"{name}_rhs"), _renamed(monitors, f"{name}_inv")
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    gen.add(f)
    gen.add(g)
    sizes = {"@ARGS@": max(f.sz_arg(), g.sz_arg(), 2), "@RESS@": max(f.sz_res(), g.sz_res(), 1),
             "@IW@": max(f.sz_iw(), g.sz_iw(), 1), "@W@": max(f.sz_w(), g.sz_w()),
             "@N@": n, "@NINV@": max(g.n_out(), 1), "@RHS@": f.name(), "@INV@": g.name(),
             "@NAME@": name}
    loop = DOPRI_LOOP
    for key, value in sizes.items():
        loop = loop.replace(key, str(value))
    return gen.dump() + loop


@final
@dataclass(frozen=True)
class DopriRun:
    """What one call of the loop computed.

    Attributes
    ----------
    status : one of ``"ok"``, ``"budget"``, ``"stiff"``, ``"small_step"``, ``"diverged"``,
        ``"rhs_failed"`` (see :mod:`rpgeom.compile.dopri_c`)
    samples : (grid.size, n) array; rows ``0 .. written`` are computed (row 0 is ``z0``)
    monitors : (k, grid.size) array, the monitors at those rows
    written : number of samples computed after ``grid[0]``
    t_reached, z_reached : the time and state the loop reached (a step point)
    stats : ``n_rhs`` (right-hand side evaluations), ``n_steps`` (accepted),
        ``n_rejected``, ``h_lambda`` (the stiffness estimate of the last step)
    """

    status: str
    samples: np.ndarray
    monitors: np.ndarray
    written: int
    t_reached: float
    z_reached: np.ndarray
    stats: dict[str, Any] = field(default_factory=dict)


@final
@dataclass(frozen=True, eq=False)
class DopriLoop:
    """The loaded loop of one ``(rhs, monitors)`` pair (:func:`dopri_loop`)."""

    library: Path
    cache_hit: bool
    dim: int
    n_monitors: int
    entry: Any = field(repr=False)

    def run(self, z0: np.ndarray, p: np.ndarray, grid: np.ndarray, rtol: float, atol: float,
            *, max_steps: int = 100_000, max_total_steps: int = 5_000_000,
            stiffness: bool = True, stiff_horizon: float = 10_000, max_norm: float = np.inf,
            h0: float = 0.0, hmax: float = 0.0) -> DopriRun:
        """Integrate from ``z0`` at ``grid[0]`` over the increasing ``grid`` (C-contiguous).

        ``max_steps`` bounds the steps between two samples, ``max_total_steps`` all of
        them; ``stiffness`` turns the stiffness test on (the loop stops as stiff when the
        rest of the span would take more than ``stiff_horizon`` such steps); a sample of
        Euclidean norm above ``max_norm`` stops the loop after it; ``h0`` (0: estimated) is
        the first step and ``hmax`` (0: the span) the largest.
        """
        m, n, k = grid.size - 1, self.dim, max(self.n_monitors, 1)
        # one buffer for everything the loop reads or writes but the grid: one address to
        # take (each ``.ctypes`` costs a microsecond); the results are views of it
        a1 = grid.size * n
        a2 = a1 + k * grid.size
        at = (0, a1, a2, a2 + _INFO + n, a2 + _INFO + n + 9)
        buf = np.empty(at[4] + p.size)
        samples = buf[:at[1]].reshape(grid.size, n)
        samples[0] = z0
        buf[at[3]:at[4]] = (rtol, atol, h0, max_steps, max_total_steps, float(stiffness),
                            max_norm, hmax, stiff_horizon)
        buf[at[4]:] = p
        base = buf.ctypes.data
        if grid.dtype != np.float64 or not grid.flags.c_contiguous:
            grid = np.ascontiguousarray(grid, dtype=float)
        code = self.entry(base, base + 8 * at[4], grid.ctypes.data, m, base + 8 * at[3],
                          base + 8 * n, base + 8 * at[1], base + 8 * at[2])
        info = buf[at[2]:at[3]]
        monitors = buf[at[1]:at[2]].reshape(k, grid.size)
        head = info[:_INFO].tolist()
        written = int(head[0])
        stats = {"n_rhs": int(head[2]), "n_steps": int(head[3]), "n_rejected": int(head[4]),
                 "h_lambda": head[5]}
        return DopriRun(STATUS_NAMES[code], samples, monitors[:self.n_monitors], written,
                        head[1], info[_INFO:], stats)


#: loaded loops: key -> (rhs, monitors, loop, the library's path); the entry keeps the functions
#: its key names by ``id`` alive
_LOOPS: dict[tuple[Any, ...], tuple[Any, ...]] = {}


def _entry(lib: ctypes.CDLL) -> Any:
    entry = getattr(lib, _PREFIX)
    entry.restype = ctypes.c_int
    vp = ctypes.c_void_p
    entry.argtypes = [vp, vp, vp, ctypes.c_long, vp, vp, vp, vp]
    return entry


def dopri_loop(rhs: ca.Function, monitors: ca.Function, *,
               cache_dir: str | os.PathLike[str] | None = None, compiler: str | None = None,
               flags: Sequence[str] = DEFAULT_FLAGS) -> DopriLoop | None:
    """The compiled loop of ``rhs`` with ``monitors``, built once into the compile cache
    (:func:`rpgeom.compile.c_library.c_library`).

    A hit in the process costs a dict lookup and one ``stat`` (the library unchanged since
    it was verified), the key being the arguments (see the comment on it). Returns None
    when there is no C compiler and no verified library of this source (the caller uses
    an uncompiled method).

    Raises
    ------
    ValueError
        Bad ``rhs`` or ``monitors`` (see :func:`dopri_source`), or a flag relaxing IEEE
        arithmetic.
    rpgeom.compile.toolchain.CompilationError
        If the compiler fails.
    """
    # a key of the arguments alone (an ``os.environ`` lookup costs more than the rest): a
    # process keeps using a loop it has loaded and verified when RPGEOM_CACHE_DIR changes
    # (the same code; the directory only decides where a library is compiled or looked up)
    key = (id(rhs), id(monitors), cache_dir, compiler, tuple(flags))
    hit = _LOOPS.get(key)
    if hit is not None and hit[0] is rhs and hit[1] is monitors and unchanged(hit[3]):
        return hit[2]  # type: ignore[no-any-return]
    built = c_library(_PREFIX, dopri_source(rhs, monitors), cache_dir=cache_dir,
                      compiler=compiler, flags=flags)
    if built is None:
        return None
    lib, library, cache_hit = built
    entry = _entry(lib)
    if len(_LOOPS) >= 256:
        _LOOPS.clear()
    _LOOPS[key] = (rhs, monitors, DopriLoop(library, True, rhs.numel_in(0), monitors.n_out(),
                                            entry), os.fspath(library))
    return DopriLoop(library, cache_hit, rhs.numel_in(0), monitors.n_out(), entry)
