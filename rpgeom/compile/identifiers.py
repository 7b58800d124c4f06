"""Names that reach C: :func:`c_identifier` (system names), :func:`check_suffixes`,
:func:`check_name` and :func:`check_system_names` (every name of a system, checked where it
enters: the system file and the Python API).

A system name becomes the prefix of every file and symbol of an export, and a suffix
names one exported function (``<name>_<suffix>``); both must be C identifiers that
neither shadow a C keyword or standard header nor collide with the symbols CasADi
emits beside each function (:data:`CASADI_API`).
"""

from __future__ import annotations

import re

from rpgeom.core.limits import limits

__all__ = ["c_identifier", "check_suffixes", "check_name", "check_casimir_name",
           "check_system_names", "CASADI_API", "CASADI_NAME", "RESERVED_INVARIANTS",
           "INVARIANT_IO_NAMES"]

_C_KEYWORDS = frozenset(
    """auto break case char const continue default do double else enum extern float for
    goto if inline int long register restrict return short signed sizeof static struct
    switch typedef union unsigned void volatile while _Bool _Complex _Imaginary _Alignas
    _Alignof _Atomic _Generic _Noreturn _Static_assert _Thread_local""".split()
)
# A header called e.g. math.h in a directory passed with -I would shadow <math.h>.
_STD_HEADERS = frozenset(
    """assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp
    signal stdalign stdarg stdatomic stdbool stddef stdint stdio stdlib stdnoreturn
    string tgmath threads time uchar wchar wctype""".split()
)
# Per-function symbols CasADi emits next to <name>_<suffix>; a suffix must not
# produce one of another function's symbols.
CASADI_API = (
    "work", "work_bytes", "n_in", "n_out", "checkout", "release", "incref", "decref",
    "default_in", "name_in", "name_out", "sparsity_in", "sparsity_out", "alloc_mem",
    "init_mem", "free_mem", "SZ_ARG", "SZ_RES", "SZ_IW", "SZ_W",
)
_RESERVED_SUFFIXES = frozenset({"max", "casadi_version", "casadi_int_size", "casadi_real_size"})
_C_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# CasADi's own rule for Function names: a letter, then letters, digits and
# single underscores, no trailing underscore.
CASADI_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9]*(?:_[A-Za-z0-9]+)*$")


def c_identifier(name: str) -> str:
    """Turn a system name into the C identifier used for files and symbols.

    The name is lower-cased and ``'-'`` and spaces become ``'_'``.

    Parameters
    ----------
    name : str
        System name, e.g. ``"Heavy-Top"``.

    Returns
    -------
    str
        e.g. ``"heavy_top"``.

    Raises
    ------
    ValueError
        If the result is not a C identifier (``^[A-Za-z_][A-Za-z0-9_]*$``), is a
        C keyword or standard header name, or breaks CasADi's function-name
        rule (start with a letter, no double or trailing underscore).
    """
    if not isinstance(name, str):
        raise TypeError(f"system name must be a str, got {type(name).__name__}")
    if not name.isascii():
        raise ValueError(f"system name {name[:40]!r} is not ASCII, so not a valid C identifier "
                         "(it names generated C files and symbols)")
    ident = name.lower().replace("-", "_").replace(" ", "_")
    if not _C_IDENT.fullmatch(ident):
        raise ValueError(f"system name {name!r} -> {ident!r} is not a valid C identifier")
    if ident in _C_KEYWORDS:
        raise ValueError(f"system name {name!r} -> {ident!r} is a C keyword")
    if ident in _STD_HEADERS:
        raise ValueError(f"system name {name!r} -> {ident!r} would shadow the C header <{ident}.h>")
    if not CASADI_NAME.match(ident):
        raise ValueError(
            f"system name {name!r} -> {ident!r} is not accepted by CasADi: it must start with a "
            "letter and contain no double or trailing underscores"
        )
    return ident


def check_suffixes(suffixes: list[str]) -> None:
    """Refuse function suffixes that are not CasADi names, are reserved, differ only by
    case, or would produce another function's CasADi symbol (``<t>_work``, ...)."""
    upper: dict[str, str] = {}
    for s in suffixes:
        if not isinstance(s, str) or not CASADI_NAME.match(s) or s in _RESERVED_SUFFIXES:
            raise ValueError(
                f"function suffix {s!r} is invalid: use letters, digits and single underscores, "
                f"starting with a letter, not one of {sorted(_RESERVED_SUFFIXES)}"
            )
        if s.upper() in upper:
            raise ValueError(
                f"function suffixes {upper[s.upper()]!r} and {s!r} differ only by case"
            )
        upper[s.upper()] = s
    for s in suffixes:
        for t in suffixes:
            for api in CASADI_API:
                if s == f"{t}_{api}":
                    raise ValueError(
                        f"function suffix {s!r} clashes with CasADi's {t}_{api} symbol"
                    )


