r"""What an exported function costs on its target, measured on the linked image.

For every exported function the export is compiled with the target's flags and then
*linked* on its own (entry point the function, ``--gc-sections``, the target's C library
and libm): what survives the link is exactly the code and data a controller that calls
only this function carries, including GCC's clones of the static bodies
(``casadi_f3.constprop.0``, ``.isra``, ``.part``) and every library function the body
pulls in (``sinf``, ``__ieee754_logf``, newlib's ``errno`` storage...). Reading the
object's symbol table instead misses both.

Stack: the worst case over the call graph of the linked image. The frames of the export's
own functions are GCC's (``-fstack-usage``); the frames of library functions, compiled
without it, are read from their prologues (``push``/``vpush``/``sub sp``), and the edges
are the image's direct calls and tail calls (a tail call is counted as a nested call,
which can only overestimate). An indirect call makes the figure undetermined (None).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rpgeom.compile.toolchain import CompilationError

__all__ = ["measure_image", "worst_case_stack", "binutil", "first_error"]


def binutil(compiler: str, tool: str) -> str | None:
    """``arm-none-eabi-gcc`` -> ``arm-none-eabi-nm``; ``gcc`` -> ``nm``."""
    prefix = compiler[: -len("gcc")] if compiler.endswith("gcc") else ""
    return shutil.which(prefix + tool)


def first_error(stderr: str) -> str:
    """The compiler's first ``error:`` line (or its first line): a one-line reason."""
    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    errors = [ln for ln in lines if "error" in ln]
    return (errors or lines or ["no diagnostic"])[0]


def worst_case_stack(root: str, frames: Mapping[str, int],
                     calls: Mapping[str, set[str]]) -> int | None:
    """Largest sum of frame sizes along a call chain from ``root``; None if recursive."""
    best: dict[str, int] = {}
    active: set[str] = set()

    def visit(f: str) -> int | None:
        if f in best:
            return best[f]
        if f in active:
            return None
        active.add(f)
        deepest = 0
        for g in calls.get(f, ()):
            d = visit(g)
            if d is None:
                return None
            deepest = max(deepest, d)
        active.discard(f)
        best[f] = frames.get(f, 0) + deepest
        return best[f]

    return visit(root)


def _su_frames(build: Path) -> dict[str, int]:
    """GCC's own frame sizes (``-fstack-usage``) of the export's functions and clones."""
    frames = {}
    for su in build.glob("*.su"):
        for line in su.read_text().splitlines():
            where, nbytes, _kind = line.split("\t")
            frames[where.rsplit(":", 1)[-1]] = int(nbytes)
    return frames


_FUNCTION = re.compile(r"^[0-9a-f]+ <([^>]+)>:$")
_CALL = re.compile(r"\t(?:bl|blx|b\.w|b)\s+[0-9a-f]+ <([^>+]+)>")
_INDIRECT = re.compile(r"\tblx\s+r\d+")
_PUSH = re.compile(r"\t(?:push(?:\.w)?|stmdb(?:\.w)?\s+sp!,)\s*\{([^}]*)\}")
_VPUSH = re.compile(r"\t(?:vpush|vstmdb\s+sp!,)\s*\{([^}]*)\}")
_SUB_SP = re.compile(r"\tsub(?:\.w|w)?\s+sp,\s*(?:sp,\s*)?#(\d+)")


def _register_count(regs: str) -> int:
    n = 0
    for part in regs.split(","):
        part = part.strip()
        m = re.fullmatch(r"[a-z]+(\d+)-[a-z]+(\d+)", part)
        n += int(m.group(2)) - int(m.group(1)) + 1 if m else 1
    return n


