"""Safe unpacking of zip and tar archives (``vibench data fetch``).

Every member is checked before anything is written: an absolute name, a ``..`` component, a link
whose target lands outside the folder, a device or a FIFO refuses the whole archive, with one line
naming the archive and the member. Names are joined under the target only after that check, and
files are streamed out member by member (never ``extractall``). ``strip`` drops leading folders
(TUM-VI's tars hold ``dataset-room1_512_16/mav0/...``); macOS resource forks (``__MACOSX/``,
``._*``) are skipped. A corrupted archive (bad CRC, truncated), an encrypted member or one
compressed with a method zipfile cannot undo is an error naming it; the caller unpacks into a
staging folder, so nothing half-unpacked ever stands where the data goes. Every refusal of the
archive itself is a :class:`RefusedArchiveError` (the caller sets such a file aside, never to use it
again); member names are shown through :func:`vibench.terminal.untrusted.quoted`.

The format is decided once, before anything is parsed (:func:`archive_format`): from the name
(``.zip``, ``.tar``, ``.tar.gz``/``.tgz``) and the first bytes (``PK``, gzip's ``1f 8b``, a tar
header's ``ustar`` magic) -- a file of zeros, an error page or a zip named ``.tar`` is refused after
reading 512 bytes, never opened as an (empty) tar.
"""

from __future__ import annotations

import gzip
import os
import re
import shutil
import stat
import tarfile
import zipfile
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

from vibench.data.fetch.download import CHUNK, ensure_space
from vibench.errors import InputFileError
from vibench.terminal.untrusted import printable, quoted

#: zip compression methods zipfile can undo (with the standard library's bz2 and lzma)
ZIP_METHODS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate", zipfile.ZIP_BZIP2: "bzip2"}
ZIP_METHODS[zipfile.ZIP_LZMA] = "lzma"


class RefusedArchiveError(InputFileError):
    """The archive itself is refused: unsafe, corrupted, encrypted, not an archive, or not the
    layout asked for. The file is not worth unpacking again."""


@dataclass(frozen=True)
class Member:
    name: str  # the member's name in the archive
    rel: str  # where it goes under the target (after strip), posix
    kind: str  # "file" | "dir" | "symlink" | "hardlink"
    size: int = 0
    link: str = ""  # a link's target as the archive gives it
    handle: Any = None  # ZipInfo / TarInfo


def _skipped(parts: tuple[str, ...]) -> bool:
    return bool(parts) and (parts[0] == "__MACOSX" or parts[-1].startswith("._") or parts[-1] == ".DS_Store")


def _relative(archive: Path, name: str, strip: int, is_dir: bool) -> str | None:
    """The member's place under the target, or None to skip it; unsafe names raise."""
    text = name.replace("\\", "/")
    if text.startswith("/") or re.match(r"^[A-Za-z]:", text):
        raise RefusedArchiveError(
            archive, f"member {quoted(name)} has an absolute path; refused, nothing unpacked"
        )
    parts = tuple(p for p in PurePosixPath(text).parts if p not in ("", "."))
    if ".." in parts:
        raise RefusedArchiveError(
            archive, f"member {quoted(name)} leads out of the folder ('..'); refused, nothing unpacked"
        )
    if _skipped(parts):
        return None
    if len(parts) <= strip:
        if is_dir or not parts:
            return None
        raise RefusedArchiveError(
            archive,
            f"member {quoted(name)} lies above the {strip} folder level(s) to strip; not the expected layout",
        )
    return "/".join(parts[strip:])


def _inside(rel: str, link: str) -> bool:
    """Whether a link at ``rel`` pointing to ``link`` (relative to its folder) stays inside."""
    if link.startswith("/") or re.match(r"^[A-Za-z]:", link):
        return False
    depth = 0
    for part in [*PurePosixPath(rel).parent.parts, *PurePosixPath(link.replace("\\", "/")).parts]:
        if part == "..":
            depth -= 1
            if depth < 0:
                return False
        elif part not in ("", "."):
            depth += 1
    return True


def _zip_members(archive: Path, zf: zipfile.ZipFile, strip: int) -> Iterator[Member]:
    for info in zf.infolist():
        if info.flag_bits & 0x1:
            raise RefusedArchiveError(
                archive,
                f"member {quoted(info.filename)} is encrypted (needs a password); refused, nothing unpacked",
            )
        if info.compress_type not in ZIP_METHODS:
            raise RefusedArchiveError(
                archive,
                f"member {quoted(info.filename)} is compressed with method {info.compress_type}, which "
                f"cannot be undone here (only {', '.join(ZIP_METHODS.values())}); refused, nothing unpacked",
            )
        mode = info.external_attr >> 16
        is_link = stat.S_ISLNK(mode)
        rel = _relative(archive, info.filename, strip, info.is_dir())
        if rel is None:
            continue
        if is_link:
            yield Member(info.filename, rel, "symlink", 0, zf.read(info).decode("utf-8", "replace"), info)
        elif info.is_dir():
            yield Member(info.filename, rel, "dir", 0, "", info)
        else:
            yield Member(info.filename, rel, "file", info.file_size, "", info)


