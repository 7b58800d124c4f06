r"""Solvers as objects: each owns its options and means one algorithm at every door.

``simulate`` (one trajectory), ``simulate_batch`` (many, compiled) and the stability maps
take a solver object; :data:`SOLVERS` is the one table of them, keyed by the name that the
command line's ``--method`` and the keyword spelling ``method="erk"`` use
(:func:`as_solver` turns that spelling into the object).

:class:`Dopri5` (simulate; the default)
    Dormand–Prince 5(4) compiled as a C loop around the generated right-hand side, dense
    output (an output grid never shortens a step), adaptive to ``rtol``/``atol``, with
    Hairer's stiffness test: where the problem turns out stiff the rest of the grid is
    integrated by CVODES (BDF) and ``stats["stiff_switch"]`` says where (``switch=False``:
    the run stops there instead, status ``failed``). A step budget (``max_num_steps``
    between two samples, ``max_total_steps`` in all) bounds the time of any run.
:class:`Cvodes` (simulate)
    SUNDIALS CVODES, Adams–Moulton, adaptive to ``rtol``/``atol``.
:class:`Erk` (simulate, batch)
    CasADi's adaptive explicit Runge–Kutta 5(4) (``erk``), generated as C for the whole
    integration loop and compiled, adaptive to ``rtol``/``atol``.
:class:`RK4` (simulate, batch)
    Classical Runge–Kutta 4 with fixed steps of at most ``dt``.
:class:`Midpoint` (simulate)
    Implicit midpoint rule :math:`z_1 = z_0 + h f(\tfrac{z_0+z_1}{2})` with step ``dt``,
    each step solved by Newton to ``newton_tol``.
:class:`UnrolledMidpoint` (simulate, batch)
    The same rule with a fixed number ``iterations`` of unrolled Newton iterations per step
    (no convergence test: bounded time, exportable to C).

Both midpoint solvers conserve every quadratic invariant of the flow (for the heavy top
:math:`H` and :math:`|\Gamma|^2`) as far as their Newton solve has converged.
A fixed step ``dt = None`` means a tenth of the output interval in ``simulate`` and
:data:`BATCH_DT` in batches (shortened so each check interval holds whole steps).
"""

from __future__ import annotations

import functools
import math
from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass, fields
from typing import TYPE_CHECKING, Any, ClassVar, final

import numpy as np

from rpgeom.compile.compiled import ADAPTIVE_ATOL, ADAPTIVE_RTOL
from rpgeom.dynamics import runners
from rpgeom.dynamics.dopri_run import run_dopri
from rpgeom.dynamics.steps import UNROLLED_ITERATIONS

if TYPE_CHECKING:
    from rpgeom.dynamics.model import NumericModel

__all__ = ["Solver", "Dopri5", "Cvodes", "Erk", "RK4", "Midpoint", "UnrolledMidpoint", "SOLVERS",
           "BATCH_DT", "DEFAULT_SOLVER", "as_solver", "Run"]

#: Default fixed step of the batch solvers (see benchmarks/bench_batch.py for the accuracy of
#: RK4 on the heavy top at this and other steps).
BATCH_DT = 0.01

#: What every solver returns: ``(ts, zs, status, message, stats, invariants or None)``.
Run = tuple[Any, Any, str, str, dict[str, Any], Any]


def _positive(name: str, value: Any, allow_none: bool = False) -> None:
    if value is None and allow_none:
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")


def _tolerances(solver: Any) -> None:
    """The checks of an adaptive solver's options (``rtol``, ``atol``, ``max_num_steps``)."""
    _positive("rtol", solver.rtol)
    _positive("atol", solver.atol)
    _count("max_num_steps", solver.max_num_steps)


