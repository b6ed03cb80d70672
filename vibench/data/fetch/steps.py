"""``vibench data fetch``: a dataset's published files, downloaded, verified, unpacked, in place.

Per sequence (the files of its ``download:`` entry, :mod:`vibench.data.fetch.sources`):

1. each file is downloaded to ``<root>/.vibench-fetch/downloads/<sequence>/<name>`` (a bundle
   to ``downloads/<name>``) through a ``.part``
   (resumed with HTTP Range after an interruption, :mod:`vibench.data.fetch.download`), and checked
   against the registry's sha256/md5, else the publisher's ``<file>.md5``, else the sha256
   recorded when this root first fetched it; with none of these, its sha256 is recorded once
   the sequence is in place (trust on first use) and the output says so;
2. archives are checked member by member and unpacked into ``<root>/.vibench-fetch/staging/``
   (:mod:`vibench.data.fetch.unpack`), other files copied there; the staged sequence is checked whole
   there (its ground truth and streams readable, the images it lists present: what ``vibench data
   check`` needs), before anything is placed or recorded;
3. the staged folders are renamed into place, the one holding the ground truth last, so the
   loader (whose presence test is the ground-truth file) sees a sequence only once it is whole;
   then the archives are deleted (``keep_archives`` keeps them) and ``vibench-fetch.json`` in the
   root records every file's URL, size, sha256 and how it was verified.

A file refused after its download (an unsafe or corrupted archive, an error page, a sequence that
is not whole) is moved aside to ``<name>.bad`` and never used again, and its staging is deleted:
the root is left as it was, and the same command with a good source goes on from there. The state
folders under ``.vibench-fetch/`` are checked to be vibench's own (:mod:`vibench.data.fetch.state`)
before anything is written. A host that cannot be reached (no name, a refused connection, no
route: :class:`~vibench.data.fetch.download.UnreachableError`) stops the fetch at once, not retried,
with one line naming the host and how to fetch the sequences left from a local copy (`mirror`).
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from vibench.data.fetch.download import TIMEOUT_S, UnreachableError, ensure_space
from vibench.data.fetch.plan import (
    WORK,
    FilePlan,
    SequencePlan,
    is_zip,
    plan,
    read_record,
    spec_of,
    write_record,
)
from vibench.data.fetch.source_record import discard, set_aside
from vibench.data.fetch.state import check_state, clear, prune, tidy
from vibench.data.fetch.transfers import download_file, download_member, progress_of, take_out
from vibench.data.fetch.unpack import RefusedArchiveError
from vibench.errors import VibenchError

__all__ = ["fetch", "plan"]

Say = Callable[[str], None]


def _targets(files: list[FilePlan]) -> list[str]:
    """The folders under the root that a sequence's files go to, in registry order."""
    return list(dict.fromkeys(f.file.into for f in files))


def fetch(
    loader: Any,
    plans: list[SequencePlan],
    *,
    keep_archives: bool = False,
    say: Say = print,
    bar: Callable[[str, int | None], Any] | None = None,
    retries: int = 3,
    timeout_s: float = TIMEOUT_S,
) -> list[str]:
    """Carry out ``plans`` (see the module docstring); the sequences fetched. ``bar(label,
    total)`` makes a progress object with ``update(done, total)`` and ``close()``; a dropped
    connection, a busy server or a transfer slower than :data:`~vibench.data.fetch.download.MIN_RATE`
    over ``timeout_s`` is tried again ``retries`` times, from where it stopped. One fetch at a
    time writes into a root (a lock; a second one stops at once, naming the first's pid)."""
    from vibench.files.locks import run_lock

    root: Path = loader.config.root
    made = not root.exists()
    root.mkdir(parents=True, exist_ok=True)
    try:
        with run_lock(root, "dataset root", "(another vibench data fetch); wait for it to finish"):
            check_state(root)
            try:
                return _fetch_all(loader, plans, keep_archives, say, bar, retries, timeout_s)
            finally:
                tidy(root)  # what is left is a kept file: a part, a .bad, an archive kept
    finally:
        if made and root.is_dir() and not any(root.iterdir()):
            root.rmdir()  # a refusal leaves the root as it was: here, not there


