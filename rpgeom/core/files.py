"""The one way rpgeom writes a file: whole or not at all.

Every file rpgeom writes (results, figures, generated C, compiled libraries, cache
digests) goes through :func:`atomic_write` or :func:`atomic_write_all`: the data is
written to a temporary file in the target's directory, flushed to disk, given the
permissions an ordinary ``open(path, "w")`` would give (``0o666`` less the process
umask, or the mode asked for), and renamed over the target with :func:`os.replace`, so a
reader (or a concurrent rpgeom process) sees the old file or the new one, never half of
one. A target that is a symbolic link, a directory or another non-regular file is never
replaced or followed: that is an :class:`OutputPathError` naming it.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

__all__ = ["OutputPathError", "atomic_write", "atomic_write_all", "check_output_path",
           "check_output_dir", "umask"]

#: What can be written: bytes, text (UTF-8), or a callable that writes to a binary handle
#: (for writers that stream, e.g. ``fig.savefig`` or ``numpy.savetxt``).
Content = bytes | str | Callable[[IO[bytes]], None]


class OutputPathError(ValueError):
    """An output path rpgeom refuses to write (names the path and the reason)."""


def umask() -> int:
    """The process umask, read without changing it where the platform allows."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    old = os.umask(0o022)  # no read-only query elsewhere: set and restore at once
    os.umask(old)
    return old


def check_output_path(path: str | os.PathLike[str]) -> Path:
    """The absolute target path, or :class:`OutputPathError` if it cannot be written safely.

    Refused: an empty path; a target that exists and is a symbolic link or not a regular
    file; a parent that is missing or is not a directory.
    """
    raw = os.fspath(path)
    if not raw:
        raise OutputPathError("empty output path")
    target = Path(os.path.abspath(raw))
    if target.is_symlink():
        raise OutputPathError(f"{raw}: is a symbolic link; rpgeom does not write through links")
    if target.exists() and not target.is_file():
        raise OutputPathError(f"{raw}: exists and is not a regular file")
    parent = target.parent
    if not parent.exists():
        raise OutputPathError(f"{raw}: directory {parent} does not exist")
    if not parent.is_dir():
        raise OutputPathError(f"{raw}: {parent} is not a directory")
    return target


def _name_max(directory: Path) -> int:
    try:
        return os.pathconf(directory, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):  # no pathconf (Windows) or no answer
        return 255


def check_output_dir(path: str | os.PathLike[str], names: Sequence[str] = ()) -> Path:
    """The absolute directory ``path`` that a run will write ``names`` into, checked before
    the run starts: so a refusal costs nothing and nothing is created.

    Refused (:class:`OutputPathError`): an empty path or a symbolic link; an existing
    non-directory; a component longer than the file system allows (``NAME_MAX``, 255 on
    Linux) or a path longer than ``PATH_MAX``; a directory (or, if it does not exist yet,
    its nearest existing ancestor, where it will be created) that this process cannot
    write; a file of ``names`` that exists and is a symbolic link or not a regular file.
    """
    raw = os.fspath(path)
    if not raw:
        raise OutputPathError("empty output directory")
    target = Path(os.path.abspath(raw))
    raw = raw if len(raw) <= 80 else raw[:77] + "..."  # as shown in the messages
    if target.is_symlink():
        raise OutputPathError(f"{raw}: is a symbolic link; rpgeom does not write through links")
    if target.exists() and not target.is_dir():
        raise OutputPathError(f"{raw}: exists and is not a directory")
    existing = target
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise OutputPathError(f"{raw}: {existing} is not a directory")
    longest = max([target / n for n in names] or [target], key=lambda p: len(str(p)))
    for part in longest.relative_to(existing).parts:
        if len(os.fsencode(part)) > _name_max(existing):
            shown = part if len(part) <= 40 else part[:37] + "..."
            raise OutputPathError(f"{raw}: the name {shown!r} has {len(os.fsencode(part))} "
                                  f"bytes (the file system allows {_name_max(existing)})")
    if len(os.fsencode(str(longest))) >= os.pathconf(existing, "PC_PATH_MAX"):
        raise OutputPathError(f"{raw}: the path is longer than the file system allows")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputPathError(f"{raw}: {existing} is not writable")
    for name in names:
        if target.exists():
            check_output_path(target / name)
    return target


def _write_temp(target: Path, content: Content, mode: int) -> Path:
    fd, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    tmp = Path(name)
    try:
        with os.fdopen(fd, "wb") as fh:
            if isinstance(content, str):
                fh.write(content.encode("utf-8"))
            elif isinstance(content, (bytes, bytearray, memoryview)):
                fh.write(content)
            else:
                content(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return tmp


def atomic_write_all(files: Mapping[Any, Content], *,
                     mode: int | None = None) -> list[Path]:
    """Write several files, each atomically; the renames happen only once all are written.

    Parameters
    ----------
    files : mapping path -> content
        Content is bytes, text (written as UTF-8) or a callable ``write(handle)``.
    mode : int, optional
        Permission bits of the new files; default ``0o666 & ~umask`` (what ``open`` gives).

    Returns
    -------
    list of Path
        The absolute paths written, in the order given.
    """
    bits = (0o666 & ~umask()) if mode is None else mode
    targets = [check_output_path(p) for p in files]
    temps: list[Path] = []
    try:
        for target, content in zip(targets, files.values(), strict=True):
            temps.append(_write_temp(target, content, bits))
        for tmp, target in zip(temps, targets, strict=True):
            os.replace(tmp, target)
    finally:
        for tmp in temps:
            tmp.unlink(missing_ok=True)
    return targets


def atomic_write(path: str | os.PathLike[str], content: Content, *,
                 mode: int | None = None) -> Path:
    """Write one file atomically (see :func:`atomic_write_all`); returns its absolute path."""
    return atomic_write_all({path: content}, mode=mode)[0]
