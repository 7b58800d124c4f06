"""Building and running firmware for the emulated MPS2 AN386 board (shared by the tests).

``export`` runs ``rpgeom codegen`` for the Cortex-M4F target, ``harness_cases`` writes the
``cases.h`` of the generic harness (``harness.c``), ``build`` compiles and links with the
target's own flags and the example's board support and linker script, ``run`` runs QEMU
with ``-icount shift=0`` (one virtual nanosecond per instruction: SysTick then counts
instructions, deterministically) and ``costs`` reads the firmware's ``cost`` lines.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import struct
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from rpgeom.compile.target import TARGETS

ROOT = Path(__file__).resolve().parent.parent.parent
EXAMPLES = ROOT / "examples"
BOARD = EXAMPLES / "cortex_m4"
HERE = Path(__file__).resolve().parent
TARGET = TARGETS["cortex-m4f"]
TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-nm", "qemu-system-arm", "make")
MISSING = [t for t in TOOLS if shutil.which(t) is None]
QEMU = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-icount", "shift=0,sleep=off",
        "-semihosting-config", "enable=on,target=native"]


def rpgeom_cli(*args: str) -> subprocess.CompletedProcess:
    # this interpreter, with this tree on its path: a console script on PATH may belong to
    # another checkout
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), str(ROOT / "systems"), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-m", "rpgeom", *args], capture_output=True,
                          text=True, timeout=300, env=env)


def export(out: Path, *source: str) -> dict:
    r = rpgeom_cli("codegen", *source, "--target", "cortex-m4f", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return json.loads((out / "manifest.json").read_text())


def _hex_float(x: float) -> str:
    return float(np.float32(x)).hex() + "f"


def harness_cases(manifest: Mapping, cases: Sequence[tuple[str, str, Sequence[float]]],
                  path: Path) -> None:
    """``cases.h``: ``(label, C function, flat inputs)`` for each call of the harness."""
    cname, up = manifest["c_name"], manifest["c_name"].upper()
    funs = manifest["functions"]
    flat: list[float] = []
    rows = []
    for label, fname, inputs in cases:
        f = funs[fname]
        nnz_in = [int(np.prod(io["shape"])) for io in f["inputs"]]
        nnz_out = [int(np.prod(io["shape"])) for io in f["outputs"]]
        assert sum(nnz_in) == len(inputs), (label, nnz_in, len(inputs))
        rows.append(f'    {{"{label}", {fname}, {len(nnz_in)}, {len(nnz_out)}, '
                    f'{{{", ".join(map(str, nnz_in))}}}, {{{", ".join(map(str, nnz_out))}}}, '
                    f"{len(flat)}}},")
        flat += list(inputs)
    max_out = max(sum(int(np.prod(io["shape"])) for io in f["outputs"]) for f in funs.values())
    path.write_text("\n".join([
        f'#include "{cname}.h"',
        "struct fn_case {", "    const char *name;",
        "    int (*fn)(const float *const *, float *const *, int *, float *, int);",
        "    int n_in, n_out;", "    int nnz_in[8], nnz_out[8];", "    int in_at;", "};",
        f"#define N_CASES {len(rows)}", f"#define MAX_OUT {max_out}",
        *(f"#define MAX_{k} {up}_MAX_SZ_{k}" for k in ("ARG", "RES", "IW", "W")),
        f"static const float INPUTS[{len(flat)}] = {{{', '.join(map(_hex_float, flat))}}};",
        "static const struct fn_case CASES[N_CASES] = {", *rows, "};", ""]))


def build(gen: Path, build_dir: Path, sources: Sequence[Path]) -> Path:
    """Compile ``sources``, the board support and the export; link ``firmware.elf``."""
    build_dir.mkdir(parents=True, exist_ok=True)
    (c_file,) = gen.glob("*.c")
    objs = []
    for src in [*sources, BOARD / "board.c", c_file]:
        obj = build_dir / (src.stem + ".o")
        cmd = [TARGET.compiler, *TARGET.cflags, "-fstack-usage", f"-I{gen}", f"-I{BOARD}",
               f"-I{build_dir}", "-c", str(src), "-o", str(obj)]
        r = subprocess.run(cmd, capture_output=True, text=True, cwd=build_dir)
        assert r.returncode == 0, f"{' '.join(cmd)}\n{r.stderr}"
        objs.append(str(obj))
    elf = build_dir / "firmware.elf"
    cpu = [f for f in TARGET.cflags if f.startswith(("-mcpu", "-mthumb", "-mfloat", "-mfpu"))]
    cmd = [TARGET.compiler, *cpu, *TARGET.ldflags, "-nostartfiles", "-T",
           str(BOARD / "mps2_an386.ld"), *objs, "-lm", "-o", str(elf)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, f"{' '.join(cmd)}\n{r.stderr}"
    return elf


def run(elf: Path, timeout: float = 120) -> str:
    r = subprocess.run([*QEMU, "-kernel", str(elf)], capture_output=True, text=True,
                       timeout=timeout)
    # semihosting output (target=native) goes to QEMU's stderr when that is not a terminal
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    assert "status ok" in out, out[-3000:]
    return out


def costs(out: str) -> dict[str, tuple[int, int]]:
    """``{name: (QEMU instructions per call, painted stack bytes)}``."""
    return {m.group(1): (int(m.group(2)), int(m.group(3))) for m in re.finditer(
        r"^cost (\S+) instructions (\d+) stack (\d+)$", out, re.M)}


def floats(hexes: str) -> np.ndarray:
    return np.array([struct.unpack("<f", struct.pack("<I", int(h, 16)))[0]
                     for h in hexes.split()], dtype=float)


def outputs(out: str) -> dict[str, np.ndarray]:
    return {m.group(1): floats(m.group(2))
            for m in re.finditer(r"^out (\S+)((?: 0x[0-9a-f]+)*)$", out, re.M)}


def symbols(path: Path) -> dict[str, int]:
    nm = subprocess.run(["arm-none-eabi-nm", "-S", "--defined-only", str(path)],
                        capture_output=True, text=True, check=True).stdout
    return {p[3]: int(p[1], 16) for p in (ln.split() for ln in nm.splitlines()) if len(p) == 4}