def _fetch_all(
    loader: Any,
    plans: list[SequencePlan],
    keep_archives: bool,
    say: Say,
    bar: Any,
    retries: int,
    timeout_s: float,
) -> list[str]:
    root: Path = loader.config.root
    pending = {fp.download: fp.remaining or 0 for p in plans if not p.present for fp in p.files}
    need = sum(pending.values())  # a bundle several sequences share counted once
    if need:
        ensure_space(root, need, f"the download of {sum(not p.present for p in plans)} sequence(s)")
    fetched = []
    for i, sp in enumerate(plans):
        if sp.present:
            say(f"{sp.sequence}: present ({loader.groundtruth_file(sp.sequence)}); not fetched again")
            continue
        try:
            _fetch_sequence(loader, sp, keep_archives, say, bar, retries, timeout_s)
        except UnreachableError as exc:
            left = [p.sequence for p in plans[i:] if not p.present]
            which = "" if set(left) == set(spec_of(loader).files) else f" -s {','.join(left)}"
            raise VibenchError(
                f"{exc}; no network, or the host is down? fetch from a local copy: vibench data fetch "
                f"{loader.config.name}{which} `mirror=DIR` (a folder or a URL with the published files)"
            ) from None
        fetched.append(sp.sequence)
    if fetched and not keep_archives:
        for path in pending:  # bundles: once every sequence they hold for this fetch is in place
            discard(path)
        clear(root / WORK / "staging")
    return fetched


def _fetch_sequence(
    loader: Any,
    sp: SequencePlan,
    keep_archives: bool,
    say: Say,
    bar: Any,
    retries: int = 3,
    timeout_s: float = TIMEOUT_S,
) -> None:
    """Download, verify, stage and place one sequence (see the module docstring)."""
    root: Path = loader.config.root
    record = read_record(root)
    placed = record["sequences"].get(sp.sequence, {}).get("placed", [])
    done = {t for t in placed if (root / t).exists()}  # placed by an interrupted fetch
    for target in _targets(sp.files):
        if (root / target).exists() and target not in done:
            raise VibenchError(
                f"{root / target} exists but does not hold a complete '{sp.sequence}' (its ground "
                "truth is missing); move it away or delete it, then fetch again"
            )
    fresh: dict[str, dict[str, Any]] = {}  # record entries, written once the sequence is in place
    staging = root / WORK / "staging" / sp.sequence
    try:
        for fp in sp.files:
            if fp.ranged:
                if not fp.archive.exists():
                    key, entry = download_member(fp, say, bar, retries, timeout_s)
                    fresh[key] = entry
                continue
            key, entry = download_file(fp, say, bar, retries, timeout_s)
            fresh[key] = entry
            if fp.bundle is not None and is_zip(fp.bundle) and not fp.archive.exists():
                take_out(fp, say)
        _stage(sp, staging, done, say, bar)
        if not done:  # (an interrupted placement had passed this check before its first rename)
            _check_whole(loader, sp, staging)
    except (RefusedError, RefusedArchiveError) as exc:
        clear(staging)  # nothing of a refused sequence outlives the command
        prune(staging.parent, root)
        files = exc.files if isinstance(exc, RefusedError) else [Path(exc.path)]
        raise VibenchError(f"{exc}; {_set_aside(files)}{_next(loader, sp)}") from None
    except BaseException:
        clear(staging)
        prune(staging.parent, root)
        raise
    _place(loader, sp, staging, done, record, fresh)
    for fp in sp.files:
        for path in {fp.download, fp.archive}:
            discard(path.with_name(path.name + ".bad"))  # a refused copy, now replaced by a good one
        if not keep_archives:
            discard(fp.archive)  # a bundle stays until the end of the fetch
    say(f"{sp.sequence}: in place ({', '.join(str(root / t) for t in _targets(sp.files))})")


class RefusedError(VibenchError):
    """Files of a sequence refused after their download (``files``: the ones to set aside)."""

    def __init__(self, message: str, files: list[Path]) -> None:
        super().__init__(message)
        self.files = files


def _set_aside(files: list[Path]) -> str:
    """Move the refused ``files`` to ``.bad``; the words saying so."""
    moved = [set_aside(path, path) for path in dict.fromkeys(files) if path.exists()]
    if not moved:
        return ""
    return f"set aside as {', '.join(str(p) for p in moved)}, never used again; "