#: Output names CasADi gives the invariants function besides the Casimirs.
RESERVED_INVARIANTS = ("H", "S")
#: The other input and output names of the CasADi functions whose outputs are named after
#: the invariants (``invariants(z, p)``; the compiled integrators ``(x0, p) -> (xf, ...)``):
#: CasADi refuses a function with two inputs or outputs of one name.
INVARIANT_IO_NAMES = ("z", "p", "x0", "xf")
# Casimir names of the Python API may also use ``^`` and ``.`` (``Gamma^2``, ``Gamma.L``):
# neither can end a C comment or a C string literal.
_DISPLAY_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_^.]*$")


def check_name(name: object, what: str, *, display: bool = False) -> str:
    """Refuse a name that may not reach generated C; returns it unchanged.

    Parameters
    ----------
    name : object
        The name to check.
    what : str
        What it names, for the message (``"Casimir"``, ``"parameter"``, ...).
    display : bool, optional
        Also allow ``^`` and ``.`` after the first character (Casimir names of the
        Python API such as ``"Gamma^2"``).

    Raises
    ------
    ValueError
        If the name is not a string, is empty, longer than ``limits().max_name_length``,
        not ASCII (no Unicode folding is done: ``"Ｌ1"`` is not ``"L1"``), not a C
        identifier (``[A-Za-z_][A-Za-z0-9_]*``), or a C keyword.
    """
    if not isinstance(name, str):
        raise ValueError(f"{what} name must be a string, got {type(name).__name__}")
    shown = repr(name) if len(name) <= 40 else repr(name[:37] + "...")
    if not name:
        raise ValueError(f"{what} name is empty")
    most = limits().max_name_length
    if len(name) > most:
        raise ValueError(f"{what} name {shown} has {len(name)} characters (limit "
                         f"{most}, RPGEOM_MAX_NAME_LENGTH)")
    if not name.isascii():
        raise ValueError(f"{what} name {shown} is not ASCII (names reach generated C; "
                         "look-alike characters are not folded)")
    pattern = _DISPLAY_NAME if display else _C_IDENT
    if not pattern.fullmatch(name):
        extra = ", ^ and ." if display else ""
        raise ValueError(f"{what} name {shown} is not a C identifier (letters, digits and "
                         f"_{extra}, not starting with a digit)")
    if name in _C_KEYWORDS:
        raise ValueError(f"{what} name {shown} is a C keyword")
    return name


def check_casimir_name(name: object) -> str:
    """The one rule for Casimir names (Python API and system files); returns the name.

    A Casimir name is a display name (:func:`check_name` with ``display=True``: a C
    identifier that may also use ``^`` and ``.``, ASCII, at most ``max_name_length``
    characters (:mod:`rpgeom.core.limits`), not a C keyword), not ``H`` or ``S``
    (:data:`RESERVED_INVARIANTS`) and not
    ``z``, ``p``, ``x0``, ``xf`` (:data:`INVARIANT_IO_NAMES`). It may equal a state or
    parameter name (``T = "T"`` for a central coordinate ``T``): the invariants are outputs,
    the states and parameters inputs, of the functions that carry them.

    Raises
    ------
    ValueError
        Naming the Casimir and the rule it breaks.
    """
    checked = check_name(name, "Casimir", display=True)
    if checked in RESERVED_INVARIANTS:
        raise ValueError(f"Casimir name {checked!r} is reserved (the invariants H and S)")
    if checked in INVARIANT_IO_NAMES:
        raise ValueError(f"Casimir name {checked!r} is reserved (an input or output name of "
                         "the CasADi functions that return the invariants: "
                         f"{', '.join(INVARIANT_IO_NAMES)})")
    return checked


def check_system_names(system_name: str, states: list[str], parameters: list[str],
                       casimirs: list[str], blocks: list[str], controls: list[str]) -> None:
    """Every name of a system that reaches C, checked with :func:`check_name`, plus clashes.

    Casimir names follow :func:`check_casimir_name`, and no two names of one kind may be
    equal.

    Raises
    ------
    ValueError
        Naming the first offending name and what it names.
    """
    most = limits().max_name_length
    if len(system_name) > most:
        raise ValueError(f"system name {system_name[:37] + '...'!r} has {len(system_name)} "
                         f"characters (limit {most}, RPGEOM_MAX_NAME_LENGTH)")
    c_identifier(system_name)
    kinds = (("state", states, False), ("parameter", parameters, False),
             ("Casimir", casimirs, True), ("state block", blocks, False),
             ("control", controls, False))
    for what, names, display in kinds:
        seen: set[str] = set()
        for n in names:
            check_name(n, what, display=display)
            if n in seen:
                raise ValueError(f"{what} name {n!r} is given twice")
            seen.add(n)
    for n in casimirs:
        check_casimir_name(n)
