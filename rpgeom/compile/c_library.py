r"""Hand-written C (around CasADi-generated code or alone) compiled once into the compile cache.

:func:`c_library` is the road of :mod:`rpgeom.compile.cache` for C that is not one
:class:`casadi.Function` (the Dormand–Prince loop of :mod:`rpgeom.compile.dopri`, the
Poisson solve of :mod:`rpgeom.euler2d.poisson`): the library is named by the SHA-256 of
the source, the flags and the CasADi version, followed by a hash of the compiler's
identity, ``<prefix>_<source key>_<cc key>.so`` in
:func:`~rpgeom.compile.cache.cache_directory`; it is written atomically with its digest
``<name>.sha256`` beside it, and a cached library is loaded only if its SHA-256 equals the
recorded digest (a damaged or foreign file is rebuilt). Without a compiler, any verified
library of the same source key is used; if there is none, :func:`c_library` returns None
and the caller uses its uncompiled path. Libraries are loaded with :mod:`ctypes`.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
from collections.abc import Sequence
from pathlib import Path

import casadi as ca

from rpgeom.compile.cache import cache_directory, digest_path
from rpgeom.compile.toolchain import (
    DEFAULT_FLAGS,
    build_shared,
    check_flags,
    compiler_identity,
    find_compiler,
    library_mode,
)
from rpgeom.core.files import atomic_write

__all__ = ["c_library", "library_stamp", "unchanged"]

#: path -> (inode, size, mtime) of the libraries verified in this process
_VERIFIED: dict[str, tuple[int, int, int]] = {}


def library_stamp(path: str | Path) -> tuple[int, int, int] | None:
    """``(inode, size, mtime)`` of ``path``, None if it cannot be read."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_ino, st.st_size, st.st_mtime_ns)


def unchanged(path: str) -> bool:
    """Whether the library at ``path`` was verified in this process and has not changed
    since (one ``stat``: what an in-process memo checks before it reuses a loaded library)."""
    stamp = library_stamp(path)
    return stamp is not None and _VERIFIED.get(path) == stamp


def _sha256(data: bytes | str) -> str:
    return hashlib.sha256(data.encode() if isinstance(data, str) else data).hexdigest()


def _verified(library: Path) -> bool:
    """Whether ``library`` is a regular file whose SHA-256 is its recorded digest."""
    stamp = library_stamp(library)
    if stamp is None or library.is_symlink() or not library.is_file():
        return False
    if _VERIFIED.get(os.fspath(library)) == stamp:
        return True
    try:
        recorded = digest_path(library).read_text(encoding="ascii").split()[0]
    except (OSError, UnicodeDecodeError, IndexError):
        return False
    if _sha256(library.read_bytes()) != recorded:
        return False
    _VERIFIED[os.fspath(library)] = stamp
    return True


def c_library(prefix: str, source: str, *, cache_dir: str | os.PathLike[str] | None = None,
              compiler: str | None = None, flags: Sequence[str] = DEFAULT_FLAGS
              ) -> tuple[ctypes.CDLL, Path, bool] | None:
    """``(library, path, cache_hit)``: ``source`` compiled (or found) in the cache, loaded.

    Returns None when there is no C compiler and no verified library of this source.

    Raises
    ------
    ValueError
        A flag relaxing IEEE arithmetic.
    rpgeom.compile.toolchain.CompilationError
        If the compiler fails.
    OSError
        If the cache cannot be written.
    """
    flags = check_flags(flags)
    digest = _sha256("\0".join([source, *flags, ca.__version__]))[:32]  # type: ignore[attr-defined]
    directory = Path(cache_dir).expanduser() if cache_dir else cache_directory()
    cc = find_compiler(compiler)
    if cc is None:
        found = [lib for lib in sorted(directory.glob(f"{prefix}_{digest}_*.so"))
                 if _verified(lib)]
        if not found:
            return None
        library, cache_hit = found[0], True
    else:
        library = directory / f"{prefix}_{digest}_{_sha256(compiler_identity(cc))[:12]}.so"
        cache_hit = _verified(library)
        if not cache_hit:
            directory.mkdir(parents=True, exist_ok=True)
            data = build_shared({f"{prefix}.c": source}, cc, flags=flags)
            atomic_write(library, data, mode=library_mode())
            atomic_write(digest_path(library), f"{_sha256(data)}  {library.name}\n")
            if not _verified(library):
                raise OSError(f"compile cache {library}: written but not verified")
    return ctypes.CDLL(os.fspath(library)), library, cache_hit
