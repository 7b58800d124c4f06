"""Regenerate the heavy top's figures in docs/embedded.rst from a fresh export and run.

Run from the repository root (needs the cross toolchain and QEMU)::

    PYTHONPATH=.:systems python tests/firmware/update_docs_figures.py

It exports ``heavy_top`` for cortex-m4f, builds and runs ``examples/cortex_m4`` under
``-icount shift=0``, and writes the manifest's figures and the QEMU instruction counts
between the markers of :mod:`rpgeom.compile.figures`. ``test_firmware.py`` checks that the
page matches what this script would write.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from firmware_build import BOARD, ROOT, costs, export, run  # noqa: E402

from rpgeom.compile.figures import figures_table, replace_block  # noqa: E402

DOC = ROOT / "docs" / "embedded.rst"


def generated_table(root: Path) -> str:
    """The table for a fresh heavy-top export built and run under ``root``."""
    manifest = export(root / "gen", "heavy_top")
    make = subprocess.run(["make", "-C", str(BOARD), f"GEN={root / 'gen'}",
                           f"BUILD={root / 'build'}"], capture_output=True, text=True)
    if make.returncode != 0:
        raise RuntimeError(make.stdout + make.stderr)
    out = run(root / "build" / "firmware.elf")
    return figures_table(manifest, {k: v[0] for k, v in costs(out).items()})


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        DOC.write_text(replace_block(DOC.read_text(), generated_table(Path(tmp))))
    print(f"wrote {DOC}")
