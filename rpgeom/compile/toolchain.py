r"""The C toolchain: which compiler, with which flags, and how one library is built.

Every shared library rpgeom compiles (the cached integrators and batch graphs of
:mod:`rpgeom.compile.cache`, and :func:`rpgeom.compile.codegen.compile_shared` for an
export) is built by :func:`build_shared` with the compiler :func:`find_compiler` finds
and flags checked by :func:`check_flags`.

Flag policy
-----------
* :data:`DEFAULT_FLAGS` (``-O3 -fno-semantic-interposition``) is the default
  optimisation; ``-fno-semantic-interposition`` lets the ``-fPIC`` build inline
  CasADi's helpers (1.2–1.6× faster, see ``docs/performance.rst``).
* ``-fPIC -shared`` are always added, and ``-lm`` is linked.
* Flags that relax IEEE arithmetic (:data:`UNSAFE_FLAGS`: ``-ffast-math``, ``-Ofast``,
  ...) are refused: the compiled integrators test finiteness with ``x - x == 0``,
  which ``-ffinite-math-only`` folds to true, and the exact results must not depend on
  the compiler's reassociation.

The compiler's identity (its resolved path and the first line of ``--version``) is part
of every cache key, so a compiler upgrade never reuses a library built by another.
"""

from __future__ import annotations

import functools
import os
import shutil
import subprocess
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from rpgeom.core.files import atomic_write, umask

__all__ = ["DEFAULT_FLAGS", "UNSAFE_FLAGS", "CompilationError", "find_compiler",
           "require_compiler", "check_flags", "compiler_identity", "build_shared", "library_mode"]

DEFAULT_FLAGS: tuple[str, ...] = ("-O3", "-fno-semantic-interposition")
UNSAFE_FLAGS: frozenset[str] = frozenset({
    "-ffast-math", "-Ofast", "-funsafe-math-optimizations", "-ffinite-math-only",
    "-fassociative-math", "-freciprocal-math", "-fno-signed-zeros", "-fcx-limited-range",
})
_CANDIDATES = ("gcc", "cc")


class CompilationError(RuntimeError):
    """The C compiler rejected a source (the message holds the command and its stderr)."""


def find_compiler(compiler: str | None = None) -> str | None:
    """The absolute path of the C compiler, or None if there is none on ``PATH``.

    Parameters
    ----------
    compiler : str, optional
        A command name or path; default the first of ``gcc``, ``cc`` on ``PATH``.
    """
    for cand in ([compiler] if compiler else _CANDIDATES):
        path = shutil.which(cand)
        if path:
            return path
    return None


def require_compiler(compiler: str | None = None) -> str:
    """Like :func:`find_compiler`, but a missing compiler is a :class:`RuntimeError`."""
    cc = find_compiler(compiler)
    if cc is None:
        raise RuntimeError(f"no C compiler ({compiler or ' or '.join(_CANDIDATES)}) on PATH")
    return cc


def check_flags(flags: Iterable[str]) -> tuple[str, ...]:
    """The flags as a tuple, or :class:`ValueError` if one relaxes IEEE arithmetic.

    A flag string holding several flags (``"-O3 -ffast-math"``) is checked word by word.
    """
    flags = tuple(str(f) for f in flags)
    unsafe = [w for f in flags for w in f.split() if w in UNSAFE_FLAGS]
    if unsafe:
        raise ValueError(f"flags {unsafe} relax IEEE arithmetic and are refused")
    return flags


@functools.lru_cache(maxsize=16)
def compiler_identity(cc: str) -> str:
    """``"<resolved path>: <first line of cc --version>"``, the compiler part of a cache key."""
    real = os.path.realpath(cc)
    try:
        proc = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
        first = (proc.stdout or proc.stderr).strip().splitlines()
    except (OSError, subprocess.SubprocessError):
        first = []
    return f"{real}: {first[0] if first else 'unknown version'}"


def library_mode() -> int:
    """Permission bits of a new shared library: ``0o777`` less the umask (what a linker gives)."""
    return 0o777 & ~umask()


def build_shared(sources: Mapping[str, str], cc: str, *, flags: Sequence[str] = DEFAULT_FLAGS,
                 include_dirs: Sequence[Path] = (),
                 defines: Mapping[str, str] | None = None) -> bytes:
    """Compile C ``sources`` into a shared library and return its bytes.

    The caller writes the bytes where they belong with :mod:`rpgeom.core.files` (the
    compile cache writes a digest beside them), so no half-written library is ever
    visible under its final name.

    Parameters
    ----------
    sources : mapping file name -> C text
        Written into a private build directory; every ``.c`` file is compiled.  Files
        are compiled by their relative names, so the library does not depend on where
        it was built (the same inputs give the same bytes).
    cc : str
        The compiler (see :func:`find_compiler`).
    flags : sequence of str
        Checked by :func:`check_flags`; ``-fPIC -shared`` are added and ``-lm`` linked.
    include_dirs : sequence of Path
        ``-I`` directories (besides the build directory).
    defines : mapping, optional
        ``-Dname=value`` definitions.

    Raises
    ------
    CompilationError
        If the compiler fails.
    """
    flags = check_flags(flags)
    with tempfile.TemporaryDirectory(prefix="rpgeom-build-") as tmp:
        for name, text in sources.items():
            atomic_write(Path(tmp, name), text)
        c_files = [name for name in sources if name.endswith(".c")]
        out = "library.so"
        cmd = [cc, *flags, "-fPIC", "-shared",
               *(f"-D{k}={v}" for k, v in (defines or {}).items()),
               "-I", ".", *(arg for d in include_dirs for arg in ("-I", str(d))),
               *c_files, "-o", out, "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
        if proc.returncode != 0:
            raise CompilationError(f"compilation failed: {' '.join(cmd)}\n{proc.stderr}")
        return Path(tmp, out).read_bytes()
