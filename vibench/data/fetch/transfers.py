"""The transfers of ``vibench data fetch``: a file (or a bundle) downloaded and verified, a file
taken out of a local bundle zip, a file fetched alone out of a remote one by byte ranges, the
publisher's ``.md5``. Each returns the record entry the fetch writes once the sequence is in
place (a first-use sha256 is only trusted once its file unpacked)."""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Callable, Iterator
from typing import Any

from vibench.data.fetch.download import (
    TIMEOUT_S,
    NotFoundError,
    download,
    ensure_space,
    open_url,
    read_upto,
    size_text,
    with_retries,
)
from vibench.data.fetch.plan import RECORD, FilePlan
from vibench.errors import VibenchError
from vibench.terminal.untrusted import printable

Say = Callable[[str], None]


def _recorded_hint(fp: FilePlan) -> str:
    return (
        f"the sha256 recorded at its first fetch (in {fp.root / RECORD}: if the publisher changed the "
        f"file, delete its entry '{fp.key}' there)"
    )


def publisher_md5(url: str, say: Say, retries: int = 3, timeout_s: float = TIMEOUT_S) -> str | None:
    """The md5 in the publisher's ``<url>.md5`` (``<hex>  <name>``); None only where there is no
    such file (HTTP 404, or no file beside a local copy); other failures are errors."""
    import re

    try:
        resp = with_retries(lambda: open_url(url + ".md5", timeout_s=timeout_s), retries, on_retry=say)
    except NotFoundError:
        say(f"no {url.rsplit('/', 1)[-1]}.md5 beside it; its sha256 is recorded instead (trust on first use)")
        return None
    with resp:
        text = read_upto(resp, 4096, f"{url}.md5", timeout_s).decode("ascii", "replace")
    m = re.search(r"\b[0-9a-fA-F]{32}\b", text)
    if m is None:
        raise VibenchError(f"{url}.md5: holds no md5 (32 hex digits)")
    return m.group(0).lower()


@contextlib.contextmanager
def progress_of(
    bar: Any, label: str, total: int | None
) -> Iterator[Callable[[int, int | None], None] | None]:
    """The ``update`` of a progress bar from ``bar(label, total)`` (None without one), closed after."""
    shown = bar(label, total) if bar else None
    try:
        yield shown.update if shown is not None else None
    finally:
        if shown is not None:
            shown.close()


def take_out(fp: FilePlan, say: Say) -> None:
    """Copy ``fp``'s file out of its (verified) bundle zip; zipfile checks the member's CRC."""
    import zipfile

    from vibench.data.fetch.unpack import RefusedArchiveError

    path = fp.file.path.strip("/")
    part = fp.archive.with_name(fp.archive.name + ".part")
    try:
        with zipfile.ZipFile(fp.download) as zf:
            names = zf.namelist()
            member = (
                path if path in names else next((n for n in names if n.endswith("/" + fp.file.name)), None)
            )
            if member is None:
                raise RefusedArchiveError(fp.download, f"holds no {path} (nor any */{fp.file.name})")
            ensure_space(
                fp.archive.parent, zf.getinfo(member).file_size, f"{fp.file.name} from {fp.download.name}"
            )
            fp.archive.parent.mkdir(parents=True, exist_ok=True)
            with zf.open(member) as src, open(part, "wb") as out:
                shutil.copyfileobj(src, out, 1 << 20)
    except (zipfile.BadZipFile, RuntimeError, NotImplementedError) as exc:  # a CRC, a password, a method
        part.unlink(missing_ok=True)
        raise RefusedArchiveError(fp.download, f"is corrupted ({printable(exc)}); nothing unpacked") from None
    part.replace(fp.archive)
    say(f"{fp.file.name}: taken out of {fp.download.name} (CRC checked)")


