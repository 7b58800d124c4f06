r"""The geometry tables of a system file: ``algebra``, ``[metric]`` and ``[bracket]``.

Each reader takes the :class:`~rpgeom.io.toml_source.TomlSource` of the file (the format is
documented in :mod:`rpgeom.io.system_file`) and raises
:class:`~rpgeom.io.toml_source.SystemFileError` naming the line of the offending key.
"""

from __future__ import annotations

from typing import Any

import sympy

from rpgeom import algebras
from rpgeom.algebras.lie_algebra import LieAlgebra, LieAlgebraError
from rpgeom.geometry.brackets import FourBracket, KulkarniNomizuBracket
from rpgeom.geometry.metric import (
    ConstantMetric,
    EuclideanMetric,
    KillingMetric,
    Metric,
    MetricField,
)
from rpgeom.geometry.poisson import LiePoisson
from rpgeom.io.toml_source import SystemFileError, TomlSource, close_match, describe_type

__all__ = ["read_algebra", "read_metric", "read_bracket", "ALGEBRA_KEYS", "METRIC_KEYS",
           "METRIC_KINDS", "BRACKET_KEYS", "BRACKET_KINDS"]

ALGEBRA_KEYS = ("structure_constants", "matrices", "basis", "name")
METRIC_KEYS = ("kind", "matrix")
METRIC_KINDS = ("euclidean", "killing", "constant", "field")
BRACKET_KEYS = ("kind", "sigma", "mu")
BRACKET_KINDS = ("curvature", "kulkarni_nomizu")


def read_algebra(src: TomlSource, dim: int) -> LieAlgebra:
    """The ``algebra`` key: a registered name (:func:`rpgeom.algebras.parse_spec`) or an
    ``[algebra]`` table of 1-based structure constants or matrices (``dim`` coordinates)."""
    if "algebra" not in src.data:
        raise src.error("missing required key 'algebra' (a registered name such as "
                        "\"so3\", or an [algebra] table)")
    spec = src.data["algebra"]
    if isinstance(spec, str):
        try:
            return algebras.parse_spec(spec)
        except (KeyError, ValueError, TypeError) as exc:
            msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
            raise src.fail(f"algebra {spec!r}: {msg}", "algebra") from None
    if not isinstance(spec, dict):
        raise src.fail("'algebra' must be a string (registered name) or a table, got "
                       f"{describe_type(spec)}", "algebra")
    src.unknown(spec, ALGEBRA_KEYS, "algebra")
    sec = "algebra"
    label = spec.get("name", "")
    if not isinstance(label, str):
        raise src.fail(f"algebra name must be a string, got {describe_type(label)}",
                       "name", sec)
    basis: tuple[str, ...] = ()
    if "basis" in spec:
        b = spec["basis"]
        if not isinstance(b, list) or not all(isinstance(x, str) for x in b):
            raise src.fail("algebra basis must be an array of strings", "basis", sec)
        basis = tuple(b)
        dim = len(basis)
    has_sc, has_m = "structure_constants" in spec, "matrices" in spec
    if has_sc == has_m:
        raise src.fail("the [algebra] table needs exactly one of 'structure_constants' "
                       "and 'matrices'", "algebra")
    try:
        if has_sc:
            table = _structure_constants(src, spec["structure_constants"], dim)
            return LieAlgebra(table, basis=basis, name=label, dim=dim)
        mats = _matrices(src, spec["matrices"])
        return LieAlgebra.from_matrices(mats, basis=basis or None, name=label)
    except LieAlgebraError as exc:
        key = "structure_constants" if has_sc else "matrices"
        note = " (indices in this message are zero-based)"
        raise src.fail(f"invalid algebra: {exc}{note}", key, sec) from None

def _structure_constants(src: TomlSource, rows: Any, dim: int) -> dict[tuple[int, int, int], Any]:
    key, sec = "structure_constants", "algebra"
    if not isinstance(rows, list):
        raise src.fail(f"structure_constants must be an array of [i, j, k, value] rows, "
                       f"got {describe_type(rows)}", key, sec)
    table: dict[tuple[int, int, int], Any] = {}
    for r, row in enumerate(rows, 1):
        if not isinstance(row, list) or len(row) != 4:
            got = f"{len(row)} elements" if isinstance(row, list) else describe_type(row)
            raise src.fail(f"structure_constants row {r} must be [i, j, k, value] "
                           f"(4 elements), got {got}", key, sec)
        idx = row[:3]
        for i in idx:
            if isinstance(i, bool) or not isinstance(i, int) or not 1 <= i <= dim:
                raise src.fail(f"structure_constants row {r}: index {i!r} is out of range "
                               f"(indices are 1-based integers 1..{dim})", key, sec)
        i, j, k = (x - 1 for x in idx)
        v = src.exact(row[3], f"structure_constants row {r} value", key, sec)
        if i == j and v != 0:
            raise src.fail(f"structure_constants row {r}: [e{i + 1}, e{i + 1}] must be 0 "
                           "(antisymmetry)", key, sec)
        for key3, val in (((i, j, k), v), ((j, i, k), -v)):
            old = table.get(key3)
            if old is not None and sympy.expand(old - val) != 0:
                a, b, c = (x + 1 for x in key3)
                raise src.fail(f"structure_constants row {r} contradicts an earlier row: "
                               f"C^{{{a}{b}}}_{c} is given as both {old} and {val}", key, sec)
            if i != j:
                table[key3] = val
    return {kk: vv for kk, vv in table.items() if vv != 0}

