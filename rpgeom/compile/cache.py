r"""The compile-and-cache pipeline: a CasADi function in, a verified compiled function out.

:func:`cached_function` is the one road from a :class:`casadi.Function` to machine code
that rpgeom uses at run time (the compiled integrators of
:mod:`rpgeom.compile.compiled`, the batch graphs of :mod:`rpgeom.batch.function`):

1. **source**: :func:`c_source` generates the C of the function (CasADi's code
   generator, no header);
2. **key**: the SHA-256 of the source, the flags and the CasADi version names the
   library, followed by a hash of the compiler's identity
   (:func:`rpgeom.compile.toolchain.compiler_identity`): ``<prefix>_<source key>_<cc key>.so``.
   The C symbols carry the same name, so libraries of different keys loaded into one
   process never share a symbol;
3. **compile once**: on a miss, :func:`rpgeom.compile.toolchain.build_shared` compiles it
   and the library, then its digest ``<name>.sha256`` (``sha256sum`` format), are
   written atomically (:mod:`rpgeom.core.files`);
4. **verify**: before a cached library is loaded, its SHA-256 must equal the recorded
   digest.  A truncated, damaged or foreign file (loading a truncated library kills the
   process with SIGBUS) or a missing digest is rebuilt;
5. **load**: :func:`casadi.external`.

Without a compiler, any verified library of the same source key (built by another
compiler) is loaded; if there is none the caller falls back to the uncompiled function.

The cache directory is ``$RPGEOM_CACHE_DIR`` if set, else ``~/.cache/rpgeom``.  A cache
path that cannot be used (a file where the directory should be, a directory where a
library should be, no permission to write) is a :class:`CacheError` naming the path.
"""

from __future__ import annotations

import hashlib
import os
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from rpgeom.compile.toolchain import (
    DEFAULT_FLAGS,
    build_shared,
    check_flags,
    compiler_identity,
    find_compiler,
    library_mode,
)
from rpgeom.core.files import OutputPathError, atomic_write

__all__ = ["CacheError", "CachedFunction", "cache_directory", "c_source", "cached_function",
           "digest_path", "unchanged_since_verified", "verified_stamp", "stamp_unchanged"]

#: In-process record of verified libraries: path -> (inode, size, mtime), so a library
#: is hashed once per process unless the file changes.
_VERIFIED: dict[Path, tuple[int, int, int]] = {}


class CacheError(OutputPathError):
    """A compile-cache path rpgeom cannot use (the message names the path and why)."""


@dataclass(frozen=True)
class CachedFunction:
    """A compiled function loaded from the cache.

    Attributes
    ----------
    function : casadi.Function
        The loaded function (:func:`casadi.external`).
    library : pathlib.Path
        The verified shared library.
    cache_hit : bool
        Whether it was loaded without compiling.
    compile_s : float
        Seconds spent compiling (0 on a hit).
    """

    function: ca.Function
    library: Path
    cache_hit: bool
    compile_s: float


def cache_directory() -> Path:
    """The cache directory: ``$RPGEOM_CACHE_DIR``, else ``~/.cache/rpgeom``."""
    env = os.environ.get("RPGEOM_CACHE_DIR")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "rpgeom"


def digest_path(library: Path) -> Path:
    """Where the digest of ``library`` is kept: ``<name>.sha256`` beside it."""
    return library.with_suffix(".sha256")


def c_source(fun: ca.Function, name: str) -> str:
    """The C source of ``fun`` under the C name ``name`` (CasADi's generator, no header)."""
    if fun.name() != name:
        sym = fun.mx_in()
        fun = ca.Function(name, sym, fun.call(sym), fun.name_in(), fun.name_out())
    gen = ca.CodeGenerator(name, {"with_header": False})
    gen.add(fun)
    return gen.dump()


def _sha256(data: bytes | str) -> str:
    return hashlib.sha256(data.encode() if isinstance(data, str) else data).hexdigest()


def _directory(cache_dir: str | os.PathLike[str] | None) -> Path:
    directory = Path(cache_dir).expanduser() if cache_dir else cache_directory()
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise CacheError(f"compile cache {directory}: exists and is not a directory") from None
    except OSError as err:
        raise CacheError(f"compile cache {directory}: cannot create it ({err.strerror})") from None
    if not directory.is_dir():
        raise CacheError(f"compile cache {directory}: is not a directory")
    return directory


