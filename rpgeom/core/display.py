r"""Rich representations for notebooks: LaTeX and small HTML tables from plain data.

Jupyter shows an object through its ``_repr_latex_`` (rendered by MathJax) or
``_repr_html_``; rpgeom's classes implement those methods by calling the builders here,
so every object is displayed the same way: indices **1-based**, as in the papers and the
command line (``R^{1212}``), while the Python API stays 0-based.

Long listings are cut at :data:`MAX_ROWS` entries with a line saying how many were left
out, so a curvature of so(10) does not flood the notebook.
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import sympy

__all__ = ["MAX_ROWS", "latex", "text", "index_string", "latex_components", "latex_equations",
           "latex_matrix", "html_table"]

#: The most entries a representation lists before it says how many it left out.
MAX_ROWS = 40


def latex(value: Any) -> str:
    """LaTeX of a number or sympy expression (plain ``str`` for anything else)."""
    try:
        return str(sympy.latex(sympy.sympify(value)))
    except (sympy.SympifyError, TypeError, ValueError):
        return str(value)


def text(s: str) -> str:
    r"""``\text{...}`` with LaTeX's special characters escaped."""
    for ch in "\\{}$&#^_%~":
        s = s.replace(ch, "\\" + ch if ch not in "^~\\" else "")
    return r"\text{" + s + "}"


def index_string(index: Sequence[int]) -> str:
    """``(0, 1, 0, 1)`` -> ``"1212"``; commas where an index exceeds 9 (``1,10``)."""
    parts = [str(i + 1) for i in index]
    return ",".join(parts) if any(len(p) > 1 for p in parts) else "".join(parts)


def _cut(rows: list[str], total: int) -> list[str]:
    if total > len(rows):
        rows.append(text(f"... and {total - len(rows)} more"))
    return rows


def latex_components(symbol: str, components: Mapping[Any, Any], *,
                     upper: int, title: str = "") -> str:
    r"""An ``align*`` block listing ``symbol^{upper indices}_{lower} = value``.

    Parameters
    ----------
    symbol : str
        E.g. ``R`` or ``\Gamma``.
    components : mapping index tuple (0-based) -> value
        Only the entries given are listed (pass the nonzero ones).
    upper : int
        How many of the indices are written as superscripts (the rest subscripts).
    """
    items = sorted(components.items())
    rows = []
    for idx, value in items[:MAX_ROWS]:
        up, down = index_string(idx[:upper]), index_string(idx[upper:])
        sub = f"_{{{down}}}" if down else ""
        rows.append(rf"{symbol}^{{{up}}}{sub} &= {latex(value)}")
    rows = _cut(rows, len(items))
    head = text(title) + r"\\" if title else ""
    if not rows:
        rows = [text("all components of ") + symbol + text(" vanish")]
    return "$$\\begin{aligned}" + head + "\\\\\n".join(rows) + "\\end{aligned}$$"


def latex_equations(lhs: Iterable[str], rhs: Iterable[Any]) -> str:
    """An aligned system ``lhs_i = rhs_i`` (e.g. the equations of motion)."""
    rows = [rf"{a} &= {latex(b)}" for a, b in zip(lhs, rhs, strict=True)]
    return "$$\\begin{aligned}" + "\\\\\n".join(rows) + "\\end{aligned}$$"


def latex_matrix(matrix: Any, name: str = "") -> str:
    """``name = (matrix)`` as a LaTeX bmatrix."""
    body = latex(sympy.Matrix(matrix))
    return f"$${name} = {body}$$" if name else f"$${body}$$"


def html_table(caption: str, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A small HTML table (escaped), at most :data:`MAX_ROWS` rows."""
    rows = list(rows)
    cells = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>"
                    for r in rows[:MAX_ROWS])
    more = (f"<tr><td colspan='{len(header)}'>… and {len(rows) - MAX_ROWS} more</td></tr>"
            if len(rows) > MAX_ROWS else "")
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    return (f"<table><caption>{html.escape(caption)}</caption><tr>{head}</tr>"
            f"{cells}{more}</table>")