def _tar_members(archive: Path, tf: tarfile.TarFile, strip: int) -> Iterator[Member]:
    for info in tf.getmembers():
        rel = _relative(archive, info.name, strip, info.isdir())
        if rel is None:
            continue
        if info.isdir():
            yield Member(info.name, rel, "dir", 0, "", info)
        elif info.isreg():
            yield Member(info.name, rel, "file", info.size, "", info)
        elif info.issym():
            yield Member(info.name, rel, "symlink", 0, info.linkname, info)
        elif info.islnk():
            yield Member(info.name, rel, "hardlink", 0, info.linkname, info)
        else:
            raise RefusedArchiveError(
                archive, f"member {quoted(info.name)} is a device or FIFO; refused, nothing unpacked"
            )


_MAGIC_NAMES = {"zip": "a zip", "tar": "a tar", "tar.gz": "a gzip-compressed tar"}


def _by_name(name: str) -> str | None:
    name = name.lower()
    if name.endswith(".zip"):
        return "zip"
    if name.endswith((".tar.gz", ".tgz")):
        return "tar.gz"
    return "tar" if name.endswith(".tar") else None


def _by_magic(head: bytes) -> str | None:
    if head[:4] in (b"PK\x03\x04", b"PK\x05\x06"):
        return "zip"
    if head[:2] == b"\x1f\x8b":
        return "tar.gz"
    return "tar" if len(head) == 512 and head[257:262] == b"ustar" else None


def _starts_with(head: bytes) -> str:
    if not head:
        return "it is empty"
    if not head.strip(b"\0"):
        return f"its first {len(head)} bytes are zeros"
    return f"it starts with {quoted(head[:24].decode('latin-1'))}"


def archive_format(archive: Path) -> str:
    """``"zip"``, ``"tar"`` or ``"tar.gz"``: what the name says (where it says it) and the first
    512 bytes show (a gzip stream's first 512 bytes once inflated); anything else is refused."""
    try:
        with open(archive, "rb") as fh:
            head = fh.read(512)
        kind = _by_magic(head)
        if kind == "tar.gz":
            with gzip.open(archive, "rb") as gz:
                inner = gz.read(512)
            if _by_magic(inner) != "tar":
                raise RefusedArchiveError(
                    archive, f"is a gzip stream, but not of a tar ({_starts_with(inner)} once inflated)"
                )
    except (OSError, EOFError, zlib.error) as exc:
        raise RefusedArchiveError(archive, f"is not a readable archive ({printable(exc)})") from None
    named = _by_name(archive.name)
    if kind is None:
        raise RefusedArchiveError(archive, f"is neither a zip nor a tar archive ({_starts_with(head)})")
    if named is not None and (named == "zip") != (kind == "zip"):  # a .tar may be compressed
        raise RefusedArchiveError(archive, f"is named {_MAGIC_NAMES[named]}, but holds {_MAGIC_NAMES[kind]}")
    return kind


def _open(archive: Path, kind: str) -> Any:
    try:
        if kind == "zip":
            return zipfile.ZipFile(archive)
        return tarfile.open(archive, "r:gz" if kind == "tar.gz" else "r:")  # noqa: SIM115 -- closed by the caller
    except (zipfile.BadZipFile, tarfile.TarError, OSError, EOFError, zlib.error) as exc:
        raise RefusedArchiveError(archive, f"is not a readable archive ({printable(exc)})") from None


def _rerooted(rel: str | None, only: str | None) -> str | None:
    """``rel`` below the folder ``only`` of the archive (None: not in it), or ``rel`` itself."""
    if rel is None or only is None:
        return rel
    return rel[len(only) + 1 :] if rel.startswith(only + "/") else None


def scan(archive: Path, strip: int = 0, only: str | None = None) -> list[Member]:
    """The members that would be unpacked (those under the folder ``only``, re-rooted there, when
    given); raises on the first unsafe member of the whole archive."""
    kind = archive_format(archive)
    with _open(archive, kind) as handle:
        return _checked(archive, kind, handle, strip, only.strip("/") if only else None)