def _next(loader: Any, sp: SequencePlan) -> str:
    return (
        f"nothing placed or recorded; next: vibench data fetch {loader.config.name} -s {sp.sequence} "
        "(it downloads the file again), with `mirror=URL_OR_DIR` for another copy"
    )


def _stage(sp: SequencePlan, staging: Path, done: set[str], say: Say, bar: Any) -> None:
    """Unpack (or copy) each verified file into ``staging``, mirroring the root's folders."""
    from vibench.data.fetch.unpack import unpack

    clear(staging)  # what an interrupted unpack left
    for fp in sp.files:
        if fp.file.into in done:
            continue
        dest = staging / fp.file.into
        in_tar = fp.bundle is not None and not is_zip(fp.bundle)  # a folder of a tar holding many
        if in_tar or fp.file.is_archive:
            with progress_of(bar, f"unpacking {fp.file.path if in_tar else fp.file.name}", None) as progress:
                n = unpack(
                    fp.download if in_tar else fp.archive,
                    dest,
                    fp.file.strip,
                    progress,
                    only=fp.file.path if in_tar else None,
                )
            say(
                f"{fp.file.path}: {n} files unpacked from {fp.bundle.name}"
                if in_tar and fp.bundle
                else f"{fp.file.name}: {n} files unpacked"
            )
        else:
            dest.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(fp.archive, dest / fp.file.name)


def _unpacked(fp: FilePlan) -> Path:
    """The file of ``fp`` that was unpacked (or copied) into staging."""
    in_tar = fp.bundle is not None and not is_zip(fp.bundle)
    return fp.download if in_tar else fp.archive


def _check_whole(loader: Any, sp: SequencePlan, staging: Path) -> None:
    """Refuse a staged sequence that is not whole: a target folder its files left empty, no
    ground truth, or what ``vibench data check`` needs to read it (its streams, the images it
    lists) missing or unreadable -- checked by the loader itself, on a copy of the dataset's
    configuration rooted at ``staging``."""
    import dataclasses

    from vibench.data.check import check_sequence

    root: Path = loader.config.root
    problems = [f"nothing for {root / t}" for t in _targets(sp.files) if not (staging / t).exists()]
    staged = type(loader)(dataclasses.replace(loader.config, root=staging))
    report = check_sequence(staged, sp.sequence, whole_only=True)
    problems += [e.replace(str(staging), str(root)) for e in report.errors]
    if not problems:
        return
    gt = Path(staged.groundtruth_file(sp.sequence))
    files = [_unpacked(fp) for fp in sp.files if gt.is_relative_to(staging / fp.file.into)]
    names = ", ".join(dict.fromkeys(_unpacked(fp).name for fp in sp.files))
    raise RefusedError(
        f"{sp.sequence}: {names} unpacked, but the sequence is not whole ({'; '.join(problems)}: "
        "a partial copy, or the registry's 'into' and 'strip' do not match the archive)",
        files or [_unpacked(fp) for fp in sp.files],
    )


def _place(
    loader: Any,
    sp: SequencePlan,
    staging: Path,
    done: set[str],
    record: dict[str, Any],
    fresh: dict[str, dict[str, Any]],
) -> None:
    """Rename the staged folders into the root, the one holding the ground truth last (the
    loader's presence test), recording each; then check the sequence is present, and record its
    files' checksums (``fresh``)."""
    root: Path = loader.config.root
    gt = Path(loader.groundtruth_file(sp.sequence)).resolve()
    targets = [t for t in _targets(sp.files) if t not in done]
    targets.sort(key=lambda t: gt.is_relative_to((root / t).resolve()))
    entry = record["sequences"].setdefault(sp.sequence, {"placed": []})
    for target in targets:
        src = staging / target
        if not src.exists():
            raise VibenchError(f"{sp.sequence}: the published files hold nothing for {target}")
        (root / target).parent.mkdir(parents=True, exist_ok=True)
        entry["placed"] = sorted({*entry.get("placed", []), target})
        write_record(root, record)  # before the rename: an interrupt between them leaves a known folder
        src.replace(root / target)
    if not loader.is_present(sp.sequence):
        raise VibenchError(
            f"{sp.sequence}: unpacked into {root}, but {gt} is not there: the archive does not have "
            "the layout the registry says (check its 'into' and 'strip')"
        )
    record["files"].update(fresh)
    entry["files"] = [fp.file.name for fp in sp.files]
    entry["fetched"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    write_record(root, record)
