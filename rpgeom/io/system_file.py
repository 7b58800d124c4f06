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
    A number or an expression string (in coordinates and parameters); positive at the
    parameter values (the convention :math:`s > 0`: the sign of the dissipation is the
    bracket's, judged by the admissibility verdict).
``allow_non_casimir_entropy`` (optional, true or false; default false)
    Build the system although the entropy is not a Casimir (it is then reported as not
    metriplectic); as ``MetriplecticSystem(allow_non_casimir_entropy=True)``.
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
``[bracket]`` (optional; default: the curvature of the metric)
    ``kind = "curvature"`` (the default, :math:`(F,K;G,N)` of the ``[metric]``), or
    ``kind = "kulkarni_nomizu"`` with ``sigma = [[...]]`` and ``mu = [[...]]``: symmetric
    ``n x n`` matrices of expression strings or numbers (in the coordinates and
    parameters), the 4-bracket
    :math:`T^{ijkl} = \sigma^{ik}\mu^{jl} - \sigma^{il}\mu^{jk} + \mu^{ik}\sigma^{jl}
    - \mu^{il}\sigma^{jk}` (:class:`~rpgeom.geometry.brackets.KulkarniNomizuBracket`,
    ``MetriplecticSystem(four_bracket=...)``); the metric then plays no part in the
    dissipation.
``[casimirs]`` (optional)
    ``NAME = "expression"``: the Casimirs to monitor (default: a basis of the polynomial
    Casimirs up to degree 2).  A name follows the one rule of the Python API,
    :func:`rpgeom.compile.identifiers.check_casimir_name`: a C identifier that may also
    use ``^`` and ``.`` (quote such keys: ``"Gamma.L" = "..."``), ASCII, at most 64
    characters, not a C keyword, not ``H`` or ``S`` and not ``z``, ``p``, ``x0``, ``xf``
    (the other input and output names of the CasADi functions returning the
    invariants).  It may equal a coordinate or parameter name (``T = "T"``).
``[domain]`` (optional)
    Named constraints, each an expression that must be :math:`> 0`:
    ``NAME = "expression"`` or ``NAME = { expression = "...", message = "..." }``
    (``message`` defaults to ``"<expression> > 0"``; a refusal shows
    ``"NAME: message"``).  A constraint in the coordinates (and parameters) is a state
    constraint (``state_constraints``): a start where it is not :math:`> 0` is refused
    (:class:`ValueError`; ``rpgeom`` exits 2) and a run that leaves the domain ends
    with status ``left_domain`` and the time.  A constraint in the parameters only is a
    parameter constraint (``parameter_constraints``), checked for the file's values and
    for every ``--set`` / ``with_parameters``.  At most 64 (``RPGEOM_MAX_CONSTRAINTS``).
``[families.NAME]`` (optional)
    State families for ``rpgeom map`` (:class:`rpgeom.dynamics.families.Family`):
    ``start`` (required), an array of one expression per coordinate in the family
    variables ``a`` and ``b`` and the ``options``; ``equilibrium`` (the same form; the
    linear stability is taken there, else at the relaxed end states); ``side`` (an
    expression in the coordinates, :math:`> 0` on the target side; default 1);
    ``deviation`` (in the coordinates: an end state is aligned where it is below the
    map's ``align_tol``; default 0); ``options`` (a table ``NAME = number`` of defaults);
    ``a_label``, ``b_label``, ``description``, ``target`` (default ``"on_target"``) and
    ``other`` (default ``"other"``), strings.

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

from rpgeom.compile.identifiers import c_identifier, check_casimir_name, check_name
from rpgeom.core.limits import limits
from rpgeom.dynamics.system import MetriplecticSystem, parameter_symbols
from rpgeom.geometry.poisson import LiePoisson
from rpgeom.io.domain_table import read_domain
from rpgeom.io.family_table import read_families
from rpgeom.io.geometry_tables import read_algebra, read_bracket, read_metric
from rpgeom.io.toml_source import (
    IDENTIFIER,
    SystemFileError,
    TomlSource,
    describe_type,
    read_toml,
)

__all__ = ["SystemFileError", "load_system", "TOP_LEVEL_KEYS"]

TOP_LEVEL_KEYS = ("name", "description", "algebra", "coordinates", "sign", "dissipation_scale",
                  "allow_non_casimir_entropy", "parameters", "expressions", "metric", "bracket",
                  "casimirs", "domain", "families")
_EXPRESSION_KEYS = ("hamiltonian", "entropy")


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

    def casimirs(self, names: dict[str, sympy.Expr]) -> dict[str, sympy.Expr] | None:
        table = self.src.table("casimirs", (), required=False)
        if table is None:
            return None
        most = limits().max_casimirs
        if len(table) > most:
            raise self.src.fail(f"{len(table)} Casimirs (limit {most}, RPGEOM_MAX_CASIMIRS)",
                                "casimirs")
        out = {}
        for k, v in table.items():
            try:  # the one rule of the Python API too (names like L^2, Gamma.L are fine)
                check_casimir_name(k)
            except ValueError as exc:
                raise self.src.fail(str(exc), k, "casimirs") from None
            out[k] = self.src.expression(v, names, k, "casimirs")
        return out

    def flag(self, key: str) -> bool:
        value = self.src.data.get(key, False)
        if not isinstance(value, bool):
            raise self.src.fail(f"'{key}' must be true or false, got {describe_type(value)} "
                                f"{value!r}", key)
        return value

    def poisson(self, coord_names: list[str]) -> LiePoisson:
        alg = read_algebra(self.src, len(coord_names))
        if alg.dim != len(coord_names):
            label = f"algebra {alg.name!r}" if alg.name else "the algebra"
            raise self.src.fail(f"{len(coord_names)} coordinates given but {label} has dimension "
                                f"{alg.dim} (basis {', '.join(alg.basis)})", "coordinates")
        sign = self.src.data.get("sign", -1)
        if isinstance(sign, bool) or sign not in (-1, 1):
            raise self.src.fail(f"'sign' must be -1 or 1, got {sign!r}", "sign")
        return LiePoisson(alg, sign=int(sign), coord_names=tuple(coord_names))

    def functions(self, names: dict[str, sympy.Expr]) -> tuple[Any, Any, Any]:
        """``(hamiltonian, entropy or None, dissipation scale)``."""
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
        return h, s, scale

    # -- whole system ------------------------------------------------------------
    def build(self) -> MetriplecticSystem:
        self.src.unknown(self.src.data, TOP_LEVEL_KEYS, "")
        name = self.name()
        description = self.src.data.get("description", "")
        if not isinstance(description, str):
            raise self.src.fail(f"'description' must be a string, got "
                                f"{describe_type(description)}", "description")
        coord_names = self.coordinates()
        params = self.parameters(coord_names)
        poisson = self.poisson(coord_names)
        names: dict[str, sympy.Expr] = {str(z): z for z in poisson.coords}
        names.update(zip(params, parameter_symbols(list(params)), strict=True))
        h, s, scale = self.functions(names)
        casimirs = self.casimirs(names)
        state_domain, parameter_domain = read_domain(self.src, names, poisson.coords)
        metric = read_metric(self.src, poisson.algebra, poisson.dim, names, poisson)
        four = read_bracket(self.src, names, poisson)
        families = read_families(self.src, poisson.coords)
        allow = self.flag("allow_non_casimir_entropy")
        try:
            return MetriplecticSystem(
                name=name, poisson=poisson, metric=metric, hamiltonian=h, entropy=s,
                parameters=params, dissipation_scale=scale, casimirs=casimirs,
                description=description, state_constraints=state_domain,
                parameter_constraints=parameter_domain, families=families,
                allow_non_casimir_entropy=allow, four_bracket=four)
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
