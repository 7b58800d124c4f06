r"""Export targets and parameter baking: what the C export adapts to a given machine.

A :class:`Target` fixes the floating-point type of the generated code, the integer type
of CasADi's index arrays, whether parameters are baked in, and the compiler command and
flags the export is promised to build cleanly with (the test suite builds every
registered system's export for every target with exactly these flags).

Baking (:func:`bake_parameters`) substitutes the parameter input ``p`` of every
function by its numeric value: the input stays (unread), CasADi folds every
operation between constants (so :math:`1/I_1`, :math:`\lambda\xi`, ... become single
constants), and :func:`fold_constant_divisions` then turns each remaining division by a
constant, :math:`x / c`, into a multiplication by the precomputed reciprocal
:math:`x \cdot (1/c)` (on a Cortex-M4 a ``vdiv.f32`` takes 14 cycles, a ``vmul.f32``
one). Both roundings are covered by :mod:`rpgeom.compile.float_error`, which reads the
rewritten instruction list.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, final

import casadi as ca

from rpgeom.compile.measure import binutil, first_error, measure_image
from rpgeom.compile.toolchain import CompilationError

__all__ = ["Target", "TARGETS", "get_target", "bake_parameters", "fold_constant_divisions",
           "measure", "TargetCompileError"]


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
        Parameters compiled in as constants (the functions keep a ``p`` input they never read).
    compiler : str
        The C compiler the target is checked with.
    cflags : tuple of str
        The flags the export must compile with, without a warning, on that compiler.
    ldflags : tuple of str
        The flags a firmware links the export with (the manifest's figures are measured
        on an image linked with them).
    """

    name: str
    precision: str
    casadi_int: str
    bake: bool
    compiler: str
    cflags: tuple[str, ...]
    description: str = ""
    ldflags: tuple[str, ...] = ()


_M4F_CPU = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
_STRICT = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion",
           "-Wdouble-promotion", "-Wmissing-prototypes")

TARGETS: dict[str, Target] = {
    "host": Target("host", "double", "long long", False, "gcc",
                   ("-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"),
                   "the machine rpgeom runs on: double precision, parameters at run time"),
    "cortex-m4f": Target("cortex-m4f", "single", "int", True, "arm-none-eabi-gcc",
                         (*_M4F_CPU, "-Os", *_STRICT, "-fno-math-errno", "-ffunction-sections",
                          "-fdata-sections"),
                         "Arm Cortex-M4 with the single-precision FPU (fpv4-sp-d16): "
                         "float, parameters baked in, int indices",
                         ("--specs=nano.specs", "-Wl,--gc-sections")),
}


def get_target(name: str) -> Target:
    """The target called ``name``; a ``ValueError`` lists the known ones otherwise."""
    try:
        return TARGETS[name]
    except KeyError:
        raise ValueError(f"unknown target {name!r} (known: {', '.join(TARGETS)})") from None


def _sx_inputs(fun: ca.Function) -> list[ca.SX]:
    return [ca.SX.sym(fun.name_in(i), fun.sparsity_in(i)) for i in range(fun.n_in())]


def _nonfinite_constant(fun: ca.Function) -> bool:
    return any(fun.instruction_id(k) == ca.OP_CONST
               and not math.isfinite(float(fun.instruction_constant(k)))
               for k in range(fun.n_instructions()))


def _baking_culprit(fun: ca.Function, values: Mapping[str, Sequence[float]],
                    names: Mapping[str, Sequence[str]]) -> str:
    """The parameter whose value makes baking non-finite: with it set to 1, all is finite."""
    for key, vals in values.items():
        labels = list(names.get(key, [f"{key}[{j}]" for j in range(len(vals))]))
        for j, v in enumerate(vals):
            trial = {**values, key: [*vals[:j], 1.0, *vals[j + 1:]]}
            if not _nonfinite_constant(_bake(fun, trial)):
                return f"{labels[j]} = {float(v)!r}"
    return ", ".join(f"{key} = {list(v)!r}" for key, v in values.items())