def _verified(library: Path) -> bool:
    """Whether ``library`` is a regular file whose SHA-256 matches its recorded digest."""
    if library.is_symlink() or (library.exists() and not library.is_file()):
        raise CacheError(f"compile cache {library}: exists and is not a regular file")
    try:
        st = library.stat()
    except FileNotFoundError:
        return False
    stamp = (st.st_ino, st.st_size, st.st_mtime_ns)
    if _VERIFIED.get(library) == stamp:
        return True
    try:
        recorded = digest_path(library).read_text(encoding="ascii").split()[0]
        ok = _sha256(library.read_bytes()) == recorded
    except (OSError, UnicodeDecodeError, IndexError):
        ok = False
    if ok:
        _VERIFIED[library] = stamp
    return ok


def unchanged_since_verified(library: Path) -> bool:
    """Whether ``library`` was verified in this process and its file has not changed since.

    One ``stat``: what an in-process memo of loaded functions checks before it reuses one.
    """
    try:
        st = library.stat()
    except OSError:
        return False
    return _VERIFIED.get(library) == (st.st_ino, st.st_size, st.st_mtime_ns)


def verified_stamp(library: Path) -> tuple[str, tuple[int, int, int]] | None:
    """``(path, stamp)`` of a library verified in this process whose file has not changed
    since, for :func:`stamp_unchanged`; None otherwise."""
    stamp = _VERIFIED.get(library)
    return (os.fspath(library), stamp) if stamp and unchanged_since_verified(library) else None


def stamp_unchanged(path: str, stamp: tuple[int, int, int]) -> bool:
    """:func:`unchanged_since_verified` for a ``(path, stamp)`` of :func:`verified_stamp`:
    one ``os.stat`` of a string path (no :class:`~pathlib.Path` work on a hot path)."""
    try:
        st = os.stat(path)
    except OSError:
        return False
    return (st.st_ino, st.st_size, st.st_mtime_ns) == stamp


def _load(library: Path, name: str) -> ca.Function | None:
    if not _verified(library):
        return None
    try:
        return ca.external(name, str(library))
    except RuntimeError:  # verified but not loadable here (e.g. another architecture)
        return None


def _store(library: Path, data: bytes) -> None:
    """Write the library, then its digest (a crash in between leaves a mismatch: rebuilt)."""
    try:
        atomic_write(library, data, mode=library_mode())
        atomic_write(digest_path(library), f"{_sha256(data)}  {library.name}\n")
    except OutputPathError as err:
        raise CacheError(f"compile cache: {err}") from None
    except OSError as err:
        raise CacheError(f"compile cache {library.parent}: cannot write ({err.strerror})") from None
    _VERIFIED.pop(library, None)


def cached_function(fun: ca.Function, *, cache_dir: str | os.PathLike[str] | None = None,
                    compiler: str | None = None, flags: Sequence[str] = DEFAULT_FLAGS
                    ) -> CachedFunction | None:
    """Compile ``fun`` through the cache (or load it from there) and return it loaded.

    Parameters
    ----------
    fun : casadi.Function
        The function; its name is the prefix of the library name (a CasADi name such as
        ``"rpgeom_batch"``).
    cache_dir : path-like, optional
        Default :func:`cache_directory`.
    compiler : str, optional
        See :func:`rpgeom.compile.toolchain.find_compiler`.
    flags : sequence of str
        Compiler flags (checked by :func:`rpgeom.compile.toolchain.check_flags`).

    Returns
    -------
    CachedFunction or None
        None when there is no compiler and no verified library of this source.

    Raises
    ------
    CacheError
        If the cache directory or the library path cannot be used.
    ValueError
        If a flag relaxes IEEE arithmetic.
    """
    flags = check_flags(flags)
    prefix = fun.name()
    directory = _directory(cache_dir)
    source = c_source(fun, prefix)
    key = _sha256("\0".join([source, *flags, ca.__version__]))[:32]  # type: ignore[attr-defined]
    cc = find_compiler(compiler)
    if cc is None:
        for library in sorted(directory.glob(f"{prefix}_{key}_*.so")):
            loaded = _load(library, library.stem)
            if loaded is not None:
                return CachedFunction(loaded, library, cache_hit=True, compile_s=0.0)
        return None
    name = f"{prefix}_{key}_{_sha256(compiler_identity(cc))[:12]}"
    library = directory / f"{name}.so"
    loaded = _load(library, name)
    if loaded is not None:
        return CachedFunction(loaded, library, cache_hit=True, compile_s=0.0)
    t0 = time.perf_counter()
    # rename every C symbol of the prefix to the keyed name (prefix_work, prefix_n_in, ...)
    renamed = re.sub(rf"\b{re.escape(prefix)}(?=\b|_)", name, source)
    _store(library, build_shared({f"{name}.c": renamed}, cc, flags=flags))
    return CachedFunction(ca.external(name, str(library)), library, cache_hit=False,
                          compile_s=time.perf_counter() - t0)
