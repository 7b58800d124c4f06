"""Names that reach C: :func:`c_identifier` (system names) and :func:`check_suffixes`.

A system name becomes the prefix of every file and symbol of an export, and a suffix
names one exported function (``<name>_<suffix>``); both must be C identifiers that
neither shadow a C keyword or standard header nor collide with the symbols CasADi
emits beside each function (:data:`CASADI_API`).
"""

from __future__ import annotations

import re

__all__ = ["c_identifier", "check_suffixes", "CASADI_API", "CASADI_NAME"]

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
    ident = name.lower().replace("-", "_").replace(" ", "_")
    if not _C_IDENT.match(ident):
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
