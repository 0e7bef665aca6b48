"""The advisory write lock of a run folder (``DIR/.lock``), held by :class:`~.run_folder.RunFolder`
and by a sweep while it writes."""

from __future__ import annotations

import errno
import fcntl
import os
from pathlib import Path
from typing import Any

__all__ = ["LOCK_FILE", "FolderLock", "RunFolderError"]

LOCK_FILE = ".lock"


class RunFolderError(ValueError):
    """A run folder cannot be used (missing or malformed files, in use, not writable): bad input, exit 2."""


class FolderLock:
    """The advisory write lock of a run folder: ``fcntl.flock`` on ``DIR/.lock``, which holds the
    writer's pid.  The OS releases it when the process ends, however it ends (a SIGKILLed run
    never blocks its resume).  Re-entrant within a process; a second process gets
    :class:`RunFolderError` ``DIR is in use by process N``.  Use as a context manager."""

    _held: dict[Path, list[Any]] = {}  # resolved folder -> [fd, depth]

    def __init__(self, out: str | Path) -> None:
        self.out = Path(out)

    def __enter__(self) -> FolderLock:
        key = self.out.absolute()
        if key in self._held:
            self._held[key][1] += 1
            return self
        self.out.mkdir(parents=True, exist_ok=True)
        path = self.out / LOCK_FILE
        while True:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise
                try:
                    pid = path.read_text(encoding="utf-8").strip() or "?"
                except (OSError, ValueError):
                    pid = "?"
                raise RunFolderError(
                    f"--out = {str(self.out)!r}: {self.out} is in use by process {pid}; allowed is a folder "
                    "no other run is writing (wait for it, or stop it and --resume)"
                ) from None
            try:  # the file may have been removed by its last holder meanwhile: lock the one in place
                if os.stat(path).st_ino == os.fstat(fd).st_ino:
                    break
            except FileNotFoundError:
                pass
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._held[key] = [fd, 1]
        return self

    def __exit__(self, *exc: object) -> None:
        key = self.out.absolute()
        entry = self._held.get(key)
        if entry is None:
            return
        entry[1] -= 1
        if entry[1] == 0:
            del self._held[key]
            try:
                (self.out / LOCK_FILE).unlink()  # while still holding it; a killed run leaves it (harmless)
            except OSError:
                pass
            os.close(entry[0])  # releases the flock
