"""The CasADi functions a system exports to C (``rpgeom codegen``).

Each exported function takes ``(z, p)`` (steps also ``dt``; controls the state blocks and
``p``) and is written to C as ``<system name>_<key>`` by :func:`rpgeom.compile.codegen.export_c`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi as ca

from rpgeom.compile.codegen import export_c
from rpgeom.compile.target import bake_parameters, get_target
from rpgeom.dynamics.gate import admit_run
from rpgeom.dynamics.steps import UNROLLED_ITERATIONS, midpoint_unrolled_step, rk4_step

if TYPE_CHECKING:
    from rpgeom.dynamics.system import MetriplecticSystem

__all__ = ["step_functions", "with_residual", "control_function", "export_functions",
           "export_metadata", "export_system"]


def step_functions(system: MetriplecticSystem, newton_iterations: int = UNROLLED_ITERATIONS
                   ) -> dict[str, ca.Function]:
    """Fixed-step steps ``(z, p, dt) -> z_next``: RK4 and the unrolled implicit midpoint.

    The C names keep the suffix ``step_midpoint`` (the exported C API); the algorithm is
    the method ``"midpoint_unrolled"`` (:func:`rpgeom.dynamics.steps.midpoint_unrolled_step`).
    """
    return {"step_rk4": rk4_step(system.rhs),
            "step_midpoint": with_residual(
                midpoint_unrolled_step(system.rhs, system.jac, newton_iterations), system.rhs)}


def with_residual(step: ca.Function, rhs: ca.Function) -> ca.Function:
    r"""``(z, p, dt) -> (z_next, residual)``: the step and how well it solved its equation.

    ``residual`` is :math:`\sum_i |r_i| / (1 + \sum_i |z_{next,i}|)` with
    :math:`r = z_{next} - z - \Delta t\, f((z + z_{next})/2, p)`, the implicit-midpoint
    equation left after the last Newton iteration, relative to the state's size. In
    exact arithmetic it shrinks quadratically with the iterations; in floating point it
    stops at a few unit roundoffs. The C entry point compares it with a tolerance
    (:func:`rpgeom.compile.c_api.tolerance`) and returns a convergence flag. Sums, not
    maxima: ``fmax`` would be a libm call on a microcontroller and would drop a NaN,
    which a sum keeps (a NaN residual is "not converged").
    """
    z = ca.SX.sym("z", step.nnz_in(0))
    p = ca.SX.sym("p", step.nnz_in(1))
    dt = ca.SX.sym("dt")
    z1 = step(z, p, dt)
    r = z1 - z - dt * rhs((z + z1) / 2, p)
    residual = ca.sum1(ca.fabs(r)) / (1 + ca.sum1(ca.fabs(z1)))
    return ca.Function(step.name(), [z, p, dt], [z1, residual], ["z", "p", "dt"],
                       [step.name_out(0), "residual"])


def control_function(system: MetriplecticSystem, name: str) -> ca.Function:
    """``<control>(block_1, ..., block_m, p)``: the dissipative rate of the control's block.

    The inputs are the state blocks in declaration order (e.g. ``L``, ``Gamma``), so a
    controller passes its measured quantities directly.
    """
    if name not in system.controls:
        raise KeyError(f"system {system.name!r} has no control {name!r} "
                       f"(controls: {', '.join(system.controls) or 'none'})")
    ins = {b: ca.SX.sym(b, len(idx)) for b, idx in system.blocks.items()}
    z: list[Any] = [None] * system.dim
    for b, idx in system.blocks.items():
        for k, i in enumerate(idx):
            z[i] = ins[b][k]
    p = ca.SX.sym("p", len(system.parameters))
    zd = system.dissipative_field_function(ca.vertcat(*z), p)
    out = ca.vertcat(*[zd[i] for i in system.blocks[system.controls[name]]])
    return ca.Function(name, [*ins.values(), p], [out], [*ins, "p"], [name])


def export_functions(system: MetriplecticSystem, newton_iterations: int = UNROLLED_ITERATIONS
                     ) -> dict[str, ca.Function]:
    """Every function exported to C, keyed by its C suffix (controls included)."""
    return {"rhs": system.rhs, "jac": system.jac,
            "hamiltonian_field": system.hamiltonian_field_function,
            "dissipative_field": system.dissipative_field_function,
            "invariants": system.invariants,
            **step_functions(system, newton_iterations),
            **{c: control_function(system, c) for c in system.controls}}


def export_metadata(system: MetriplecticSystem,
                    newton_iterations: int = UNROLLED_ITERATIONS) -> dict[str, Any]:
    """The manifest entries describing the exported system."""
    return {"state": system.state_names, "parameters": system.parameter_names,
            "parameter_values": dict(system.parameters), "source_hash": system.source_hash,
            "invariants": system.invariant_names, "newton_iterations": newton_iterations}


def export_system(system: MetriplecticSystem, out_dir: Any, *, target: str = "host",
                  precision: str | None = None, bake: bool | None = None, force: bool = False,
                  newton_iterations: int = UNROLLED_ITERATIONS,
                  allow_indefinite: bool = False, c_name: str | None = None) -> list[Any]:
    """Write ``<name>.c``, ``<name>.h`` and ``manifest.json`` for ``target``.

    The gate of :mod:`rpgeom.dynamics.gate` applies first: a system whose dissipation is
    proven indefinite is not exported unless ``allow_indefinite``.

    Parameters
    ----------
    target : str
        ``"host"`` (double, parameters at run time) or ``"cortex-m4f"`` (float,
        parameters baked), see :data:`rpgeom.compile.target.TARGETS`.
    precision : {"double", "single"}, optional
        Default the target's.
    bake : bool, optional
        Compile the current parameter values in as constants (the functions keep their
        ``p`` input, unread, so the C layout does not change; divisions by constants
        become multiplications by precomputed reciprocals). Default the target's. The
        manifest records the baked values under ``baked_parameters``.
    c_name : str, optional
        The name of the files and the prefix of every C symbol (default the system's
        name): two exports of one system (a plant and a controller) link together.
    """
    admit_run(system, "codegen", allow_indefinite)
    tgt = get_target(target)
    bake = tgt.bake if bake is None else bake
    functions = export_functions(system, newton_iterations)
    meta = export_metadata(system, newton_iterations)
    if bake:
        values = {"p": list(system.parameter_vector)}
        names = {"p": list(system.parameter_names)}
        functions = {k: bake_parameters(f, values, names) for k, f in functions.items()}
        meta = {**meta, "baked_parameters": dict(system.parameters)}
    return export_c(c_name or system.name, functions, out_dir, metadata=meta, precision=precision,
                    target=tgt, force=force)
