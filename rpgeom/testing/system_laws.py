r"""Law checks for a metriplectic system: exact conservation laws and sampled numerics.

Exact (sympy, on the system's derived equations :math:`\dot z = J\nabla H + s M\nabla S`):
the entropy and every declared Casimir are Casimirs of :math:`J`; :math:`\nabla H\cdot\dot z = 0`
and :math:`\nabla C\cdot\dot z = 0` for every invariant the system reports as conserved;
:math:`M\nabla H = 0`; and the equations are the Hamiltonian part plus the dissipative part,
recomputed here from :math:`J`, :math:`H`, the bracket matrix :math:`M`, the scale :math:`s`
and :math:`S`. Sampled (floats, at states satisfying the state constraints): the entropy
production :math:`\nabla S\cdot(sM\nabla S) \ge 0` and the CasADi right-hand side against
the sympy equations. First of all the gate's rule (:mod:`rpgeom.dynamics.gate`): the
admissibility verdict is not ``violated`` (unless ``allow_indefinite``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import sympy

from rpgeom.core.checks import CheckResult
from rpgeom.core.exact import is_zero
from rpgeom.dynamics.admissibility import VIOLATED
from rpgeom.dynamics.system import MetriplecticSystem
from rpgeom.testing.report import LawReport

__all__ = ["check_system", "sample_states"]


def _grad(f: Any, coords: Sequence[sympy.Symbol]) -> list[sympy.Expr]:
    return [sympy.diff(f, z) for z in coords]


def _nonzero(pairs: Any) -> dict[tuple[int, ...], Any]:
    return {k: sympy.factor(sympy.cancel(v)) for k, v in pairs if not is_zero(v)}


def _exact_laws(system: MetriplecticSystem) -> list[CheckResult]:
    z, n = system.coords, system.dim
    j = system.poisson.matrix()
    eqs = system.equations
    entropy = system.entropy if system.entropy is not None else sympy.Integer(0)
    cas = list((system.casimirs or {}).items())
    conserved = list(system.conserved.items())
    grad_h, grad_s = _grad(system.hamiltonian, z), _grad(entropy, z)
    m = system.bracket.matrix()

    def j_times(grad: list[sympy.Expr], i: int) -> sympy.Expr:
        return sum((j[i, b] * grad[b] for b in range(n)), sympy.Integer(0))

    def rate(f: Any) -> sympy.Expr:
        return sum((d * e for d, e in zip(_grad(f, z), eqs, strict=True)), sympy.Integer(0))

    ham = [j_times(grad_h, i) for i in range(n)]
    dis = [system.dissipation_scale * sum((m[i, b] * grad_s[b] for b in range(n)),
                                          sympy.Integer(0)) for i in range(n)]
    names = ", ".join(name for name, _ in conserved)
    return [
        CheckResult("entropy is a Casimir", _nonzero(
            ((i,), j_times(grad_s, i)) for i in range(n)), "J^{ib} d_b S"),
        CheckResult("Casimirs are Casimirs", _nonzero(
            ((c, i), j_times(_grad(f, z), i)) for c, (_, f) in enumerate(cas) for i in range(n)),
            "J^{ib} d_b C_c for the declared Casimirs C_c, c = "
            + ", ".join(f"{c}: {name}" for c, (name, _) in enumerate(cas))),
        CheckResult("conserved invariants are conserved", _nonzero(
            ((c,), rate(f)) for c, (_, f) in enumerate(conserved)),
            f"d_i C zdot^i for C in ({names})"),
        CheckResult("H in the kernel of the dissipation", _nonzero(
            ((i,), sum((m[i, b] * grad_h[b] for b in range(n)), sympy.Integer(0)))
            for i in range(n)), "M^{ib} d_b H"),
        CheckResult("rhs = Hamiltonian part + dissipative part", _nonzero(
            ((i,), eqs[i] - ham[i] - dis[i]) for i in range(n)),
            "zdot^i - J^{ib} d_b H - s M^{ib} d_b S"),
    ]


def sample_states(system: MetriplecticSystem, count: int, parameters: np.ndarray,
                  seed: int = 0, scale: float = 1.5) -> np.ndarray:
    """``count`` states ~ N(0, scale²) per component that satisfy every state constraint
    (rejection sampling; raises ``ValueError`` if fewer than ``count`` are found in
    ``200 * count`` draws)."""
    rng = np.random.default_rng(seed)
    args = (*system.coords, *system.parameter_symbols)
    tests = [sympy.lambdify(args, c.expression, "numpy") for c in system.state_constraints]
    out: list[np.ndarray] = []
    for _ in range(200 * count):
        z = rng.normal(0.0, scale, system.dim)
        if all(float(t(*z, *parameters)) > 0 for t in tests):
            out.append(z)
            if len(out) == count:
                return np.array(out)
    raise ValueError(f"system {system.name!r}: found only {len(out)} of {count} states "
                     "satisfying the state constraints; pass the samples explicitly")


def _sampled_laws(system: MetriplecticSystem, states: np.ndarray, p: np.ndarray,
                  tolerance: float) -> list[CheckResult]:
    args = (*system.coords, *system.parameter_symbols)
    f = sympy.lambdify(args, system.equations, "numpy")
    entropy = system.entropy if system.entropy is not None else sympy.Integer(0)
    grad_s = sympy.lambdify(args, _grad(entropy, system.coords), "numpy")
    sm = sympy.lambdify(args, system.dissipation_scale * system.bracket.matrix(), "numpy")
    prod, rhs = {}, {}
    for s, z in enumerate(states):
        got = np.asarray(system.rhs(z, p), dtype=float).reshape(-1)
        want = np.asarray(f(*z, *p), dtype=float).reshape(-1)
        gs = np.asarray(grad_s(*z, *p), dtype=float).reshape(-1)
        dz = np.asarray(sm(*z, *p), dtype=float) @ gs
        sdot = float(gs @ dz)
        if sdot < -tolerance * (1.0 + np.linalg.norm(gs) * np.linalg.norm(dz)):
            prod[(s,)] = sdot
        scale = 1.0 + np.abs(want).max()
        for i in np.flatnonzero(np.abs(got - want) > tolerance * scale):
            rhs[(s, int(i))] = float(got[i] - want[i])
    where = " at the sampled states (sample index, component)"
    return [
        CheckResult("entropy production >= 0", prod, "dS/dt = d_i S s M^{ik} d_k S" + where,
                    tolerance),
        CheckResult("CasADi rhs = sympy equations", rhs, "rhs(z, p) - zdot(z, p)" + where,
                    tolerance),
    ]


def _admissible(system: MetriplecticSystem, allow_indefinite: bool) -> list[CheckResult]:
    """The gate's rule (:mod:`rpgeom.dynamics.gate`) as a law: not ``violated``, unless allowed."""
    verdict = system.admissibility
    witness = verdict.witness
    bad = {} if verdict.verdict != VIOLATED or allow_indefinite else {
        ("witness",): witness.value if witness is not None else verdict.reason}
    return [CheckResult("dissipation not proven indefinite", bad,
                        "(F,F) = (F,H;F,H) at the exact witness of the admissibility verdict "
                        "(rpgeom.dynamics.admissibility)")]


