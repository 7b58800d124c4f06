"""The figures of an export as a reStructuredText table, generated from its manifest.

``docs/embedded.rst`` quotes the heavy top's figures between two marker comments; they
are written by :func:`replace_block` from :func:`figures_table` (by
``tests/firmware/update_docs_figures.py``) and checked against a fresh export by the
firmware tests, so they are never typed by hand and never go stale.
"""

from __future__ import annotations

from collections.abc import Mapping

__all__ = ["figures_table", "replace_block", "BEGIN", "END"]

BEGIN = ".. begin generated figures (tests/firmware/update_docs_figures.py)"
END = ".. end generated figures"


def figures_table(manifest: Mapping, instructions: Mapping[str, int] | None = None) -> str:
    """One row per exported function: code, data and stack of its named entry point.

    Parameters
    ----------
    manifest : Mapping
        A parsed ``manifest.json`` with ``target.measured`` figures.
    instructions : Mapping[str, int], optional
        QEMU instruction counts per call, by function suffix (the firmware's ``cost``
        lines); a column is added when given.
    """
    measured = manifest["target"]["measured"]
    if "skipped" in measured:
        raise ValueError(f"the manifest has no measured figures: {measured['skipped']}")
    head = ["function", "code [B]", "data [B]", "stack [B]", "library functions"]
    if instructions is not None:
        head.append("QEMU instructions per call")
    rows = []
    for name, f in manifest["functions"].items():
        m = measured["functions"][f"{name}_eval"]
        lib = [s for s in m["library_symbols"] if not s.startswith("_")]
        row = [f"``{name}_eval``", f"{m['code_bytes']:,}", f"{m['data_bytes']:,}",
               f"{m['stack_bytes']:,}", ", ".join(lib) or "none"]
        if instructions is not None:
            row.append(f"{instructions[f['suffix']]:,}")
        rows.append(row)
    lines = [".. list-table::", "   :header-rows: 1", ""]
    for row in [head, *rows]:
        lines += [f"   * - {row[0]}", *(f"     - {cell}" for cell in row[1:])]
    compiler = measured["compiler"]
    lines += ["", f"Measured by ``rpgeom codegen {manifest['system']} --target "
              f"{manifest['target']['name']}`` with {compiler}."]
    return "\n".join(lines) + "\n"


def replace_block(text: str, table: str) -> str:
    """``text`` with the lines between :data:`BEGIN` and :data:`END` replaced by ``table``."""
    try:
        start = text.index(BEGIN) + len(BEGIN)
        end = text.index(END, start)
    except ValueError:
        raise ValueError(f"no '{BEGIN}' ... '{END}' block in the text") from None
    return text[:start] + "\n\n" + table + "\n" + text[end:]
