"""Folder locks: one process at a time trains, resumes or predicts in a run folder, or fetches
into a dataset root.

The lock is an advisory ``fcntl.flock`` on ``<folder>/.lock``, which holds the owner's pid while it is
held and is removed when it is released, whether the work succeeded or failed. The kernel drops the
flock when the process ends, however it ends (``kill -9`` included), so a lock file left by a killed
process never blocks anyone. Nested use in one process (``train`` predicting its own test split) is
re-entrant.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from vibench.errors import VibenchError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: runs are not locked
    fcntl = None  # type: ignore[assignment]

LOCK_NAME = ".lock"
RUN_HINT = "(a vibench train, a resumed training or predict); wait for it to finish or use another `out`"

_held: dict[str, list[int]] = {}  # resolved folder -> [fd, depth]


class RunLockedError(VibenchError):
    """Another process holds the run folder."""


def holder_pid(folder: str | Path) -> int | None:
    """The pid written by the process that holds (or last held) the lock, if any."""
    try:
        text = (Path(folder) / LOCK_NAME).read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError):
        return None
    return int(text) if text.isdigit() else None


@contextlib.contextmanager
def run_lock(
    folder: str | Path,
    what: str = "run folder",
    hint: str = RUN_HINT,
) -> Iterator[None]:
    """Hold the lock of ``folder`` (which must exist) for the ``with`` block, or raise
    :class:`RunLockedError` naming the holder's pid at once (no waiting); ``hint`` follows it."""
    folder = Path(folder)
    key = str(folder.resolve())
    if key in _held:
        _held[key][1] += 1
        try:
            yield
        finally:
            _held[key][1] -= 1
        return
    if fcntl is None:
        yield
        return
    path = folder / LOCK_NAME
    fd = _acquire(path, folder, what, hint)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode("ascii"))
        _held[key] = [fd, 1]
        yield
    finally:
        _held.pop(key, None)
        with contextlib.suppress(OSError):
            os.unlink(path)  # still holding the flock: nobody can have taken this file meanwhile
        os.close(fd)  # closing the last descriptor releases the flock


def _acquire(path: Path, folder: Path, what: str, hint: str) -> int:
    """A descriptor of ``path`` holding its flock. A holder removes the file when it releases it,
    so a lock taken on a file that was meanwhile removed (or replaced) is retried on the new one."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            pid = holder_pid(folder)
            who = f"process {pid}" if pid else "another process"
            raise RunLockedError(f"{folder}: this {what} is in use by {who} {hint}") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)
