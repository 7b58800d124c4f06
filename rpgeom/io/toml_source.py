"""A TOML document that remembers where its keys are: errors point to ``<file>:<line>``.

:class:`TomlSource` holds the parsed data and the raw lines of a file, finds the line of a
key (in a table, as a dotted key or in an inline table), and offers the checks every
reader of a rpgeom TOML file needs (tables, unknown keys, identifiers, exact numbers,
expression strings, square matrices), each raising :class:`SystemFileError`.
:func:`read_toml` reads and parses a file with the same error reporting.
"""

from __future__ import annotations

import difflib
import keyword
import math
import os
import re
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import Any, final

import sympy

from rpgeom.compile.identifiers import check_name
from rpgeom.core.limits import limits
from rpgeom.io.expressions import FUNCTIONS, ExpressionError, parse_expression

try:  # Python >= 3.11
    import tomllib as _toml
except ImportError:  # pragma: no cover - Python 3.10
    try:
        import tomli as _toml  # type: ignore[no-redef]
    except ImportError:
        _toml = None  # type: ignore[assignment]

__all__ = ["SystemFileError", "TomlSource", "read_toml", "describe_type", "close_match",
           "IDENTIFIER"]

#: A valid name: letters, digits and ``_``, not starting with a digit.
IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_HEADER = re.compile(r"\s*\[\[?\s*([A-Za-z0-9_\-\"' ]+(?:\.\s*[A-Za-z0-9_\-\"' ]+)*)\s*\]\]?"
                     r"\s*(?:#.*)?\Z")
_TOML_POS = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*\Z")
_TOML_END = re.compile(r"\s*\(at end of document\)\s*\Z")


class SystemFileError(ValueError):
    """A TOML system file was rejected.

    The message reads ``"<file>:<line>: <problem>"`` (``":<line>"`` left out when unknown).

    Attributes
    ----------
    path : str
    line : int or None
    problem : str
    """

    def __init__(self, path: str, problem: str, line: int | None = None):
        self.path, self.problem, self.line = str(path), problem, line
        where = self.path if line is None else f"{self.path}:{line}"
        super().__init__(f"{where}: {problem}")

    def __reduce__(self):  # picklable (e.g. across worker processes)
        return type(self), (self.path, self.problem, self.line)


def describe_type(value: Any) -> str:
    """``"an integer"``, ``"a table"``, ...: the TOML type of ``value`` for messages."""
    names = {bool: "a boolean", int: "an integer", float: "a float", str: "a string",
             list: "an array", dict: "a table"}
    return names.get(type(value), type(value).__name__)


def _header_name(text: str) -> str:
    return ".".join(part.strip().strip("\"'") for part in text.split("."))


def close_match(word: str, options: tuple[str, ...]) -> str:
    """`` (did you mean '...'?)`` for the closest option, or ``""``."""
    hits = difflib.get_close_matches(word, options, n=1)
    return f" (did you mean '{hits[0]}'?)" if hits else ""