def _matrices(src: TomlSource, mats: Any) -> list[sympy.Matrix]:
    key, sec = "matrices", "algebra"
    if not isinstance(mats, list) or not mats:
        raise src.fail("matrices must be a non-empty array of square matrices", key, sec)
    size = None
    out = []
    for m, rows in enumerate(mats, 1):
        if not isinstance(rows, list) or not rows or not all(isinstance(r, list) for r in rows):
            raise src.fail(f"matrix {m} must be an array of rows", key, sec)
        size = len(rows) if size is None else size
        src.matrix_shape(rows, size, f"matrix {m}", key, sec)
        out.append(sympy.Matrix([[src.exact(v, f"matrix {m} entry", key, sec) for v in row]
                                 for row in rows]))
    return out

def read_metric(src: TomlSource, alg: LieAlgebra, dim: int,
                names: dict[str, sympy.Expr], poisson: LiePoisson) -> Metric:
    """The ``[metric]`` table (default Euclidean): ``euclidean``, ``killing``, ``constant``
    with exact entries, or ``field`` with expression entries."""
    table = src.table("metric", METRIC_KEYS, required=False)
    if table is None:
        return EuclideanMetric(dim)
    sec = "metric"
    kind = table.get("kind")
    if kind is None:
        raise src.fail(f"[metric] needs 'kind' (one of {', '.join(METRIC_KINDS)})",
                       "metric")
    if kind not in METRIC_KINDS:
        hint = close_match(str(kind), METRIC_KINDS)
        raise src.fail(f"unknown metric kind {kind!r}{hint} "
                       f"(one of {', '.join(METRIC_KINDS)})", "kind", sec)
    has_matrix = "matrix" in table
    if kind in ("euclidean", "killing"):
        if has_matrix:
            raise src.fail(f"metric kind {kind!r} takes no 'matrix'", "matrix", sec)
        if kind == "euclidean":
            return EuclideanMetric(dim)
        try:
            return KillingMetric(alg)
        except ValueError as exc:
            raise src.fail(str(exc), "kind", sec) from None
    if not has_matrix:
        raise src.fail(f"metric kind {kind!r} needs 'matrix' ({dim}x{dim})", "kind", sec)
    rows = src.matrix_shape(table["matrix"], dim, "metric matrix", "matrix", sec)
    try:
        if kind == "constant":
            entries = [[src.exact(v, "metric entry", "matrix", sec) for v in row]
                       for row in rows]
            return ConstantMetric(entries)
        entries = [[src.expression(v, names, "matrix", sec) for v in row] for row in rows]
        return MetricField(entries, coords=poisson.coords)
    except ValueError as exc:
        if isinstance(exc, SystemFileError):
            raise
        note = " (indices in this message are zero-based)" if "g[" in str(exc) else ""
        raise src.fail(f"{exc}{note}", "matrix", sec) from None



def read_bracket(src: TomlSource, names: dict[str, sympy.Expr], poisson: LiePoisson
                 ) -> FourBracket | None:
    r"""The ``[bracket]`` table: None for the metric's curvature (the default), or a
    :class:`~rpgeom.geometry.brackets.KulkarniNomizuBracket` of the symmetric
    :math:`\sigma, \mu` (``n x n`` matrices of expression strings or numbers in the
    coordinates and parameters)."""
    table = src.table("bracket", BRACKET_KEYS, required=False)
    if table is None:
        return None
    sec = "bracket"
    kind = table.get("kind", "curvature")
    if kind not in BRACKET_KINDS:
        hint = close_match(str(kind), BRACKET_KINDS)
        raise src.fail(f"unknown bracket kind {kind!r}{hint} (one of "
                       f"{', '.join(BRACKET_KINDS)})", "kind", sec)
    given = [k for k in ("sigma", "mu") if k in table]
    if kind == "curvature":
        if given:
            raise src.fail(f"bracket kind 'curvature' takes no '{given[0]}' (it is the "
                           "curvature of the [metric])", given[0], sec)
        return None
    missing = [k for k in ("sigma", "mu") if k not in table]
    if missing:
        raise src.fail(f"bracket kind 'kulkarni_nomizu' needs 'sigma' and 'mu' (symmetric "
                       f"{poisson.dim}x{poisson.dim} matrices); '{missing[0]}' is missing",
                       "kind", sec)
    mats = []
    for key in ("sigma", "mu"):
        rows = src.matrix_shape(table[key], poisson.dim, f"bracket {key}", key, sec)
        mats.append([[src.expression(v, names, key, sec) for v in row] for row in rows])
    try:
        return KulkarniNomizuBracket(mats[0], mats[1], coords=poisson.coords)
    except ValueError as exc:  # not symmetric
        key = "sigma" if "sigma" in str(exc) else "mu"
        raise src.fail(f"bracket {exc}", key, sec) from None
