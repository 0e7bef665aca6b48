"""Atomic file output: write to a temporary file in the same folder, fsync, rename.

A reader (or a resumed run) never sees a half-written file, and a failure such as a
full disk leaves the previous version, or nothing, in place: the temporary file is
removed and a full disk or exhausted quota is reported as :class:`DiskFullError`, a
one-line :class:`OSError` naming the file.
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

__all__ = ["DiskFullError", "atomic_write_bytes", "atomic_write_text", "atomic_write_with"]

#: errno values that mean "the disk (or the user's quota) is full"
DISK_FULL_ERRNOS = frozenset(e for e in (getattr(errno, "ENOSPC", None), getattr(errno, "EDQUOT", None)) if e)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: mode of the files written (mkstemp makes 0600; give them what open() would)
_FILE_MODE = 0o666 & ~_umask()


class DiskFullError(OSError):
    """A write failed because the disk or quota is full; the previous file is intact."""

    def __str__(self) -> str:
        return str(self.strerror)


def _write_file(tmp: str, data: bytes) -> None:
    """Write ``data`` to ``tmp`` (a seam the tests use to simulate a full disk)."""
    with open(tmp, "wb") as fh:
        fh.write(data)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_with(path: str | os.PathLike[str], write: Callable[[str], None]) -> None:
    """Call ``write(tmp_path)`` to produce the file, then rename it onto ``path``."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        _raise_if_disk_full(path, exc)
        raise
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            _raise_if_disk_full(path, exc)
        raise
    _fsync_dir(path.parent)


def _raise_if_disk_full(path: Path, exc: OSError) -> None:
    if isinstance(exc, DiskFullError) or exc.errno not in DISK_FULL_ERRNOS:
        return
    what = "disk quota exceeded" if exc.errno == getattr(errno, "EDQUOT", None) else "no space left on device"
    raise DiskFullError(exc.errno, f"cannot write {path}: {what}; the previous version (if any) is intact") from exc


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    atomic_write_with(path, lambda tmp: _write_file(tmp, data))


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))
