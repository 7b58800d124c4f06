r"""Law checks for Lie algebras, Poisson structures, connections and curvatures.

Each ``check_*`` returns a :class:`~rpgeom.testing.report.LawReport`; exact inputs are
checked exactly (sympy, rational functions decided by cancellation). The algebra and
curvature checks are written here from the definitions, not through the library's own
``check_*`` methods, so they are a second method for rpgeom's objects and the only one for
a user's implementation of the abstract classes.
"""

from __future__ import annotations

import itertools
from collections import defaultdict
from collections.abc import Mapping
from typing import Any, cast

import numpy as np
import sympy

from rpgeom.algebras.lie_algebra import LieAlgebra
from rpgeom.core.checks import CheckResult
from rpgeom.core.exact import is_zero
from rpgeom.geometry.connection import ContravariantConnection
from rpgeom.geometry.curvature import Curvature
from rpgeom.geometry.metric import Metric
from rpgeom.geometry.poisson import LiePoisson, PoissonStructure
from rpgeom.testing.report import LawReport

__all__ = ["check_algebra", "check_poisson", "check_connection", "check_curvature",
           "structure_table"]

Index3 = tuple[int, int, int]


def structure_table(table: Any) -> tuple[int, dict[Index3, sympy.Expr]]:
    """``(n, {(i, j, k): C^{ij}_k})`` from a :class:`LieAlgebra`, a sparse mapping or a dense
    ``(n, n, n)`` nested sequence, *without* validating it (that is what the checks do).

    Raises ``ValueError`` for inexact (floating-point) entries.
    """
    if isinstance(table, LieAlgebra):
        return table.dim, dict(table.constants)
    if isinstance(table, Mapping):
        items = [(tuple(int(a) for a in key), v) for key, v in table.items()]
        n = 1 + max((max(key) for key, _ in items), default=-1)
    else:
        arr = np.asarray(table, dtype=object)
        if arr.ndim != 3 or len(set(arr.shape)) != 1:
            raise ValueError(f"a dense structure table has shape (n, n, n), got {arr.shape}")
        n = arr.shape[0]
        items = [(idx, arr[idx]) for idx in itertools.product(range(n), repeat=3)]
    out: dict[Index3, sympy.Expr] = {}
    for key, v in items:
        v = sympy.sympify(v)
        if v.has(sympy.Float):
            raise ValueError(f"C{list(key)} = {v}: structure constants must be exact")
        if v != 0:
            out[key] = v  # type: ignore[index]
    return n, out


def _antisymmetry(c: dict[Index3, Any]) -> CheckResult:
    res = {}
    for i, j, k in {(min(a, b), max(a, b), k) for a, b, k in c}:
        r = sympy.expand(c.get((i, j, k), 0) + c.get((j, i, k), 0))
        if r != 0:
            res[(i, j, k)] = r
    return CheckResult("antisymmetry", res, "C^{ij}_k + C^{ji}_k")


def _jacobi(c: dict[Index3, Any]) -> CheckResult:
    """``[[e_i, e_j], e_k] + cyclic`` for ``i < j < k`` by a sparse loop over the table."""
    by_first: dict[int, list[tuple[int, int, Any]]] = defaultdict(list)
    for (a, k, l), v in c.items():
        by_first[a].append((k, l, v))
    t: dict[tuple[int, int, int, int], Any] = defaultdict(int)  # C^{ij}_a C^{ak}_l
    for (i, j, a), v in c.items():
        for k, l, w in by_first.get(a, ()):
            t[(i, j, k, l)] += v * w
    res = {}
    for i, j, k, l in {(*sorted(key[:3]), key[3]) for key in t}:
        if i < j < k:
            r = sympy.expand(t.get((i, j, k, l), 0) + t.get((j, k, i, l), 0)
                             + t.get((k, i, j, l), 0))
            if r != 0:
                res[(i, j, k, l)] = r
    return CheckResult("Jacobi identity (algebra)", res,
                       "C^{ij}_a C^{ak}_l + C^{jk}_a C^{ai}_l + C^{ki}_a C^{aj}_l, i<j<k")


def check_algebra(algebra: Any, poisson: bool = True) -> LawReport:
    r"""Antisymmetry and Jacobi of a structure-constant table, and Jacobi of its Lie–Poisson
    tensor :math:`J^{ij} = -C^{ij}_k z^k`.

    Parameters
    ----------
    algebra : LieAlgebra, mapping or (n, n, n) nested sequence
        A raw table is checked without going through :class:`LieAlgebra`'s validating
        constructor (so a table can be diagnosed before it is built).
    poisson : bool
        Also check the Lie–Poisson Jacobi identity (only for a :class:`LieAlgebra`).
    """
    n, c = structure_table(algebra)
    results = [_antisymmetry(c), _jacobi(c)]
    if poisson and isinstance(algebra, LieAlgebra):
        results.append(LiePoisson(algebra).check_jacobi())
    label = getattr(algebra, "name", "") or f"table of dimension {n}"
    return LawReport(f"algebra {label}", tuple(results))