def _disassembly(objdump: str, elf: Path) -> tuple[dict[str, int], dict[str, set[str]], set[str]]:
    """Prologue frame sizes, direct call edges and the functions with indirect calls."""
    text = subprocess.run([objdump, "-d", str(elf)], capture_output=True, text=True,
                          check=True).stdout
    frames: dict[str, int] = {}
    calls: dict[str, set[str]] = {}
    indirect: set[str] = set()
    current = None
    for line in text.splitlines():
        m = _FUNCTION.match(line)
        if m:
            current = m.group(1)
            frames[current], calls[current] = 0, set()
            continue
        if current is None:
            continue
        if (c := _CALL.search(line)) and c.group(1) != current:
            calls[current].add(c.group(1))
        if _INDIRECT.search(line):
            indirect.add(current)
        if p := _PUSH.search(line):
            frames[current] += 4 * _register_count(p.group(1))
        elif v := _VPUSH.search(line):
            width = 8 if v.group(1).strip().startswith("d") else 4
            frames[current] += width * _register_count(v.group(1))
        elif s := _SUB_SP.search(line):
            frames[current] += int(s.group(1))
    return frames, calls, indirect


def _sections(size_tool: str, elf: Path) -> dict[str, int]:
    out = subprocess.run([size_tool, "-A", str(elf)], capture_output=True, text=True,
                         check=True).stdout
    return {p[0]: int(p[1]) for p in (ln.split() for ln in out.splitlines()[2:]) if len(p) == 3}


def _symbols(nm: str, path: Path) -> dict[str, int]:
    out = subprocess.run([nm, "-S", "--defined-only", str(path)], capture_output=True,
                         text=True, check=True).stdout
    return {p[3]: int(p[1], 16) for p in (ln.split() for ln in out.splitlines()) if len(p) == 4}


def _link_one(cc: str, flags: Sequence[str], ldflags: Sequence[str], obj: Path, name: str,
              elf: Path) -> None:
    cmd = [cc, *flags, *ldflags, "-nostartfiles", f"-Wl,-e,{name}", str(obj), "-lm",
           "-o", str(elf)]
    run = subprocess.run(cmd, capture_output=True, text=True)
    if run.returncode != 0:
        raise CompilationError(f"linking {name} alone failed: {first_error(run.stderr)}")


def measure_image(cc: str, flags: Sequence[str], ldflags: Sequence[str], build: Path,
                  obj: Path, function_names: Sequence[str]) -> dict[str, Any]:
    """Per function: code, data and worst-case stack of the image linked for it alone.

    ``build`` holds the ``.su`` files of the compilation of ``obj``. Returns
    ``{"functions": {name: {"code_bytes", "data_bytes", "stack_bytes", "library_symbols": [...]}},
    "library": {symbol: bytes}, "recursive": [...], "indirect_calls": [...]}``; ``library_symbols``
    lists the library symbols the function's image holds, ``library`` their sizes.
    """
    tools = {t: binutil(cc, t) for t in ("nm", "objdump", "size")}
    missing = [t for t, path in tools.items() if path is None]
    if missing:
        raise CompilationError(f"{', '.join(missing)} for {cc} not on PATH")
    nm, objdump, size_tool = (str(tools[t]) for t in ("nm", "objdump", "size"))
    own = set(_symbols(nm, obj))
    su = _su_frames(build)
    funcs: dict[str, Any] = {}
    library: dict[str, int] = {}
    recursive, indirect_calls = [], []
    for name in function_names:
        elf = build / f"{name}.elf"
        _link_one(cc, flags, ldflags, obj, name, elf)
        sections = _sections(size_tool, elf)
        frames, calls, indirect = _disassembly(objdump, elf)
        frames.update({f: n for f, n in su.items() if f in frames})
        symbols = _symbols(nm, elf)
        libm = sorted(s for s in symbols if s not in own and s in frames)
        library.update({s: symbols[s] for s in libm})
        stack = worst_case_stack(name, frames, calls)
        if stack is None:
            recursive.append(name)
        if indirect:
            indirect_calls.append(name)
            stack = None
        funcs[name] = {
            "code_bytes": sections.get(".text", 0) + sections.get(".rodata", 0),
            "data_bytes": sum(sections.get(s, 0) for s in (".data", ".bss")),
            "stack_bytes": stack,
            "library_symbols": libm,
        }
    return {"functions": funcs, "library": dict(sorted(library.items())),
            "recursive": recursive, "indirect_calls": indirect_calls}