def _checked(archive: Path, kind: str, handle: Any, strip: int, only: str | None) -> list[Member]:
    try:
        members = list(
            _zip_members(archive, handle, strip) if kind == "zip" else _tar_members(archive, handle, strip)
        )
    except (zipfile.BadZipFile, tarfile.TarError, EOFError, zlib.error, OSError) as exc:
        raise RefusedArchiveError(archive, f"is corrupted ({printable(exc)}); nothing unpacked") from None
    if only is not None:
        members = [
            Member(m.name, rel, m.kind, m.size, m.link, m.handle)
            for m in members
            if (rel := _rerooted(m.rel, only))
        ]
        if not members:
            raise RefusedArchiveError(
                archive, f"holds nothing under {only}/; not the layout the registry says"
            )
    kinds = {m.rel: m.kind for m in members}
    links = {m.rel for m in members if m.kind == "symlink"}
    for m in members:
        if m.kind == "symlink" and not _inside(m.rel, m.link):
            raise RefusedArchiveError(
                archive,
                f"member {quoted(m.name)} links to {quoted(m.link)}, outside the folder; refused, "
                "nothing unpacked",
            )
        # nothing is written through a link of the archive (links are made last, and checked
        # again once they all exist: a chain of links can point out where each alone does not)
        parts = PurePosixPath(m.rel).parts
        through = next(
            (link for i in range(1, len(parts) + 1) if (link := "/".join(parts[:i])) in links), None
        )
        if through is not None and not (m.kind == "symlink" and through == m.rel):
            raise RefusedArchiveError(
                archive,
                f"member {quoted(m.name)} lies in or replaces the link {quoted(through)}; refused, "
                "nothing unpacked",
            )
        if m.kind == "hardlink":
            try:
                target = _rerooted(_relative(archive, m.link, strip, False), only)
            except InputFileError:
                target = None
            if target is None or kinds.get(target) != "file":
                raise RefusedArchiveError(
                    archive,
                    f"member {quoted(m.name)} links to {quoted(m.link)}, not a file of the archive; refused",
                )
    seen: set[str] = set()
    for m in members:
        if m.rel in seen and m.kind != "dir":
            raise RefusedArchiveError(
                archive, f"member {quoted(m.name)} appears twice; refused, nothing unpacked"
            )
        seen.add(m.rel)
    return members


def unpack(
    archive: Path,
    target: Path,
    strip: int = 0,
    progress: Callable[[int, int], None] | None = None,
    only: str | None = None,
) -> int:
    """Unpack ``archive`` (or its folder ``only``) under ``target`` (created); the number of files
    written. ``progress`` gets (bytes written, bytes in all)."""
    only = only.strip("/") if only else None
    kind = archive_format(archive)  # decided once: scanned and unpacked through one handle
    with _open(archive, kind) as handle:
        members = _checked(archive, kind, handle, strip, only)
        return _write(archive, kind, handle, members, target, strip, only, progress)


def _write(
    archive: Path,
    kind: str,
    handle: Any,
    members: list[Member],
    target: Path,
    strip: int,
    only: str | None,
    progress: Callable[[int, int], None] | None,
) -> int:
    total = sum(m.size for m in members)
    target.mkdir(parents=True, exist_ok=True)
    ensure_space(target, total, f"unpacking {archive.name}")
    done, files = 0, 0
    root = target.resolve()
    made_links: list[Path] = []
    for m in members:
        dest = root / m.rel
        try:
            if m.kind == "dir":
                dest.mkdir(parents=True, exist_ok=True)
                continue
            dest.parent.mkdir(parents=True, exist_ok=True)
            if m.kind == "symlink":
                continue  # made once every file is written
            if m.kind == "hardlink":
                rel = _rerooted(_relative(archive, m.link, strip, False), only)
                shutil.copyfile(root / str(rel), dest, follow_symlinks=False)
                files += 1
                continue
            src = handle.open(m.handle) if kind == "zip" else handle.extractfile(m.handle)
            with src, open(dest, "xb") as out:  # x: never through or over what is there
                for block in iter(lambda: src.read(CHUNK), b""):  # noqa: B023 -- used at once
                    out.write(block)
                    done += len(block)
                    if progress is not None:
                        progress(done, total)
        except (zipfile.BadZipFile, tarfile.TarError, EOFError, zlib.error, gzip.BadGzipFile) as exc:
            raise RefusedArchiveError(
                archive, f"is corrupted at {quoted(m.name)} ({printable(exc)})"
            ) from None
        except (RuntimeError, NotImplementedError) as exc:  # zipfile: a password, a method
            raise RefusedArchiveError(
                archive, f"member {quoted(m.name)} cannot be unpacked ({printable(exc)}); refused"
            ) from None
        except OSError as exc:
            raise InputFileError(
                archive, f"member {quoted(m.name)}: cannot be written ({exc.strerror or exc})"
            ) from None
        files += 1
    for m in members:
        if m.kind == "symlink":
            os.symlink(m.link, root / m.rel)
            made_links.append(root / m.rel)
    for link in made_links:  # a chain of links may lead out where no single one does
        if not Path(os.path.realpath(link)).is_relative_to(root):
            for made in made_links:
                made.unlink(missing_ok=True)
            raise RefusedArchiveError(
                archive,
                f"link {quoted(link.relative_to(root))} leads out of the folder through other links; refused",
            )
    return files
