r"""Export CasADi functions of a system to a self-contained C99 library.

The pipeline is pure: ``export_c`` turns an ordered mapping of
:class:`casadi.Function` objects into exactly three files, ``<name>.c``,
``<name>.h`` and ``manifest.json``, and the same inputs give byte-identical
files.

C calling convention
--------------------
Every exported function ``<name>_<suffix>`` has CasADi's signature, with read-only
tables when no body writes through them (SX functions)::

    int <name>_<suffix>(const casadi_real*const* arg, casadi_real*const* res,
                        casadi_int* iw, casadi_real* w, int mem);

``arg[i]`` points to input ``i`` and ``res[i]`` to output ``i``, dense and column-major;
``iw`` and ``w`` are caller-supplied work arrays sized by the header's macros
(``<NAME>_<SUFFIX>_SZ_*``, ``<NAME>_MAX_SZ_*``), ``mem`` is 0. Beside it, the named entry
point ``<name>_<suffix>_eval`` takes one argument per input and output, and the header
states the order and values of the state and parameters (:mod:`rpgeom.compile.c_api`,
which also cuts the export down for a microcontroller target). On the host
``casadi_int`` is ``int`` and ``casadi_real`` ``double`` (``float`` for
``precision="single"``), ``#ifndef``-guarded as CasADi has them.

The post-processing adds ``(void)x;`` casts for unused parameters, makes
single-precision literals ``float`` and math calls single-precision (``sinf``), makes
CasADi's runtime helpers ``static`` and drops those nothing calls, so the export compiles
with ``gcc -std=c99 -O2 -Wall -Wextra -Werror -pedantic -Wconversion
-Wdouble-promotion -Wmissing-prototypes`` and two exports link together.
``log(1 + x)`` and ``exp(x) - 1`` become ``log1p``/``expm1``
(:mod:`rpgeom.compile.rewrite`).

Loading back into Python
------------------------
:func:`casadi.external` expects CasADi's own integer type (``long long``), so
:func:`compile_shared` compiles with ``-Dcasadi_int="long long"`` by default;
the numerical code is identical.  Single-precision libraries cannot be loaded
by :func:`casadi.external` (it is double only); call them through ``ctypes``.

The generation and post-processing steps are :mod:`rpgeom.compile.c_output`, the name
rules :mod:`rpgeom.compile.identifiers`, the compiler and flag policy
:mod:`rpgeom.compile.toolchain`; every file is written by :mod:`rpgeom.core.files`.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import re
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from rpgeom.compile.c_api import assemble
from rpgeom.compile.c_output import (
    GENERATOR,
    MARKER,
    c_work_sizes,
    casadi_version,
    generate_c,
    postprocess_c,
    prepare_function,
)
from rpgeom.compile.float_error import uncovered_outputs
from rpgeom.compile.identifiers import CASADI_API, c_identifier, check_suffixes
from rpgeom.compile.rewrite import cancellation_rewrites
from rpgeom.compile.target import Target, get_target, measure
from rpgeom.compile.toolchain import (
    DEFAULT_FLAGS,
    build_shared,
    check_flags,
    library_mode,
    require_compiler,
)
from rpgeom.core.files import atomic_write, atomic_write_all

__all__ = ["c_identifier", "export_c", "compile_shared", "load", "MARKER", "GENERATOR"]

_RESERVED_METADATA = frozenset(
    {"functions", "function_order", "generator", "casadi_version", "precision", "files",
     "c_name", "target"}
)


def _jsonable(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, ca.DM):
        return np.array(obj).tolist()
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, (set, frozenset)):
        return sorted(obj)  # sorted: set order is not deterministic
    raise TypeError(f"metadata value of type {type(obj).__name__} is not JSON serializable")


def _io(f: ca.Function, which: str) -> list[dict]:
    n = f.n_in() if which == "in" else f.n_out()
    name = f.name_in if which == "in" else f.name_out
    size = f.size_in if which == "in" else f.size_out
    return [{"name": name(i), "shape": list(size(i))} for i in range(n)]


def _manifest(name, cname, funs, work, metadata, precision, files) -> str:
    doc = {
        "system": name,
        "state": None,
        "parameters": None,
        "parameter_values": None,
        "source_hash": None,
    }
    doc.update(metadata)
    doc.update(
        {
            "c_name": cname,
            "casadi_version": casadi_version(),
            "generator": GENERATOR,
            "precision": precision,
            "files": {fname: hashlib.sha256(text.encode()).hexdigest() for fname, text in files},
            # "functions" is keyed (and so sorted) by name; this keeps the export order.
            "function_order": [f.name() for _, f in funs],
            "functions": {
                f.name(): {
                    "suffix": suffix,
                    "inputs": _io(f, "in"),
                    "outputs": _io(f, "out"),
                    **work[f.name()],
                }
                for suffix, f in funs
            },
        }
    )
    try:
        return json.dumps(doc, sort_keys=True, indent=2, allow_nan=False, default=_jsonable) + "\n"
    except ValueError as err:
        raise ValueError(f"manifest metadata must be finite JSON values: {err}") from err


def _is_ours(path: Path) -> bool:
    try:
        if path.suffix == ".json":
            return json.loads(path.read_text()).get("generator") == GENERATOR
        with path.open() as fh:
            return fh.readline().startswith(MARKER)
    except (OSError, UnicodeDecodeError, ValueError, AttributeError):
        return False


def _prepared(cname: str, functions: Mapping[str, ca.Function]
              ) -> tuple[list[tuple[str, ca.Function]], dict[str, dict]]:
    """``[(suffix, C-ready function)]`` and, by C name, the rewrites made and the outputs
    the running error bound does not cover (for the manifest)."""
    funs, accuracy = [], {}
    for s in functions:
        f, rewrites = cancellation_rewrites(prepare_function(f"{cname}_{s}", functions[s]))
        funs.append((s, f))
        accuracy[f.name()] = {"rewrites": rewrites, "error_bound_uncovered": (
            uncovered_outputs(f) if f.is_a("SXFunction")
            else {f.name_out(i): ["MX function"] for i in range(f.n_out())})}
    return funs, accuracy


def _described_target(tgt: Target, c_text: str, h_text: str, cname: str,
                      funs: list[tuple[str, ca.Function]]) -> dict[str, Any]:
    """The manifest's ``target``: flags and, off the host, the measured figures (a
    warning when the cross compiler is missing and nothing could be measured)."""
    described: dict[str, Any] = {"name": tgt.name, "description": tgt.description,
                                 "compiler": tgt.compiler, "cflags": list(tgt.cflags)}
    if tgt.name != "host":
        described["ldflags"] = list(tgt.ldflags)
        entry_points = [n for _, f in funs for n in (f.name(), f.name() + "_eval")]
        described["measured"] = measure(c_text, h_text, cname, entry_points, tgt)
        if "skipped" in described["measured"]:
            warnings.warn(f"{cname}: the files were not compiled for {tgt.name} "
                          f"({described['measured']['skipped']}): whether they build is "
                          "unchecked and the manifest has no measured sizes", stacklevel=3)
    return described


def export_c(
    name: str,
    functions: Mapping[str, ca.Function],
    out_dir: str | os.PathLike,
    *,
    metadata: Mapping,
    precision: str | None = None,
    target: str | Target = "host",
    force: bool = False,
) -> list[Path]:
    """Generate ``<name>.c``, ``<name>.h`` and ``manifest.json`` in ``out_dir``.

    Parameters
    ----------
    name : str
        System name; made a C identifier by :func:`c_identifier`.  Files are
        ``<name>.c``/``<name>.h`` and C functions ``<name>_<suffix>``.
    functions : Mapping[str, casadi.Function]
        Ordered ``{suffix: function}``, e.g. ``{"rhs": f, "jac": j,
        "step_rk4": s}``.  Inputs must be dense; outputs are densified.  The
        order is kept in the C file, header and manifest.
    out_dir : path-like
        Created if missing.
    metadata : Mapping
        Copied into the manifest: ``state`` and ``parameters`` (ordered name
        lists), ``parameter_values``, ``source_hash`` and anything else.  If
        given, ``state`` and ``parameters`` must match the sizes of inputs
        named ``z`` and ``p``.
    precision : {"double", "single"}, optional
        ``casadi_real`` is ``double`` or ``float``; default the target's.
    target : str or Target
        The machine the code is for (:data:`rpgeom.compile.target.TARGETS`). For a
        target other than ``"host"`` whose compiler is on ``PATH``, the export is
        compiled with the target's flags, each function linked alone, and the
        manifest's ``"target"`` entry records, per function and entry point, the code,
        data and worst-case stack of that image, the library functions it holds, and any
        double-precision helper or recursion found (:mod:`rpgeom.compile.measure`); a
        missing compiler is a warning. Parameters are baked in by the
        caller (:func:`rpgeom.compile.target.bake_parameters`), who says so in
        ``metadata``.
    force : bool
        Overwrite target files that rpgeom did not generate.

    Returns
    -------
    list[pathlib.Path]
        Paths of ``<name>.c``, ``<name>.h``, ``manifest.json``.

    Raises
    ------
    ValueError
        Invalid name, suffix, precision or metadata.
    FileExistsError
        A target exists without the rpgeom marker and ``force`` is false.

    Notes
    -----
    The output is deterministic (CasADi writes no timestamps; the manifest has
    sorted keys) and each file is replaced atomically after all three have
    been written to temporary files in ``out_dir``.
    """
    tgt = get_target(target) if isinstance(target, str) else target
    if precision is None:
        precision = tgt.precision
    if precision not in ("double", "single"):
        raise ValueError(f"precision must be 'double' or 'single', got {precision!r}")
    if tgt.name != "host" and precision != tgt.precision:
        raise ValueError(f"target {tgt.name} is {tgt.precision} precision, not {precision}")
    cname = c_identifier(name)
    if not isinstance(functions, Mapping) or not functions:
        raise ValueError("functions must be a non-empty mapping {suffix: casadi.Function}")
    if not isinstance(metadata, Mapping):
        raise TypeError("metadata must be a mapping")
    clash = sorted(_RESERVED_METADATA & set(metadata))
    if clash:
        raise ValueError(f"metadata keys {clash} are reserved for the generator")
    suffixes = list(functions)
    check_suffixes(suffixes)
    funs, accuracy = _prepared(cname, functions)
    for _, f in funs:
        for key, io_name in (("state", "z"), ("parameters", "p")):
            if key in metadata and io_name in f.name_in():
                nnz = f.nnz_in(f.index_in(io_name))
                if nnz != len(metadata[key]):
                    raise ValueError(
                        f"{f.name()}: input {io_name!r} has {nnz} entries but metadata[{key!r}] "
                        f"names {len(metadata[key])}"
                    )

    c_raw, h_raw = generate_c(cname, [f for _, f in funs], precision)
    internal = set(re.findall(r"^#define casadi_(\w+) CASADI_PREFIX\(\1\)", c_raw, re.M))
    for s in suffixes:
        if s in internal or any(f"{s}_{api}" in internal for api in CASADI_API):
            raise ValueError(
                f"function suffix {s!r} clashes with CasADi's internal symbol {cname}_{s}"
            )
    work = {f.name(): c_work_sizes(c_raw, f.name()) for _, f in funs}
    described_work = {k: {**v, **accuracy[k]} for k, v in work.items()}
    c_text = postprocess_c(c_raw, cname, precision)
    c_text, h_text = assemble(c_text, h_raw, cname, funs, work, precision, metadata,
                              embedded=tgt.name != "host")
    sources = [(f"{cname}.c", c_text), (f"{cname}.h", h_text)]
    described = _described_target(tgt, c_text, h_text, cname, funs)
    manifest = _manifest(name, cname, funs, described_work, {**metadata, "target": described},
                         precision, sources)
    files = sources + [("manifest.json", manifest)]

    out = Path(out_dir)
    if not force:  # checked before the directory is made: a refusal creates nothing
        for fname, _ in files:
            path = out / fname
            if path.exists() and not _is_ours(path):
                raise FileExistsError(
                    f"{path} exists and was not generated by rpgeom; pass force=True "
                    "(rpgeom codegen --force) to overwrite"
                )
        known = out / "manifest.json"
        other = json.loads(known.read_text()).get("c_name") if (
            known.is_file() and _is_ours(known)) else None
        if other not in (None, cname):  # one manifest describes one system's files
            raise FileExistsError(f"{out}: its manifest.json describes the export of {other!r}; "
                                  f"export {cname!r} into another directory, or pass force=True "
                                  "(rpgeom codegen --force) to overwrite")
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_all({out / fname: text for fname, text in files}, mode=0o644)
    return [out / fname for fname, _ in files]


def compile_shared(
    paths_or_c_file: str | os.PathLike | Iterable[str | os.PathLike],
    out_dir: str | os.PathLike | None = None,
    *,
    casadi_int: str | None = "long long",
    flags: Iterable[str] = (),
) -> Path:
    """Compile an exported C file into a shared library (``-std=c99`` and the flag policy).

    Parameters
    ----------
    paths_or_c_file : path-like or iterable of path-likes
        The ``.c`` file, or the list returned by :func:`export_c`.
    out_dir : path-like, optional
        Where to put ``<name>.so``; default: next to the ``.c`` file.
    casadi_int : str or None
        Integer type ``casadi_int`` is compiled as.  The default ``"long long"``
        is what :func:`casadi.external` needs; ``None`` keeps the exported
        ``int`` (for ``ctypes`` callers).
    flags : iterable of str
        Extra compiler flags, after :data:`rpgeom.compile.toolchain.DEFAULT_FLAGS` and
        ``-std=c99``; flags that relax IEEE arithmetic are refused.

    Returns
    -------
    pathlib.Path
        The shared library, written atomically (:func:`rpgeom.core.files.atomic_write`).
        Note that the dynamic loader caches libraries by path: to
        load a recompiled library into the same process, use a new path.
    """
    all_flags = check_flags([*DEFAULT_FLAGS, "-std=c99", *flags])
    if isinstance(paths_or_c_file, (str, os.PathLike)):
        candidates = [Path(paths_or_c_file)]
    else:
        candidates = [Path(p) for p in paths_or_c_file]
    c_files = [p for p in candidates if p.suffix == ".c"]
    if len(c_files) != 1:
        raise ValueError(f"expected exactly one .c file, got {[str(p) for p in candidates]}")
    src = c_files[0].resolve()
    target_dir = Path(out_dir) if out_dir is not None else src.parent
    target_dir.mkdir(parents=True, exist_ok=True)
    defines = {} if casadi_int is None else {"casadi_int": casadi_int}
    data = build_shared({src.name: src.read_text()}, require_compiler(),
                        flags=all_flags,
                        include_dirs=[src.parent], defines=defines)
    return atomic_write(target_dir / (src.stem + ".so"), data, mode=library_mode())


def load(so_path: str | os.PathLike, function_name: str) -> ca.Function:
    """Load ``function_name`` from a compiled library as a :class:`casadi.Function`.

    Parameters
    ----------
    so_path : path-like
        Library from :func:`compile_shared` (with the default ``casadi_int``).
    function_name : str
        Full C name, e.g. ``"heavy_top_rhs"``.

    Raises
    ------
    ValueError
        If the library reports a ``casadi_int`` or ``casadi_real`` size that
        :func:`casadi.external` cannot use (it would misread sparsity patterns
        or values rather than fail cleanly).
    """
    path = Path(so_path).resolve()
    if not path.is_file():
        raise FileNotFoundError(path)
    lib = ctypes.CDLL(str(path))
    for what, expected in (("int", 8), ("real", 8)):
        probe = getattr(lib, f"{path.stem}_casadi_{what}_size", None)
        if probe is None:
            continue
        probe.restype = ctypes.c_int
        got = probe()
        if got != expected:
            raise ValueError(
                f"{path}: casadi_{what} is {got} bytes, casadi.external needs {expected}"
                + (" (compile with compile_shared's default casadi_int)" if what == "int" else
                   " (single-precision libraries must be called through ctypes)")
            )
    return ca.external(function_name, str(path))
