"""Atomic file writes: an interrupted write never leaves a truncated file behind.

The temporary file is created with mode 0666 minus the umask (as ``open`` would), so results on a
shared filesystem are as readable as any other file the user writes. The data is fsync'ed before
the rename and the folder after it, so a crash leaves either the old file or the new one.
``VIBENCH_FSYNC=0`` skips the fsyncs (the renames stay atomic, but a power cut may lose the last
writes): for scratch runs on slow disks, and the test suite, whose folders live for seconds.

A write the system refuses (no space left, a quota, a read-only or forbidden folder) raises
:class:`vibench.errors.OutputFileError` naming the file and the cause, after the temporary file is
removed; the old file stays as it was.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from vibench.errors import OutputFileError

#: Suffix of the temporary files (``.<name>.<random>.tmp``); stale ones are removed on resume.
TMP_SUFFIX = ".tmp"

#: errno values of a write the system refuses: reported as the file's error, not a bare OSError.
REFUSED_WRITES = frozenset(
    getattr(errno, name)
    for name in ("ENOSPC", "EDQUOT", "EROFS", "EACCES", "EPERM", "EFBIG")
    if hasattr(errno, name)
)


def refused_write(exc: BaseException, *own: str | Path) -> OSError | None:
    """The refused write (an ``OSError`` of :data:`REFUSED_WRITES` on no file or one of ``own``)
    behind ``exc``: ``exc`` itself or one it was raised while handling, as torch.save raises a
    ``RuntimeError`` (``inline_container.cc``) when the file's ``write`` fails."""
    names = {str(p) for p in own}
    seen: set[int] = set()
    cause: BaseException | None = exc
    while cause is not None and id(cause) not in seen:
        seen.add(id(cause))
        if (
            isinstance(cause, OSError)
            and cause.errno in REFUSED_WRITES
            and (cause.filename is None or str(cause.filename) in names)
        ):
            return cause
        cause = cause.__cause__ or cause.__context__
    return None


def raise_if_refused(exc: BaseException, path: str | Path, *own: str | Path) -> None:
    """Raise ``<path>: cannot write (No space left on device)`` (:class:`OutputFileError`) when a
    refused write of ``path`` (or of ``own``, its temporary file) is behind ``exc``; else return,
    for the caller to re-raise ``exc``."""
    refused = refused_write(exc, path, *own)
    if refused is not None:
        raise OutputFileError(path, f"cannot write ({refused.strerror or refused})") from None


def durable() -> bool:
    """Whether writes are fsync'ed (``VIBENCH_FSYNC`` is not ``0``)."""
    return os.environ.get("VIBENCH_FSYNC", "1").strip() != "0"


def fsync_dir(folder: str | Path) -> None:
    """Make a rename or unlink in ``folder`` durable (best effort where folders cannot be opened)."""
    if not durable():
        return
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _temp_name(path: Path) -> Path:
    return path.parent / f".{path.name}.{secrets.token_hex(4)}{TMP_SUFFIX}"


def _create_temp(path: Path) -> tuple[int, Path]:
    while True:
        tmp = _temp_name(path)
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue


def _drop_temp(tmp: Path, path: Path, exc: BaseException) -> None:
    """Remove the temporary file of a failed write; a refused write is raised as ``path``'s error."""
    tmp.unlink(missing_ok=True)
    raise_if_refused(exc, path, tmp)


def _replace(tmp: Path, path: Path) -> None:
    """Rename the finished temporary file over ``path`` and make the rename durable."""
    try:
        os.replace(tmp, path)
    except BaseException as exc:
        _drop_temp(tmp, path, exc)
        raise
    fsync_dir(path.parent)


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; on success fsync it and rename it over ``path``."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = _create_temp(path)
    except OSError as exc:  # the folder or the temporary file cannot be made: whatever it names
        raise_if_refused(exc, path, exc.filename or path)
        raise
    try:
        if "b" in mode:
            fh = os.fdopen(fd, mode)
        else:
            fh = os.fdopen(fd, mode, encoding="utf-8", newline="\n")
        with fh:
            yield fh
            fh.flush()
            if durable():
                os.fsync(fh.fileno())
    except BaseException as exc:
        _drop_temp(tmp, path, exc)
        raise
    _replace(tmp, path)


def write_text_atomic(path: str | Path, text: str) -> None:
    with atomic_open(path, "w") as fh:
        fh.write(text)


def link_atomic(source: str | Path, path: str | Path) -> bool:
    """Make ``path`` a hard link of ``source`` (a link beside it, renamed over it), so a second copy
    of a large file costs no space; False where the filesystem has no hard links (the caller then
    writes the copy). Only for files that are replaced by rename (:func:`atomic_open`), never
    written in place: replacing ``source`` later leaves ``path`` as it was."""
    path = Path(path)
    tmp = _temp_name(path)
    try:
        os.link(source, tmp)
    except OSError:
        return False
    _replace(tmp, path)
    return True
