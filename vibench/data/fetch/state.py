"""vibench's own state in a dataset root, ``<root>/.vibench-fetch/``: ``downloads/`` (parts, verified
files, ``.bad`` ones) and ``staging/`` (archives unpacked before they are placed).

These are folders vibench made, and vibench writes into them, unpacks into them and deletes them:
a link planted there (``staging`` pointing at another folder) would send those writes and deletions
elsewhere. :func:`check_state` refuses a fetch, before anything is written, where a link (or a file
where a folder belongs) stands in them; :func:`clear` deletes one of them, refusing a link rather
than failing silently on it as ``shutil.rmtree(..., ignore_errors=True)`` does.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from vibench.data.fetch.plan import WORK
from vibench.errors import VibenchError
from vibench.terminal.untrusted import quoted


class StateFolderError(VibenchError):
    """A path of vibench's own state in a root is a link, or not the kind of thing vibench made."""


def _refuse(path: Path, what: str) -> StateFolderError:
    return StateFolderError(
        f"{path}: {what}, not what vibench made there (it keeps its downloads and unpacking in "
        f"{path.parent if path.name != WORK else path}); nothing was written through it: move it "
        "away, then fetch again"
    )


def _own(path: Path, folder: bool) -> None:
    if path.is_symlink():
        raise _refuse(path, f"is a link (to {quoted(os.readlink(path))})")
    if folder and path.exists() and not path.is_dir():
        raise _refuse(path, "is a file where a folder belongs")


def _entries(folder: Path) -> Iterator[Path]:
    return folder.iterdir() if folder.is_dir() and not folder.is_symlink() else iter(())


def check_state(root: Path) -> None:
    """Refuse (one line naming it) a link anywhere in ``<root>/.vibench-fetch/`` down to the files
    of ``downloads/<sequence>/`` and the folders of ``staging/``, or a file where a folder belongs."""
    work = root / WORK
    _own(work, folder=True)
    downloads, staging = work / "downloads", work / "staging"
    for path in (downloads, staging):
        _own(path, folder=True)
    for entry in _entries(downloads):
        _own(entry, folder=False)
        for inner in _entries(entry):
            _own(inner, folder=False)
    for entry in _entries(staging):
        _own(entry, folder=True)


def clear(path: Path) -> None:
    """Delete the folder (or file) ``path`` of vibench's state, if there; a link there is refused."""
    _own(path, folder=False)
    if path.is_dir():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)


def prune(folder: Path, stop: Path) -> None:
    """Remove ``folder`` and the parents up to (not including) ``stop`` while they are empty."""
    while folder != stop and folder.is_relative_to(stop) and folder.is_dir() and not any(folder.iterdir()):
        folder.rmdir()
        folder = folder.parent


def tidy(root: Path) -> None:
    """Remove the state folders left empty (a sequence's downloads, all used; staging; the state
    folder itself), so that a fetch that placed or refused everything leaves no trace of them."""
    work = root / WORK
    downloads = work / "downloads"
    for folder in list(_entries(downloads)):
        if folder.is_dir() and not folder.is_symlink():
            prune(folder, downloads)
    for folder in (work / "staging", downloads):
        if folder.is_dir() and not folder.is_symlink():
            prune(folder, root)