def _count(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")


class Solver(ABC):
    """An integration method with its options (frozen; see the module docstring).

    Subclasses define :meth:`integrate` (one trajectory over a grid) and the class
    attributes ``name``, ``meaning`` and ``batch``; everything else is derived.
    """

    name: ClassVar[str]
    meaning: ClassVar[str]
    #: whether ``simulate_batch`` (and the maps) offer it
    batch: ClassVar[bool] = False

    @abstractmethod
    def integrate(self, model: NumericModel, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                  max_norm: float, segments: int) -> Run:
        """Integrate ``model`` from ``z0`` over ``grid`` (see :mod:`rpgeom.dynamics.runners`)."""

    @property
    def options(self) -> dict[str, Any]:
        """The solver's options (its fields)."""
        return asdict(self)  # type: ignore[call-overload]

    def describe(self) -> str:
        """``name(option=value, ...)``, e.g. ``rk4(dt=0.01)``."""
        return _describe(self)

    def require_batch(self) -> None:
        """Refuse a solver that batches do not offer, naming those they do."""
        if not self.batch:
            offered = ", ".join(n for n, c in SOLVERS.items() if c.batch)
            raise ValueError(f"solver {self.name!r} is available in simulate only "
                             f"(batch solvers: {offered})")

    def batch_options(self) -> dict[str, Any]:
        """Keyword arguments of :func:`rpgeom.batch.function.batch_function`."""
        self.require_batch()
        opts = self.options
        return {"method": self.name, "dt": opts.get("dt"),
                "rtol": opts.get("rtol", ADAPTIVE_RTOL), "atol": opts.get("atol", ADAPTIVE_ATOL),
                "newton_iterations": opts.get("iterations", UNROLLED_ITERATIONS),
                "max_num_steps": opts.get("max_num_steps", 100_000)}


@functools.lru_cache(maxsize=256)
def _describe(solver: Solver) -> str:
    """:meth:`Solver.describe`, once per solver value (every ``simulate`` records it)."""
    opts = ", ".join(f"{k}={v}" for k, v in solver.options.items())
    return f"{solver.name}({opts})"


def _step(dt: float | None, grid: np.ndarray) -> float:
    return float(dt) if dt is not None else float(grid[1] - grid[0]) / 10


@final
@dataclass(frozen=True)
class Dopri5(Solver):
    """Compiled Dormand–Prince 5(4) with dense output and a stiffness switch to CVODES."""

    rtol: float = ADAPTIVE_RTOL
    atol: float = ADAPTIVE_ATOL
    max_num_steps: int = 100_000
    max_total_steps: int = 5_000_000
    switch: bool = True
    name: ClassVar[str] = "dopri5"
    meaning: ClassVar[str] = ("Dormand-Prince 5(4), compiled, dense output, adaptive to "
                              "rtol/atol; switches to cvodes (BDF) where stiff")

    def __post_init__(self) -> None:
        _tolerances(self)
        _count("max_total_steps", self.max_total_steps)
        if not isinstance(self.switch, bool):
            raise ValueError(f"switch must be True or False, got {self.switch!r}")

    def integrate(self, model: NumericModel, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                  max_norm: float, segments: int) -> Run:
        return run_dopri(model, z0, p, grid, self.rtol, self.atol, self.max_num_steps,
                         self.max_total_steps, self.switch, segments, max_norm)


@final
@dataclass(frozen=True)
class Cvodes(Solver):
    """SUNDIALS CVODES, Adams–Moulton (the heavy top is not stiff: BDF is slower there).

    ``max_num_steps`` bounds the steps per output interval.
    """

    rtol: float = ADAPTIVE_RTOL
    atol: float = ADAPTIVE_ATOL
    max_num_steps: int = 100_000
    name: ClassVar[str] = "cvodes"
    meaning: ClassVar[str] = "SUNDIALS CVODES (Adams-Moulton), adaptive to rtol/atol"

    def __post_init__(self) -> None:
        _tolerances(self)

    def integrate(self, model: NumericModel, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                  max_norm: float, segments: int) -> Run:
        return runners.run_cvodes(model, z0, p, grid, self.rtol, self.atol, self.max_num_steps,
                                  segments, max_norm)


@final
@dataclass(frozen=True)
class Erk(Solver):
    """CasADi's adaptive explicit Runge–Kutta 5(4), compiled.

    ``max_num_steps`` bounds the steps per output interval (in ``simulate`` also 5·10⁶ steps
    in all, shared out evenly over the intervals: a stiff problem fails within seconds).
    """

    rtol: float = ADAPTIVE_RTOL
    atol: float = ADAPTIVE_ATOL
    max_num_steps: int = 100_000
    name: ClassVar[str] = "erk"
    meaning: ClassVar[str] = ("adaptive Runge-Kutta 5(4) (CasADi erk, compiled), adaptive to "
                              "rtol/atol")
    batch: ClassVar[bool] = True

    def __post_init__(self) -> None:
        _tolerances(self)

    def integrate(self, model: NumericModel, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                  max_norm: float, segments: int) -> Run:
        return runners.run_compiled(model, z0, p, grid, "erk", self.rtol, self.atol, None,
                                    segments, max_norm, self.max_num_steps)


@final
@dataclass(frozen=True)
class RK4(Solver):
    """Classical Runge–Kutta 4 with fixed steps of at most ``dt``."""

    dt: float | None = None
    name: ClassVar[str] = "rk4"
    meaning: ClassVar[str] = "classical Runge-Kutta 4 with fixed steps of at most dt"
    batch: ClassVar[bool] = True

    def __post_init__(self) -> None:
        _positive("dt", self.dt, allow_none=True)

    def integrate(self, model: NumericModel, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                  max_norm: float, segments: int) -> Run:
        return runners.run_compiled(model, z0, p, grid, "rk4", ADAPTIVE_RTOL, ADAPTIVE_ATOL,
                                    _step(self.dt, grid), segments, max_norm)


@final
@dataclass(frozen=True)
class Midpoint(Solver):
    """Implicit midpoint rule with step ``dt``, Newton solved to ``newton_tol``."""

    dt: float | None = None
    newton_tol: float = 1e-15
    name: ClassVar[str] = "midpoint"
    meaning: ClassVar[str] = "implicit midpoint rule with step dt, Newton solved to newton_tol"

    def __post_init__(self) -> None:
        _positive("dt", self.dt, allow_none=True)
        _positive("newton_tol", self.newton_tol)

    def integrate(self, model: NumericModel, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                  max_norm: float, segments: int) -> Run:
        return runners.run_midpoint_compiled(model, z0, p, grid, _step(self.dt, grid),
                                             self.newton_tol, max_norm)


@final
@dataclass(frozen=True)
class UnrolledMidpoint(Solver):
    """Implicit midpoint rule with step ``dt`` and ``iterations`` unrolled Newton iterations."""

    dt: float | None = None
    iterations: int = UNROLLED_ITERATIONS
    name: ClassVar[str] = "midpoint_unrolled"
    meaning: ClassVar[str] = ("implicit midpoint rule with step dt, newton_iterations unrolled "
                              "Newton iterations per step (bounded time, exportable to C)")
    batch: ClassVar[bool] = True

    def __post_init__(self) -> None:
        _positive("dt", self.dt, allow_none=True)
        _count("iterations", self.iterations)

    def integrate(self, model: NumericModel, z0: np.ndarray, p: np.ndarray, grid: np.ndarray,
                  max_norm: float, segments: int) -> Run:
        return runners.run_unrolled(model, z0, p, grid, _step(self.dt, grid), self.iterations,
                                    max_norm)


#: The one table of solvers, by name (``simulate`` offers all; batches those with ``batch``).
SOLVERS: dict[str, type[Solver]] = {c.name: c for c in (Dopri5, Cvodes, Erk, RK4, Midpoint,
                                                         UnrolledMidpoint)}

#: The name of the solver ``simulate`` (and ``relax``, ``rpgeom simulate``) use by default.
DEFAULT_SOLVER = Dopri5.name

# the keyword spelling of the options: ``newton_iterations`` is UnrolledMidpoint's ``iterations``
_KEYWORDS = {"rtol": "rtol", "atol": "atol", "dt": "dt", "newton_tol": "newton_tol",
             "newton_iterations": "iterations", "max_num_steps": "max_num_steps",
             "max_total_steps": "max_total_steps"}


def as_solver(solver: Solver | str | None = None, default: str = DEFAULT_SOLVER,
              **options: Any) -> Solver:
    """The solver object for ``solver`` (an object, a name of :data:`SOLVERS`, or None).

    ``options`` are the keyword spelling (``rtol``, ``atol``, ``dt``, ``newton_tol``,
    ``newton_iterations``, ``max_num_steps``); each goes to the field of that meaning, and
    options the chosen solver does not have are ignored (one set of keywords serves every
    method, as on the command line). ``None`` values mean "the solver's default".

    Raises
    ------
    ValueError
        An unknown solver name (naming the solvers and their meaning), an unknown option,
        options given beside a solver object, or an invalid option value.
    """
    name = default if solver is None else solver
    if (isinstance(name, str) and options.keys() <= _KEYWORDS.keys()
            and all(v is None for v in options.values())):
        return _named(name)  # the common call: a name, no option values (one dict lookup)
    return _build(solver, default, options)


def _build(solver: Solver | str | None, default: str, options: dict[str, Any]) -> Solver:
    """:func:`as_solver`, not memoised."""
    unknown = sorted(set(options) - set(_KEYWORDS))
    if unknown:
        raise TypeError(f"unknown solver option {unknown[0]!r} (options: {', '.join(_KEYWORDS)})")
    given = {k: v for k, v in options.items() if v is not None}
    if isinstance(solver, Solver):
        if given:
            raise ValueError(f"options {sorted(given)} given beside the solver object "
                             f"{solver.describe()}: set them on the object")
        return solver
    name = default if solver is None else solver
    cls = SOLVERS.get(name) if isinstance(name, str) else None
    if cls is None:
        listing = "; ".join(f"{n}: {c.meaning}" for n, c in SOLVERS.items())
        raise ValueError(f"unknown method {name!r} (methods: {listing})")
    own = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    return cls(**{_KEYWORDS[k]: v for k, v in given.items() if _KEYWORDS[k] in own})


@functools.lru_cache(maxsize=64)
def _named(name: str) -> Solver:
    """The solver of that name with its default options (frozen: one object serves all)."""
    return _build(name, name, {})