@final
class TomlSource:
    """Parsed TOML data with its raw lines, for checks whose errors name the file and line."""

    def __init__(self, path: str, text: str, data: dict[str, Any]):
        self.path, self.data = path, data
        self.lines = text.splitlines()
        # (line number, section) for every line; section "" is the top level
        self.sections: list[str] = []
        section = ""
        for raw in self.lines:
            m = _HEADER.match(raw)
            if m:
                section = _header_name(m.group(1))
            self.sections.append(section)

    # -- errors and lines ----------------------------------------------------
    def error(self, problem: str, line: int | None = None) -> SystemFileError:
        return SystemFileError(self.path, problem, line)

    def line_of(self, key: str, section: str = "") -> int | None:
        """Line (1-based) of ``key = ...`` in ``section`` (or of a header ``[section.key]``)."""
        pattern = re.compile(rf"\s*(?:{re.escape(key)}|\"{re.escape(key)}\"|'{re.escape(key)}')"
                             r"\s*(?:=|\.)")
        full = f"{section}.{key}" if section else key
        for no, (raw, sec) in enumerate(zip(self.lines, self.sections, strict=True), 1):
            m = _HEADER.match(raw)
            if m and _header_name(m.group(1)) == full:
                return no
            if sec == section and not m and pattern.match(raw):
                return no
        # dotted keys (``expressions.hamiltonian = ...``) or inline tables
        loose = re.compile(rf"(?:^|[\s{{,.])(?:{re.escape(key)}|\"{re.escape(key)}\")\s*=")
        for no, raw in enumerate(self.lines, 1):
            if loose.search(raw):
                return no
        return None

    def fail(self, problem: str, key: str, section: str = "") -> SystemFileError:
        return self.error(problem, self.line_of(key, section))

    @staticmethod
    def label(key: str, section: str) -> str:
        return f"{section}.{key}" if section else key

    # -- generic checks ------------------------------------------------------
    def table(self, key: str, allowed: tuple[str, ...], required: bool) -> dict[str, Any] | None:
        value = self.data.get(key)
        if value is None:
            if required:
                raise self.error(f"missing required table [{key}]")
            return None
        if not isinstance(value, dict):
            raise self.fail(f"'{key}' must be a table ([{key}]), got {describe_type(value)}", key)
        if allowed:
            self.unknown(value, allowed, key)
        return value

    def unknown(self, table: Mapping[str, Any], allowed: tuple[str, ...], section: str) -> None:
        for k in table:
            if k not in allowed:
                where = f"in [{section}]" if section else "at the top level"
                what = f"table [{k}]" if isinstance(table[k], dict) else f"key '{k}'"
                hint = close_match(k, allowed)
                raise self.fail(f"unknown {what} {where}{hint} (allowed: {', '.join(allowed)})",
                                k, section)

    def identifier(self, name: Any, what: str, key: str, section: str) -> str:
        if not isinstance(name, str):
            raise self.fail(f"{what} must be a string, got {describe_type(name)}", key, section)
        shown = repr(name) if len(name) <= 40 else repr(name[:37] + "...")
        if not IDENTIFIER.match(name) or keyword.iskeyword(name):
            raise self.fail(f"{what} {shown} is not a valid name (ASCII letters, digits and _, "
                            "not starting with a digit, not a Python keyword)", key, section)
        try:
            check_name(name, what)
        except ValueError as exc:
            raise self.fail(str(exc), key, section) from None
        if name in FUNCTIONS:
            raise self.fail(f"{what} {name!r} clashes with the function {name}() of the "
                            "expression syntax", key, section)
        return name

    def exact(self, value: Any, what: str, key: str, section: str) -> sympy.Expr:
        """An exact number: a TOML integer or a string such as ``"1/2"``."""
        if isinstance(value, bool) or not isinstance(value, (int, str)):
            hint = "; write it as a string such as \"1/10\"" if isinstance(value, float) else ""
            raise self.fail(f"{what} must be exact (an integer or a string such as \"1/2\"), "
                            f"got {describe_type(value)} {value!r}{hint}", key, section)
        if isinstance(value, int):
            return sympy.Integer(value)
        line = self.line_of(key, section)
        try:
            result = parse_expression(value, {}, source=self.path, line=line)
        except ExpressionError as exc:
            raise self.error(f"{what}: {exc.reason} in {value!r}", line) from None
        if result.free_symbols or not result.is_number:
            raise self.error(f"{what}: {value!r} is not a number", line)
        return result

    def expression(self, text: Any, names: Mapping[str, sympy.Expr], key: str,
                   section: str) -> sympy.Expr:
        label = self.label(key, section)
        line = self.line_of(key, section)
        if isinstance(text, bool) or not isinstance(text, (str, int, float)):
            raise self.error(f"'{label}' must be an expression string, got {describe_type(text)}",
                             line)
        if not isinstance(text, str):
            if not math.isfinite(text):
                raise self.error(f"'{label}' = {text} is not a finite number", line)
            text = repr(text)
        try:
            return parse_expression(text, names, source=self.path, line=line)
        except ExpressionError as exc:
            raise self.error(f"'{label}': {exc.reason} in {text!r}", line) from None

    def matrix_shape(self, rows: Any, n: int, what: str, key: str, section: str) -> list[list[Any]]:
        if not isinstance(rows, list) or not all(isinstance(r, list) for r in rows):
            raise self.fail(f"{what} must be an array of arrays (rows)", key, section)
        if len(rows) != n or any(len(r) != n for r in rows):
            shape = f"{len(rows)} rows of lengths {[len(r) for r in rows]}"
            raise self.fail(f"{what} must be a square {n}x{n} matrix (the dimension), got {shape}",
                            key, section)
        return rows


def _read_regular(shown: str) -> bytes:
    """The bytes of a regular file of at most ``limits().max_file_bytes`` (never blocks on a
    FIFO or a device: the type is checked on the descriptor opened with ``O_NONBLOCK``)."""
    most = limits().max_file_bytes
    if not shown:
        raise SystemFileError("''", "empty path")
    try:
        fd = os.open(shown, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise SystemFileError(shown, "no such file") from None
    except IsADirectoryError:
        raise SystemFileError(shown, "is a directory, not a system file") from None
    except OSError as exc:
        raise SystemFileError(shown, f"cannot read: {exc.strerror or exc}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        if stat.S_ISDIR(st.st_mode):
            raise SystemFileError(shown, "is a directory, not a system file")
        raise SystemFileError(shown, "is not a regular file (a FIFO, device or socket); "
                                     "system files must be regular files")
    if st.st_size > most:
        os.close(fd)
        raise SystemFileError(shown, f"file of {st.st_size} bytes is too large (limit "
                                     f"{most}, RPGEOM_MAX_FILE_BYTES)")
    with os.fdopen(fd, "rb") as fh:
        try:
            raw = fh.read(most + 1)
        except OSError as exc:
            raise SystemFileError(shown, f"cannot read: {exc.strerror or exc}") from None
    if len(raw) > most:
        raise SystemFileError(shown, f"file is too large (limit {most} bytes)")
    return raw


def read_toml(path: str | Path) -> tuple[str, str, dict[str, Any]]:
    """``(shown path, text, data)`` of a UTF-8 TOML file; any problem is a SystemFileError."""
    shown = str(path)
    raw = _read_regular(shown)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise SystemFileError(shown, "not valid UTF-8 text", line) from None
    if _toml is None:  # pragma: no cover
        raise SystemFileError(shown, "reading TOML needs Python >= 3.11 or the 'tomli' package")
    try:
        data = _toml.loads(text)
    except RecursionError:
        raise SystemFileError(shown, "invalid TOML: arrays or tables nested too deeply") from None
    except _toml.TOMLDecodeError as exc:
        msg = str(exc)
        m = _TOML_POS.search(msg)
        if m:
            problem = f"invalid TOML: {msg[: m.start()]} (column {m.group(2)})"
            raise SystemFileError(shown, problem, int(m.group(1))) from None
        m = _TOML_END.search(msg)
        if m:
            line = max(1, len(text.splitlines()))
            raise SystemFileError(shown, f"invalid TOML: {msg[: m.start()]} (at the end of the "
                                         "file)", line) from None
        raise SystemFileError(shown, f"invalid TOML: {msg}") from None
    return shown, text, data