def check_system(system: MetriplecticSystem, samples: int | Any = 8,
                 parameters: Mapping[str, float] | None = None, seed: int = 0,
                 tolerance: float = 1e-10, exact: bool = True,
                 allow_indefinite: bool = False) -> LawReport:
    r"""Every law a metriplectic system must satisfy (module docstring).

    Parameters
    ----------
    system : MetriplecticSystem
    samples : int or array_like, shape (m, n)
        Number of random states (drawn by :func:`sample_states` inside the state
        constraints), or the states themselves.
    parameters : mapping, optional
        Parameter values for the sampled checks (default: the system's defaults).
    seed : int
        Seed of the random states.
    tolerance : float
        Relative tolerance of the sampled checks: a residual counts when it exceeds
        ``tolerance * (1 + scale)``, with scale the largest component of the right-hand side
        (or :math:`|\nabla S|\,|sM\nabla S|` for the entropy production). Double-precision
        evaluation of these small expressions agrees to ~1e-15 relative; 1e-10 leaves room
        for cancellation without hiding a wrong term.
    exact : bool
        Run the exact sympy laws (seconds for a 6-dimensional system with a log entropy).
    allow_indefinite : bool
        Accept a dissipation proven indefinite (the gate's opt-in, :mod:`rpgeom.dynamics.gate`);
        by default the verdict ``violated`` is a failed law, as every other door refuses it.
    """
    values = dict(system.parameters)
    values.update(dict(parameters or {}))
    p = np.array([float(values[k]) for k in system.parameter_names])
    states = (sample_states(system, samples, p, seed) if isinstance(samples, int)
              else np.atleast_2d(np.asarray(samples, dtype=float)))
    results = (_admissible(system, allow_indefinite) + (_exact_laws(system) if exact else [])
               + _sampled_laws(system, states, p, tolerance))
    return LawReport(f"system {system.name}", tuple(results))