def check_poisson(poisson: PoissonStructure) -> LawReport:
    """:math:`J^{ij} = -J^{ji}` and the Jacobi identity, exactly."""
    j = poisson.matrix()
    n = poisson.dim
    skew = {(a, b): sympy.expand(j[a, b] + j[b, a]) for a in range(n) for b in range(a, n)}
    skew = {k: v for k, v in skew.items() if not is_zero(v)}
    results = (CheckResult("antisymmetry of J", skew, "J^{ij} + J^{ji}"), poisson.check_jacobi())
    return LawReport(f"Poisson structure of dimension {n}", results)


def check_connection(connection: ContravariantConnection) -> LawReport:
    r"""Torsion-free, :math:`\Gamma^{ij}_k - \Gamma^{ji}_k = \partial_k J^{ij}`, and metric
    compatible, :math:`J^{ia}\partial_a g^{jk} = g^{ka}\Gamma^{ij}_a + g^{ja}\Gamma^{ik}_a`."""
    results = (connection.check_torsion_free(), connection.check_metric_compatibility())
    return LawReport(f"connection {type(connection).__name__}", results)


def _residuals(pairs: Any, tolerance: float | None) -> dict[tuple[int, ...], Any]:
    out = {}
    for key, r in pairs:
        if tolerance is None:
            r = sympy.sympify(r)
            if not is_zero(r):
                out[key] = sympy.factor(sympy.cancel(r))
        elif abs(complex(r)) > tolerance:
            out[key] = r
    return out


def _components(curvature: Curvature, exact: bool) -> tuple[np.ndarray, np.ndarray]:
    """``E[i,j,k,l] = R^{ijk}_l`` through :meth:`Curvature.action` and ``T = R^{ijkl}``."""
    n = curvature.dim
    one, zero = (sympy.Integer(1), sympy.Integer(0)) if exact else (1.0, 0.0)
    basis = [[one if a == i else zero for a in range(n)] for i in range(n)]
    endo = np.empty((n, n, n, n), dtype=object if exact else float)
    for i, j, k in itertools.product(range(n), repeat=3):
        endo[i, j, k, :] = np.asarray(curvature.action(basis[i], basis[j], basis[k]))
    kind: Any = object if exact else float
    metric = cast(Metric, curvature.metric)
    g = np.array(metric.matrix().tolist(), dtype=kind)
    tensor = np.einsum("ijla,ak->ijkl", endo, g)  # R^{ijkl} = R^{ijl}_a g^{ak}
    return endo, tensor


def check_curvature(curvature: Curvature, tolerance: float | None = None) -> LawReport:
    r"""The algebraic symmetries and Bianchi I of :math:`R`, from its primitive
    :meth:`~rpgeom.geometry.curvature.Curvature.action` on basis covectors.

    With :math:`R^{ijkl} = R^{ijl}_a g^{ak}` (rpgeom's 4-bracket convention):
    :math:`R^{ijkl} = -R^{jikl}`, :math:`R^{ijkl} = -R^{ijlk}` (metric compatibility),
    :math:`R^{ijkl} = R^{klij}` and :math:`R^{ijk}_l + R^{jki}_l + R^{kij}_l = 0`.
    Exact when ``tolerance`` is None (sympy covectors), else in floats with that absolute
    tolerance (for a floating-point implementation such as the operator curvature).
    """
    exact = tolerance is None
    e, t = _components(curvature, exact)
    n = curvature.dim
    idx = list(itertools.product(range(n), repeat=4))
    results = (
        CheckResult("antisymmetry", _residuals(
            ((q, t[q] + t[q[1], q[0], q[2], q[3]]) for q in idx), tolerance),
            "R^{ijkl} + R^{jikl}", tolerance),
        CheckResult("skew in the last pair", _residuals(
            ((q, t[q] + t[q[0], q[1], q[3], q[2]]) for q in idx), tolerance),
            "R^{ijkl} + R^{ijlk}", tolerance),
        CheckResult("pair symmetry", _residuals(
            ((q, t[q] - t[q[2], q[3], q[0], q[1]]) for q in idx), tolerance),
            "R^{ijkl} - R^{klij}", tolerance),
        CheckResult("Bianchi I", _residuals(
            ((q, e[q] + e[q[1], q[2], q[0], q[3]] + e[q[2], q[0], q[1], q[3]]) for q in idx),
            tolerance), "R^{ijk}_l + R^{jki}_l + R^{kij}_l", tolerance),
    )
    return LawReport(f"curvature {type(curvature).__name__} of dimension {n}", results)
