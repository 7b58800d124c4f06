r"""Export targets and parameter baking: what the C export adapts to a given machine.

A :class:`Target` fixes the floating-point type of the generated code, the integer type
of CasADi's index arrays, whether parameters are baked in, and the compiler command and
flags the export is promised to build cleanly with (the test suite builds every
registered system's export for every target with exactly these flags).

Baking (:func:`bake_parameters`) substitutes the parameter input ``p`` of every
function by its numeric value: the function loses that input, CasADi folds every
operation between constants (so :math:`1/I_1`, :math:`\lambda\xi`, ... become single
constants), and :func:`fold_constant_divisions` then turns each remaining division by a
constant, :math:`x / c`, into a multiplication by the precomputed reciprocal
:math:`x \cdot (1/c)` (on a Cortex-M4 a ``vdiv.f32`` takes 14 cycles, a ``vmul.f32``
one). Both roundings are covered by :mod:`rpgeom.compile.float_error`, which reads the
rewritten instruction list.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, final

import casadi as ca

from rpgeom.compile.toolchain import CompilationError

__all__ = ["Target", "TARGETS", "get_target", "bake_parameters", "fold_constant_divisions",
           "measure", "worst_case_stack"]


@final
@dataclass(frozen=True)
class Target:
    """A machine the C export is built for.

    Parameters
    ----------
    name : str
        The ``--target`` value.
    precision : {"double", "single"}
        ``casadi_real``: ``double`` or ``float`` (single-precision literals, ``sqrtf``...).
    casadi_int : str
        C type of CasADi's integer work arrays (``int`` on 32-bit microcontrollers).
    bake : bool
        Parameters compiled in as constants (the functions have no ``p`` input).
    compiler : str
        The C compiler the target is checked with.
    cflags : tuple of str
        The flags the export must compile with, without a warning, on that compiler.
    """

    name: str
    precision: str
    casadi_int: str
    bake: bool
    compiler: str
    cflags: tuple[str, ...]
    description: str = ""


_M4F_CPU = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
_STRICT = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion",
           "-Wdouble-promotion", "-Wmissing-prototypes")

TARGETS: dict[str, Target] = {
    "host": Target("host", "double", "long long", False, "gcc",
                   ("-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"),
                   "the machine rpgeom runs on: double precision, parameters at run time"),
    "cortex-m4f": Target("cortex-m4f", "single", "int", True, "arm-none-eabi-gcc",
                         (*_M4F_CPU, "-Os", *_STRICT, "-fno-math-errno"),
                         "Arm Cortex-M4 with the single-precision FPU (fpv4-sp-d16): "
                         "float, parameters baked in, int indices"),
}


def get_target(name: str) -> Target:
    """The target called ``name``; a ``ValueError`` lists the known ones otherwise."""
    try:
        return TARGETS[name]
    except KeyError:
        raise ValueError(f"unknown target {name!r} (known: {', '.join(TARGETS)})") from None


def _sx_inputs(fun: ca.Function) -> list[ca.SX]:
    return [ca.SX.sym(fun.name_in(i), fun.sparsity_in(i)) for i in range(fun.n_in())]


def bake_parameters(fun: ca.Function, values: Mapping[str, Sequence[float]]) -> ca.Function:
    """``fun`` with the inputs named in ``values`` replaced by those constants.

    The other inputs keep their names and order; the outputs are unchanged. Raises
    ``ValueError`` if a value has the wrong length.
    """
    syms = _sx_inputs(fun)
    call: list[ca.SX | ca.DM] = []
    for i, sym in enumerate(syms):
        name = fun.name_in(i)
        if name in values:
            v = ca.DM(list(values[name]))
            if v.numel() != fun.nnz_in(i):
                raise ValueError(f"baking {fun.name()}: input {name!r} has {fun.nnz_in(i)} "
                                 f"entries, {v.numel()} values given")
            call.append(v)
        else:
            call.append(sym)
    keep = [i for i in range(fun.n_in()) if fun.name_in(i) not in values]
    outs = fun.call(call)
    return fold_constant_divisions(ca.Function(
        fun.name(), [syms[i] for i in keep], outs, [fun.name_in(i) for i in keep],
        fun.name_out()))


def fold_constant_divisions(fun: ca.Function) -> ca.Function:
    """Rebuild ``fun`` (SX) with every ``x / c`` by a constant ``c`` written ``x * (1/c)``.

    The reciprocal is computed once, in double, when the graph is built; everything else
    is the same instruction sequence. A division by zero is left as it is (its IEEE
    result is what the caller asked for).
    """
    ins = _sx_inputs(fun)
    outs = [ca.SX(fun.sparsity_out(i)) for i in range(fun.n_out())]
    work: dict[int, ca.SX] = {}
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        i, o = fun.instruction_input(k), fun.instruction_output(k)
        if op == ca.OP_INPUT:
            work[o[0]] = ins[i[0]].nz[i[1]]
        elif op == ca.OP_OUTPUT:
            outs[o[0]].nz[o[1]] = work[i[0]]
        elif op == ca.OP_CONST:
            work[o[0]] = ca.SX(fun.instruction_constant(k))
        elif (op == ca.OP_DIV and work[i[1]].is_constant()
              and float(work[i[1]]) != 0.0):
            work[o[0]] = work[i[0]] * ca.SX(1.0 / float(work[i[1]]))
        elif len(i) > 1:
            work[o[0]] = ca.SX.binary(op, work[i[0]], work[i[1]])
        else:
            work[o[0]] = ca.SX.unary(op, work[i[0]])
    return ca.Function(fun.name(), ins, outs, fun.name_in(), fun.name_out())


def _binutil(compiler: str, tool: str) -> str | None:
    """``arm-none-eabi-gcc`` -> ``arm-none-eabi-nm``; ``gcc`` -> ``nm``."""
    prefix = compiler[: -len("gcc")] if compiler.endswith("gcc") else ""
    return shutil.which(prefix + tool)


def _call_graph(ci_text: str) -> tuple[dict[str, int], dict[str, set[str]]]:
    """Frame sizes and call edges from GCC's ``-fcallgraph-info=su`` (VCG) output."""
    frames = {m.group(1): int(m.group(2)) for m in re.finditer(
        r'node: \{ title: "([^"]+)" label: "[^"]*\\n(\d+) bytes', ci_text)}
    calls: dict[str, set[str]] = {}
    for m in re.finditer(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"', ci_text):
        calls.setdefault(m.group(1), set()).add(m.group(2))
    return frames, calls


def _reachable(root: str, calls: Mapping[str, set[str]]) -> set[str]:
    seen: set[str] = set()
    todo = [root]
    while todo:
        f = todo.pop()
        if f not in seen:
            seen.add(f)
            todo.extend(calls.get(f, ()))
    return seen


def worst_case_stack(root: str, frames: Mapping[str, int],
                     calls: Mapping[str, set[str]]) -> int | None:
    """Largest sum of frame sizes along a call chain from ``root``; None if recursive.

    Callees outside the object (libm) count 0 here; the manifest lists them.
    """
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


def measure(c_text: str, h_text: str, cname: str, function_names: Sequence[str],
            target: Target) -> dict[str, Any]:
    """Compile the export for ``target`` and read code size and stack use per function.

    Returns a JSON-ready dict: ``compiler`` (its ``--version`` line), ``functions``
    (``{name: {"code_bytes", "stack_bytes"}}``, the stack being the worst case over the
    call graph from ``-fcallgraph-info=su``), ``undefined_symbols`` (what the object needs
    from the C library, e.g. ``sqrtf``), ``double_precision_helpers`` (``__aeabi_d*`` and
    the like: must be empty for a single-precision target) and ``recursive`` (functions
    whose call graph has a cycle). ``{"skipped": reason}`` if the compiler is missing.
    """
    cc = shutil.which(target.compiler)
    nm = _binutil(target.compiler, "nm")
    if cc is None or nm is None:
        return {"skipped": f"{target.compiler} (and its nm) not on PATH"}
    with tempfile.TemporaryDirectory(prefix="rpgeom-measure-") as tmp:
        d = Path(tmp)
        (d / f"{cname}.c").write_text(c_text)
        (d / f"{cname}.h").write_text(h_text)
        cmd = [cc, *target.cflags, "-ffunction-sections", "-fstack-usage",
               "-fcallgraph-info=su", "-c", f"{cname}.c", "-o", f"{cname}.o"]
        run = subprocess.run(cmd, cwd=d, capture_output=True, text=True)
        if run.returncode != 0:
            raise CompilationError(f"{' '.join(cmd)} failed:\n{run.stderr}")
        frames, calls = _call_graph((d / f"{cname}.ci").read_text())
        sizes = {}
        for line in subprocess.run([nm, "-S", "--defined-only", f"{cname}.o"], cwd=d,
                                   capture_output=True, text=True, check=True).stdout.splitlines():
            parts = line.split()
            if len(parts) == 4:
                sizes[parts[3]] = int(parts[1], 16)
        undefined = sorted(subprocess.run([nm, "-u", f"{cname}.o"], cwd=d, capture_output=True,
                                          text=True, check=True).stdout.split()[1::2])
        version = subprocess.run([cc, "--version"], capture_output=True,
                                 text=True).stdout.splitlines()[0]
    funcs, recursive = {}, []
    for name in function_names:
        stack = worst_case_stack(name, frames, calls)
        if stack is None:
            recursive.append(name)
        # everything the function pulls in from the object (its static body casadi_fN,
        # helpers): the code a controller links to call this one function
        code = sum(sizes.get(g, 0) for g in _reachable(name, calls))
        funcs[name] = {"code_bytes": code, "stack_bytes": stack}
    return {"compiler": version, "flags": list(cmd[1:-4]), "functions": funcs,
            "undefined_symbols": undefined, "recursive": recursive,
            "double_precision_helpers": [s for s in undefined if s.startswith("__aeabi_d")]}