def download_file(
    fp: FilePlan, say: Say, bar: Any, retries: int = 3, timeout_s: float = TIMEOUT_S
) -> tuple[str, dict[str, Any]]:
    f = fp.file
    name = fp.download.name
    md5 = fp.md5
    if md5 is None and fp.sha256 is None and f.md5_file:
        md5 = publisher_md5(fp.url, say, retries, timeout_s)
    have = "" if not fp.on_disk else f" ({size_text(fp.on_disk)} already on disk)"
    held = "" if fp.bundle is None else f", which holds {f.name}"
    sized = "" if fp.size is None else f" ({size_text(fp.size)})"
    say(f"fetching {name}{sized}{held} from {fp.url}{have}")
    # where the expected checksum comes from: its words in an error, and once it matched
    if fp.sha256 is not None and fp.sha256 == (fp.bundle or f).sha256:
        expected_from, how = "its registry entry", "sha256 matches the registry"
    elif fp.sha256 is not None:
        expected_from, how = _recorded_hint(fp), "sha256 matches the one recorded at the first fetch"
    elif fp.md5 is not None:
        expected_from, how = "its registry entry", "md5 matches the registry"
    elif md5 is not None:
        expected_from, how = "the publisher's .md5 file", "md5 matches the publisher's .md5 file"
    else:
        expected_from, how = "its registry entry", ""
    with progress_of(bar, name, fp.size) as progress:
        got = download(
            fp.url,
            fp.download,
            size=fp.size,
            sha256=fp.sha256,
            md5=md5,
            progress=progress,
            expected_from=expected_from,
            retries=retries,
            on_retry=say,
            timeout_s=timeout_s,
        )
    if not how:
        how = "no published checksum: sha256 recorded (trust on first use)"
        say(
            f"{name}: no published checksum; its sha256 {got.sha256[:16]}... is recorded in "
            f"{fp.root / RECORD} once unpacked, and later fetches are checked against it (trust on first use)"
        )
    else:
        say(f"{name}: {size_text(got.size)}, {how}")
    entry = {
        "url": fp.url,
        "size": got.size,
        "sha256": got.sha256,
        "verified": how,
        **({"md5": md5} if md5 else {}),
    }
    return fp.key, entry


def download_member(
    fp: FilePlan, say: Say, bar: Any, retries: int = 3, timeout_s: float = TIMEOUT_S
) -> tuple[str, dict[str, Any]]:
    """Fetch only ``fp``'s bytes out of its remote zip bundle, then check their CRC-32."""
    from vibench.data.fetch.remote_zip import extract, find_member
    from vibench.data.fetch.source_record import side

    assert fp.bundle is not None
    member = find_member(fp.url, fp.file.path, timeout_s)
    have = "" if not fp.on_disk else f" ({size_text(fp.on_disk)} already on disk)"
    say(
        f"fetching {fp.file.name} ({size_text(member.compress_size)}) out of {fp.bundle.name} at {fp.url}"
        f"{have}: byte ranges, not the whole {size_text(fp.bundle.size) if fp.bundle.size else 'archive'}"
    )
    with progress_of(bar, fp.file.name, member.compress_size) as progress:
        download(
            fp.url,
            fp.download,
            span=(member.offset, member.compress_size),
            progress=progress,
            retries=retries,
            on_retry=say,
            timeout_s=timeout_s,
        )
    sha = extract(fp.download, member, fp.archive, fp.sha256, _recorded_hint(fp) if fp.sha256 else "")
    side(fp.download).unlink(missing_ok=True)  # the ranged bytes are the file now, or set aside
    how = f"CRC-32 matches {fp.bundle.name}'s directory"
    if fp.sha256:
        how += "; sha256 matches the one recorded at the first fetch"
    say(f"{fp.file.name}: {size_text(member.file_size)}, {how}")
    if not fp.sha256:
        how += "; sha256 recorded (trust on first use)"
        say(
            f"{fp.file.name}: its sha256 {sha[:16]}... is recorded in {fp.root / RECORD} once unpacked; "
            f"later fetches are checked against it (trust on first use; {fp.bundle.name}'s md5 needs the "
            "whole archive: fetch with `whole_bundles` to check it)"
        )
    return fp.key, {
        "url": fp.url,
        "member": member.name,
        "size": member.file_size,
        "sha256": sha,
        "verified": how,
    }
