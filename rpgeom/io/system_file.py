r"""TOML system files: a metriplectic system on a Lie–Poisson space, without Python.

:func:`load_system` reads a file such as::

    name = "my_body"
    algebra = "so3"
    coordinates = ["L1", "L2", "L3"]

    [parameters]
    I1 = 1.0

    [expressions]
    hamiltonian = "L1**2/(2*I1) + L2**2/(2*I1) + L3**2/(2*I1)"
    entropy = "(L1**2 + L2**2 + L3**2)/2"

    [metric]
    kind = "euclidean"

and returns a :class:`~rpgeom.dynamics.system.MetriplecticSystem`.  Every expression string is
parsed by :func:`rpgeom.io.expressions.parse_expression` (a whitelisted syntax-tree walk);
nothing in a file is ever evaluated, executed or passed to sympy's string conversion.

Top-level keys
--------------
``name`` (required, str)
    An identifier (letters, digits, ``_``; not starting with a digit): it is also the
    prefix of generated C functions.
``algebra`` (required)
    Either a string naming a registered algebra, in the syntax of
    :func:`rpgeom.algebras.parse_spec` (``"so3"``, ``"so:n=4"``, ``"bianchi_VI:h=2"``), or a
    table (``[algebra]``) with exactly one of

    * ``structure_constants = [[i, j, k, value], ...]``: :math:`[e_i, e_j] = \ldots + value\,e_k`,
      i.e. :math:`C^{ij}_k = value`.  Indices are **1-based** (``1..n``), as in the paper and
      the CLI's names ``L1, L2, L3``.  The antisymmetric partner :math:`C^{ji}_k = -value`
      is implied; giving it too is allowed if it agrees.  Unlisted constants are zero.
      The dimension ``n`` is the number of coordinates (or of ``basis`` names, if given).
    * ``matrices = [[[...], ...], ...]``: square matrices of one size, the basis of a matrix
      Lie algebra with the commutator bracket (:meth:`LieAlgebra.from_matrices`).

    and optionally ``basis = [names]`` (the basis names; default ``e1..en``) and
    ``name``.  Structure constants and matrix entries are exact: integers, or strings
    denoting exact numbers (``"1/2"``, ``"-3"``, ``"sqrt(2)"``; parsed by the restricted
    parser with no names).  TOML floats are refused there (``0.1`` is not ``1/10``).
    The table is validated: antisymmetry and the Jacobi identity.
``coordinates`` (required, list of str)
    Names of the Lie–Poisson coordinates :math:`z^k` (one per basis element, in order).
    Distinct identifiers, not Python keywords and not the functions of the expression
    grammar (``sin``, ``exp``, ...).
``sign`` (optional, -1 or 1; default -1)
    The Lie–Poisson sign, :math:`J^{ij} = \mathrm{sign}\,C^{ij}_k z^k` (see
    :class:`~rpgeom.geometry.poisson.LiePoisson`).
``dissipation_scale`` (optional; default 1)
    A number or an expression string (in coordinates and parameters).
``description`` (optional, str)
    A short description of the system.

Tables
------
``[parameters]`` (optional)
    ``NAME = number``: default values (finite TOML integers or floats).  Names follow
    the rules for coordinates and must differ from them.  Order defines the CasADi
    parameter vector.
``[expressions]`` (required)
    ``hamiltonian`` (required) and ``entropy`` (optional; without it the system is
    purely Hamiltonian): expression strings in the coordinates and parameters.
``[metric]`` (optional; default Euclidean)
    ``kind = "euclidean"``; ``"killing"`` (semisimple algebras); ``"constant"`` with
    ``matrix = [[...]]`` of exact entries (as for structure constants); or ``"field"`` with
    ``matrix = [[...]]`` of expression strings (or integers) in the coordinates and
    parameters.  The matrix must be ``n x n``, symmetric and nonsingular.
``[casimirs]`` (optional)
    ``NAME = "expression"``: the Casimirs to monitor (default: a basis of the polynomial
    Casimirs up to degree 2).

Unknown keys and tables are refused (typo protection).

Errors
------
Every problem raises :class:`SystemFileError` (a :class:`ValueError`) whose message reads
``"<file>:<line>: <what is wrong>"``, or ``"<file>: <what is wrong>"`` when no line can be
attributed.  The line is found by scanning the raw text for the offending key.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, final

import sympy

from rpgeom import algebras
from rpgeom.algebras.lie_algebra import LieAlgebra, LieAlgebraError
from rpgeom.compile.identifiers import RESERVED_INVARIANTS, c_identifier, check_name
from rpgeom.core.limits import limits
from rpgeom.dynamics.system import MetriplecticSystem, parameter_symbols
from rpgeom.geometry.metric import (
    ConstantMetric,
    EuclideanMetric,
    KillingMetric,
    Metric,
    MetricField,
)
from rpgeom.geometry.poisson import LiePoisson
from rpgeom.io.toml_source import (
    IDENTIFIER,
    SystemFileError,
    TomlSource,
    close_match,
    describe_type,
    read_toml,
)

__all__ = ["SystemFileError", "load_system", "TOP_LEVEL_KEYS"]

TOP_LEVEL_KEYS = ("name", "description", "algebra", "coordinates", "sign", "dissipation_scale",
                  "parameters", "expressions", "metric", "casimirs")
_ALGEBRA_KEYS = ("structure_constants", "matrices", "basis", "name")
_EXPRESSION_KEYS = ("hamiltonian", "entropy")
_METRIC_KEYS = ("kind", "matrix")
_METRIC_KINDS = ("euclidean", "killing", "constant", "field")


@final
class _Reader:
    """Builds a system from a :class:`~rpgeom.io.toml_source.TomlSource` (the schema above)."""

    def __init__(self, src: TomlSource):
        self.src = src

    def name(self) -> str:
        if "name" not in self.src.data:
            raise self.src.error("missing required key 'name'")
        name = self.src.data["name"]
        if not isinstance(name, str):
            raise self.src.fail(f"'name' must be a string, got {describe_type(name)}", "name")
        shown = repr(name) if len(name) <= 40 else repr(name[:37] + "...")
        if not IDENTIFIER.match(name):
            raise self.src.fail(f"'name' {shown} must be an identifier (ASCII letters, digits "
                                "and _, not starting with a digit): it prefixes generated C "
                                "functions", "name")
        try:
            check_name(name, "system")
            c_identifier(name)
        except ValueError as exc:
            raise self.src.fail(str(exc), "name") from None
        return name

    def coordinates(self) -> list[str]:
        if "coordinates" not in self.src.data:
            raise self.src.error("missing required key 'coordinates' (names of the Lie–Poisson "
                             "coordinates, one per basis element)")
        coords = self.src.data["coordinates"]
        if not isinstance(coords, list) or not coords:
            raise self.src.fail("'coordinates' must be a non-empty array of strings, got "
                            f"{describe_type(coords)}", "coordinates")
        out = [self.src.identifier(c, "coordinate", "coordinates", "") for c in coords]
        seen: set[str] = set()
        for c in out:
            if c in seen:
                raise self.src.fail(f"duplicate coordinate name {c!r}", "coordinates")
            seen.add(c)
        return out

    def parameters(self, coords: list[str]) -> dict[str, float]:
        table = self.src.table("parameters", (), required=False) or {}
        out: dict[str, float] = {}
        for k, v in table.items():
            self.src.identifier(k, "parameter name", k, "parameters")
            if k in coords:
                raise self.src.fail(f"parameter {k!r} clashes with the coordinate of the same name",
                                k, "parameters")
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise self.src.fail(f"parameter {k} must be a number, got {describe_type(v)} "
                                    f"{v!r}", k, "parameters")
            if not math.isfinite(v):
                raise self.src.fail(f"parameter {k} = {v} is not a finite number", k,
                                    "parameters")
            out[k] = float(v)
        return out

    def algebra(self, dim: int) -> LieAlgebra:
        if "algebra" not in self.src.data:
            raise self.src.error("missing required key 'algebra' (a registered name such as "
                             "\"so3\", or an [algebra] table)")
        spec = self.src.data["algebra"]
        if isinstance(spec, str):
            try:
                return algebras.parse_spec(spec)
            except (KeyError, ValueError, TypeError) as exc:
                msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
                raise self.src.fail(f"algebra {spec!r}: {msg}", "algebra") from None
        if not isinstance(spec, dict):
            raise self.src.fail("'algebra' must be a string (registered name) or a table, got "
                            f"{describe_type(spec)}", "algebra")
        self.src.unknown(spec, _ALGEBRA_KEYS, "algebra")
        sec = "algebra"
        label = spec.get("name", "")
        if not isinstance(label, str):
            raise self.src.fail(f"algebra name must be a string, got {describe_type(label)}",
                                "name", sec)
        basis: tuple[str, ...] = ()
        if "basis" in spec:
            b = spec["basis"]
            if not isinstance(b, list) or not all(isinstance(x, str) for x in b):
                raise self.src.fail("algebra basis must be an array of strings", "basis", sec)
            basis = tuple(b)
            dim = len(basis)
        has_sc, has_m = "structure_constants" in spec, "matrices" in spec
        if has_sc == has_m:
            raise self.src.fail("the [algebra] table needs exactly one of 'structure_constants' "
                            "and 'matrices'", "algebra")
        try:
            if has_sc:
                table = self.structure_constants(spec["structure_constants"], dim)
                return LieAlgebra(table, basis=basis, name=label, dim=dim)
            mats = self.matrices(spec["matrices"])
            return LieAlgebra.from_matrices(mats, basis=basis or None, name=label)
        except LieAlgebraError as exc:
            key = "structure_constants" if has_sc else "matrices"
            note = " (indices in this message are zero-based)"
            raise self.src.fail(f"invalid algebra: {exc}{note}", key, sec) from None

    def structure_constants(self, rows: Any, dim: int) -> dict[tuple[int, int, int], Any]:
        key, sec = "structure_constants", "algebra"
        if not isinstance(rows, list):
            raise self.src.fail(f"structure_constants must be an array of [i, j, k, value] rows, "
                            f"got {describe_type(rows)}", key, sec)
        table: dict[tuple[int, int, int], Any] = {}
        for r, row in enumerate(rows, 1):
            if not isinstance(row, list) or len(row) != 4:
                got = f"{len(row)} elements" if isinstance(row, list) else describe_type(row)
                raise self.src.fail(f"structure_constants row {r} must be [i, j, k, value] "
                                f"(4 elements), got {got}", key, sec)
            idx = row[:3]
            for i in idx:
                if isinstance(i, bool) or not isinstance(i, int) or not 1 <= i <= dim:
                    raise self.src.fail(f"structure_constants row {r}: index {i!r} is out of range "
                                    f"(indices are 1-based integers 1..{dim})", key, sec)
            i, j, k = (x - 1 for x in idx)
            v = self.src.exact(row[3], f"structure_constants row {r} value", key, sec)
            if i == j and v != 0:
                raise self.src.fail(f"structure_constants row {r}: [e{i + 1}, e{i + 1}] must be 0 "
                                "(antisymmetry)", key, sec)
            for key3, val in (((i, j, k), v), ((j, i, k), -v)):
                old = table.get(key3)
                if old is not None and sympy.expand(old - val) != 0:
                    a, b, c = (x + 1 for x in key3)
                    raise self.src.fail(f"structure_constants row {r} contradicts an earlier row: "
                                    f"C^{{{a}{b}}}_{c} is given as both {old} and {val}", key, sec)
                if i != j:
                    table[key3] = val
        return {kk: vv for kk, vv in table.items() if vv != 0}

    def matrices(self, mats: Any) -> list[sympy.Matrix]:
        key, sec = "matrices", "algebra"
        if not isinstance(mats, list) or not mats:
            raise self.src.fail("matrices must be a non-empty array of square matrices", key, sec)
        size = None
        out = []
        for m, rows in enumerate(mats, 1):
            if not isinstance(rows, list) or not rows or not all(isinstance(r, list) for r in rows):
                raise self.src.fail(f"matrix {m} must be an array of rows", key, sec)
            size = len(rows) if size is None else size
            self.src.matrix_shape(rows, size, f"matrix {m}", key, sec)
            out.append(sympy.Matrix([[self.src.exact(v, f"matrix {m} entry", key, sec) for v in row]
                                     for row in rows]))
        return out

    def metric(self, alg: LieAlgebra, dim: int, coords: dict[str, sympy.Expr],
               names: dict[str, sympy.Expr], poisson: LiePoisson) -> Metric:
        table = self.src.table("metric", _METRIC_KEYS, required=False)
        if table is None:
            return EuclideanMetric(dim)
        sec = "metric"
        kind = table.get("kind")
        if kind is None:
            raise self.src.fail(f"[metric] needs 'kind' (one of {', '.join(_METRIC_KINDS)})",
                            "metric")
        if kind not in _METRIC_KINDS:
            hint = close_match(str(kind), _METRIC_KINDS)
            raise self.src.fail(f"unknown metric kind {kind!r}{hint} "
                                f"(one of {', '.join(_METRIC_KINDS)})", "kind", sec)
        has_matrix = "matrix" in table
        if kind in ("euclidean", "killing"):
            if has_matrix:
                raise self.src.fail(f"metric kind {kind!r} takes no 'matrix'", "matrix", sec)
            if kind == "euclidean":
                return EuclideanMetric(dim)
            try:
                return KillingMetric(alg)
            except ValueError as exc:
                raise self.src.fail(str(exc), "kind", sec) from None
        if not has_matrix:
            raise self.src.fail(f"metric kind {kind!r} needs 'matrix' ({dim}x{dim})", "kind", sec)
        rows = self.src.matrix_shape(table["matrix"], dim, "metric matrix", "matrix", sec)
        try:
            if kind == "constant":
                entries = [[self.src.exact(v, "metric entry", "matrix", sec) for v in row]
                           for row in rows]
                return ConstantMetric(entries)
            entries = [[self.src.expression(v, names, "matrix", sec) for v in row] for row in rows]
            return MetricField(entries, coords=poisson.coords)
        except ValueError as exc:
            if isinstance(exc, SystemFileError):
                raise
            note = " (indices in this message are zero-based)" if "g[" in str(exc) else ""
            raise self.src.fail(f"{exc}{note}", "matrix", sec) from None

    # -- whole system ------------------------------------------------------------
    def build(self) -> MetriplecticSystem:
        self.src.unknown(self.src.data, TOP_LEVEL_KEYS, "")
        name = self.name()
        description = self.src.data.get("description", "")
        if not isinstance(description, str):
            raise self.src.fail(f"'description' must be a string, got {describe_type(description)}",
                            "description")
        coord_names = self.coordinates()
        params = self.parameters(coord_names)
        alg = self.algebra(len(coord_names))
        if alg.dim != len(coord_names):
            label = f"algebra {alg.name!r}" if alg.name else "the algebra"
            raise self.src.fail(f"{len(coord_names)} coordinates given but {label} has dimension "
                            f"{alg.dim} (basis {', '.join(alg.basis)})", "coordinates")
        sign = self.src.data.get("sign", -1)
        if isinstance(sign, bool) or sign not in (-1, 1):
            raise self.src.fail(f"'sign' must be -1 or 1, got {sign!r}", "sign")
        poisson = LiePoisson(alg, sign=int(sign), coord_names=tuple(coord_names))
        coords = {str(z): z for z in poisson.coords}
        names: dict[str, sympy.Expr] = dict(coords)
        names.update(zip(params, parameter_symbols(list(params)), strict=True))

        exprs = self.src.table("expressions", _EXPRESSION_KEYS, required=True)
        assert exprs is not None
        if "hamiltonian" not in exprs:
            raise self.src.fail("[expressions] needs 'hamiltonian'", "expressions")
        h = self.src.expression(exprs["hamiltonian"], names, "hamiltonian", "expressions")
        s = (self.src.expression(exprs["entropy"], names, "entropy", "expressions")
             if "entropy" in exprs else None)
        scale: Any = 1
        if "dissipation_scale" in self.src.data:
            scale = self.src.expression(self.src.data["dissipation_scale"], names,
                                        "dissipation_scale", "")
        casimirs = None
        cas_table = self.src.table("casimirs", (), required=False)
        if cas_table is not None:
            if len(cas_table) > limits().max_casimirs:
                raise self.src.fail(f"{len(cas_table)} Casimirs (limit {limits().max_casimirs}, "
                                    "RPGEOM_MAX_CASIMIRS)", "casimirs")
            casimirs = {}
            for k, v in cas_table.items():
                try:  # Casimirs may be named like the built-in ones: L^2, Gamma.L
                    check_name(k, "Casimir", display=True)
                except ValueError as exc:
                    raise self.src.fail(str(exc), k, "casimirs") from None
                if k in RESERVED_INVARIANTS or k in names:
                    other = "the invariant" if k in RESERVED_INVARIANTS else "the name"
                    raise self.src.fail(f"Casimir name {k!r} clashes with {other} {k}", k,
                                        "casimirs")
                casimirs[k] = self.src.expression(v, names, k, "casimirs")
        metric = self.metric(alg, len(coord_names), coords, names, poisson)
        try:
            return MetriplecticSystem(name=name, poisson=poisson, metric=metric, hamiltonian=h,
                                      entropy=s, parameters=params, dissipation_scale=scale,
                                      casimirs=casimirs, description=description)
        except (ValueError, TypeError) as exc:
            raise self.src.error(f"invalid system: {exc}") from None


def load_system(path: str | Path) -> MetriplecticSystem:
    """Read a TOML system file (format: see the module docstring) into a system.

    Raises
    ------
    SystemFileError
        For an unreadable file, invalid TOML, or any invalid content; the message names
        the file, the line where it can be found, and the problem.
    """
    shown, text, data = read_toml(path)
    return _Reader(TomlSource(shown, text, data)).build()