def bake_parameters(fun: ca.Function, values: Mapping[str, Sequence[float]],
                    names: Mapping[str, Sequence[str]] | None = None) -> ca.Function:
    """``fun`` with the inputs named in ``values`` replaced by those constants.

    Every input keeps its name and place; the baked ones are no longer read (a C caller
    may pass ``NULL`` for them). The outputs are unchanged. Raises
    ``ValueError`` if a value has the wrong length, is not finite or is subnormal, or if
    folding the constants gives an infinite or NaN one (``1/I1`` for ``I1 = 1e-320``):
    generated C must never compute with a baked ``inf``. ``names`` (``{"p": [...]}``)
    lets the message name the parameter.
    """
    names = names or {}
    for key, vals in values.items():
        labels = list(names.get(key, [f"{key}[{j}]" for j in range(len(vals))]))
        for label, v in zip(labels, vals, strict=False):
            if not math.isfinite(v) or (v != 0 and abs(v) < sys.float_info.min):
                raise ValueError(f"cannot bake parameter {label} = {float(v)!r}: "
                                 f"{'not finite' if not math.isfinite(v) else 'subnormal'}")
    baked = _bake(fun, values)
    if _nonfinite_constant(baked):
        raise ValueError(f"cannot bake {_baking_culprit(fun, values, names)} into "
                         f"{fun.name()}: a constant of the exported code would be infinite "
                         "or NaN; rescale the parameter or export with --no-bake")
    return baked


def _bake(fun: ca.Function, values: Mapping[str, Sequence[float]]) -> ca.Function:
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
    outs = fun.call(call)
    # the baked inputs stay, unread, so that the C argument layout does not depend on baking
    return fold_constant_divisions(ca.Function(fun.name(), syms, outs, fun.name_in(),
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


class TargetCompileError(ValueError):
    """The export does not compile (or link) for its target: a one-line reason.

    A ``ValueError``: what the user asked for (this system, this target) cannot be built,
    so the command line reports it as a refusal, and nothing is written.
    """


def measure(c_text: str, h_text: str, cname: str, function_names: Sequence[str],
            target: Target) -> dict[str, Any]:
    """Compile the export for ``target``, link each function alone and measure it.

    Returns a JSON-ready dict: ``compiler`` (its ``--version`` line), ``flags`` and
    ``ldflags`` (as compiled and linked), ``functions`` (per function ``code_bytes``
    (``.text`` + ``.rodata``), ``data_bytes`` (``.data`` + ``.bss``), ``stack_bytes``
    (worst case over the call graph) and ``library_symbols``, all measured on the image
    linked for that function alone, see :mod:`rpgeom.compile.measure`), ``library``
    (each library symbol's size), ``undefined_symbols`` (what the object needs from the C
    library), ``double_precision_helpers`` (``__aeabi_d*``: must be empty for a
    single-precision target), ``recursive`` and ``indirect_calls``. ``{"skipped":
    reason}`` if the compiler is missing (the caller warns).

    Raises
    ------
    TargetCompileError
        If the export does not compile or link with the target's flags.
    """
    cc = shutil.which(target.compiler)
    nm = binutil(target.compiler, "nm")
    if cc is None or nm is None:
        return {"skipped": f"{target.compiler} (and its binutils) not on PATH"}
    with tempfile.TemporaryDirectory(prefix="rpgeom-measure-") as tmp:
        d = Path(tmp)
        (d / f"{cname}.c").write_text(c_text)
        (d / f"{cname}.h").write_text(h_text)
        cmd = [cc, *target.cflags, "-fstack-usage", "-c", f"{cname}.c", "-o", f"{cname}.o"]
        run = subprocess.run(cmd, cwd=d, capture_output=True, text=True)
        if run.returncode != 0:
            raise TargetCompileError(f"the export of {cname} does not compile for "
                                     f"{target.name}: {first_error(run.stderr)}")
        try:
            image = measure_image(cc, target.cflags, target.ldflags, d, d / f"{cname}.o",
                                  function_names)
        except CompilationError as err:
            raise TargetCompileError(f"the export of {cname} for {target.name}: {err}") from None
        undefined = sorted(subprocess.run([nm, "-u", f"{cname}.o"], cwd=d, capture_output=True,
                                          text=True, check=True).stdout.split()[1::2])
        version = subprocess.run([cc, "--version"], capture_output=True,
                                 text=True).stdout.splitlines()[0]
    return {"compiler": version, "flags": list(target.cflags), "ldflags": list(target.ldflags),
            **image, "undefined_symbols": undefined,
            "double_precision_helpers": [s for s in undefined if s.startswith("__aeabi_d")]}
