"""Resumable, verified downloads: the transfer under ``vibench data fetch`` (issue: real datasets
in one command).

:func:`download` fetches a URL (``http``, ``https`` or ``file``) into ``dest`` through
``dest.part``: an interrupted transfer leaves its bytes there, and the next call asks the server
for the rest (HTTP ``Range: bytes=N-``; a server that answers 200 instead of 206 sends the whole
file again, and the part restarts). Only a complete file whose size and checksum (sha256, or the
publisher's md5 where that is all there is) match is renamed to ``dest``; one that does not is
moved aside to ``dest.bad`` -- never used, never unpacked -- and the error names it. Without a
known checksum, the file's sha256 is returned for the caller to record (trust on first use).

Beside the part (and then beside the file) ``<name>.json`` records where its bytes came from (the
URL, the byte span, the version the server named): a part of another source (another ``--from``,
another URL) is started afresh, never resumed, and a complete file without a checksum to check is
only reused for the source it came from. A transfer slower than ``MIN_RATE`` over a window
(``timeout_s``, also each read's socket timeout) stops, keeping its part, as a dropped connection
does; reads take what has arrived (``read1``) rather than waiting to fill a block. Without a
length from the server or the registry, no more than the free space is written. A host that
cannot be reached at all (no name, a refused connection, no route) is :class:`UnreachableError`
and is not tried again (see :func:`_unreachable`).

Standard library only (urllib, hashlib); no third-party transfer code runs here.
"""

from __future__ import annotations

import errno
import hashlib
import http.client
import os
import re
import shutil
import socket
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vibench.errors import InputFileError, VibenchError
from vibench.terminal.untrusted import printable

CHUNK = 1 << 20  # bytes per read
TIMEOUT_S = 60.0  # the default window of the rate check, and each read's socket timeout
MIN_RATE = 1000  # bytes per second, over a window: a transfer slower than this is stopped
SPACE_MARGIN = 64 << 20  # bytes kept free beyond what a transfer or an unpack needs


def size_text(n: float) -> str:
    """``812 B``, ``3.4 MB``, ``1.62 GB`` (decimal units, as publishers list sizes)."""
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.{2 if unit == 'GB' else 1}f} {unit}"
    return f"{int(n)} B"


def free_bytes(folder: Path) -> int:
    """The free bytes of the file system ``folder`` is (or will be) on."""
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    return int(shutil.disk_usage(probe).free)


def ensure_space(folder: Path, need: int, what: str) -> None:
    """Refuse, before writing, when ``folder``'s file system has less than ``need`` bytes (plus
    a margin) free: a full disk is found before a transfer or an unpack, not in the middle."""
    free = free_bytes(folder)
    if free < need + SPACE_MARGIN:
        raise VibenchError(
            f"{folder}: not enough free space for {what} (needs {size_text(need + SPACE_MARGIN)}, "
            f"{size_text(free)} free); free some, or fetch into another root"
        )


class TransientError(VibenchError):
    """A failure worth another try: a dropped connection, a timeout, HTTP 429 or 5xx."""

    def __init__(self, message: str, retry_after: float | None = None) -> None:
        super().__init__(message)
        self.retry_after = retry_after


class NotFoundError(VibenchError):
    """The URL names nothing: HTTP 404, or no such local file."""


class UnreachableError(VibenchError):
    """The host of a URL cannot be reached at all: its name does not resolve, it refuses the
    connection, or there is no route to it. ``host`` is the URL's host (and port)."""

    def __init__(self, message: str, host: str) -> None:
        super().__init__(message)
        self.host = host


#: Why a connection never opened, by errno: these are not retried (see :func:`_unreachable`).
_NO_CONNECTION = {
    errno.ECONNREFUSED: "connection refused",
    errno.ENETUNREACH: "network unreachable",
    errno.EHOSTUNREACH: "host unreachable",
}


def _unreachable(url: str, reason: object) -> UnreachableError | None:
    """The error for a connection that never opened (None for any other failure).

    A name that does not resolve, a refused connection or no route to the host is not retried,
    for every dataset alike: unlike a dropped transfer or a busy server, nothing has started that
    another try could continue, and the cause (no network, a wrong or dead host, a mirror that is
    not running) lasts longer than the 2 + 4 + 8 s of retries would wait -- it only delays the
    one line that says to fetch from a local copy. Running the same command again is the retry."""
    if isinstance(reason, socket.gaierror):
        why = "name not resolved"
    elif isinstance(reason, OSError) and reason.errno in _NO_CONNECTION:
        why = _NO_CONNECTION[reason.errno]
    else:
        return None
    parts = urllib.parse.urlsplit(url)
    host = printable(parts.netloc.rpartition("@")[2] or url)
    return UnreachableError(f"cannot reach {host} ({why}) for {url}", host)


RETRY_STATUS = {429, 500, 502, 503, 504}


def with_retries(
    attempt: Callable[[], Any],
    retries: int,
    wait_s: float = 2.0,
    on_retry: Callable[[str], None] | None = None,
) -> Any:
    """``attempt()``, tried again after a :class:`TransientError` up to ``retries`` times, after the
    server's Retry-After or ``wait_s`` doubling each time (at most 60 s); ``on_retry`` hears why."""
    for n in range(retries + 1):
        try:
            return attempt()
        except TransientError as exc:
            if n == retries:
                raise
            delay = min(60.0, exc.retry_after if exc.retry_after is not None else wait_s * 2**n)
            if on_retry is not None:
                on_retry(f"{exc}; trying again in {delay:.0f} s ({n + 1} of {retries})")
            time.sleep(delay)
    raise AssertionError("unreachable")  # pragma: no cover


def _retry_after(headers: Any) -> float | None:
    value = (headers or {}).get("Retry-After", "") if headers is not None else ""
    return float(value) if str(value).strip().isdigit() else None


class RateWatch:
    """Stops a transfer slower than ``min_rate`` bytes per second over each window of
    ``window_s``: a server that sends a byte now and then never trips a read's timeout."""

    def __init__(self, what: str, min_rate: float, window_s: float, then: str) -> None:
        self.what, self.min_rate, self.window_s, self.then = what, min_rate, window_s, then
        self.since, self.got = time.monotonic(), 0

    def seen(self, n: int, done: int) -> None:
        """``n`` more bytes arrived (``done`` in all); raises a :class:`TransientError` when the
        window that just ended brought fewer than its share."""
        self.got += n
        now = time.monotonic()
        if now - self.since < self.window_s:
            return
        if self.got < self.min_rate * (now - self.since):
            raise TransientError(
                f"{self.what} brought {self.got} bytes in {now - self.since:.0f} s, slower than "
                f"{size_text(self.min_rate)}/s (`timeout` sets how long it may be), after {done} "
                f"bytes in all; {self.then}"
            )
        self.since, self.got = now, 0


def read_some(resp: Any, n: int) -> bytes:
    """Up to ``n`` bytes of ``resp``, as many as have arrived (one read of the socket), rather
    than waiting to fill ``n``; b"" at the end."""
    read1 = getattr(resp, "read1", None)
    return bytes(read1(n) if read1 is not None else resp.read(n))


def read_upto(resp: Any, n: int, what: str, window_s: float = TIMEOUT_S) -> bytes:
    """Up to ``n`` bytes of a short answer (a ``.md5``, a directory range), at ``MIN_RATE``."""
    watch = RateWatch(what, MIN_RATE, window_s, "stopped")
    chunks: list[bytes] = []
    got = 0
    while got < n:
        block = read_some(resp, n - got)
        if not block:
            break
        chunks.append(block)
        got += len(block)
        watch.seen(len(block), got)
    return b"".join(chunks)


@dataclass(frozen=True)
class Fetched:
    path: Path
    size: int
    sha256: str
    resumed_from: int  # bytes that were on disk before this call (0: a fresh transfer)


def _digests(path: Path, *algorithms: str) -> dict[str, str]:
    """The file's digests, all in one read."""
    hashes = {a: hashlib.new(a) for a in algorithms}
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(CHUNK), b""):
            for h in hashes.values():
                h.update(block)
    return {a: h.hexdigest() for a, h in hashes.items()}


def open_url(
    url: str,
    first: int = 0,
    last: int | None = None,
    if_range: str | None = None,
    timeout_s: float = TIMEOUT_S,
) -> Any:
    """Open ``url`` asking for bytes ``first``..``last`` (inclusive; None: to the end) where a
    range is asked; HTTP errors become one line naming the URL (416 returns None), the server's
    words in it made printable."""
    from vibench import __version__

    # a named client: some hosts refuse default user agents (the ETH Research Collection: curl's)
    headers = {"User-Agent": f"vibench/{__version__} (dataset fetch; python urllib)"}
    if first or last is not None:
        headers["Range"] = f"bytes={first}-{'' if last is None else last}"
        if if_range:  # the part on disk is of this version: a changed file is sent whole (200)
            headers["If-Range"] = if_range
    req = urllib.request.Request(url, headers=headers)
    try:
        return urllib.request.urlopen(req, timeout=timeout_s)  # noqa: S310 -- http(s)/file only, checked
    except urllib.error.HTTPError as exc:
        if exc.code == 416 and first:  # nothing left to send: the part is complete (or too long)
            return None
        if 300 <= exc.code < 400:  # urllib gave up following: a loop, or too many redirects
            last_reason = str(exc.reason).rsplit("\n", 1)[-1]
            raise VibenchError(
                f"{url}: the server redirects in a loop (or too often; the last answer: {exc.code} "
                f"{printable(last_reason)})"
            ) from None
        message = f"{url}: the server answered {exc.code} {printable(exc.reason)}"
        if exc.code in RETRY_STATUS:
            raise TransientError(message, _retry_after(exc.headers)) from None
        raise (NotFoundError if exc.code == 404 else VibenchError)(message) from None
    except (urllib.error.URLError, OSError, http.client.HTTPException) as exc:
        reason = getattr(exc, "reason", exc)
        if url.startswith("file:"):
            missing = isinstance(reason, FileNotFoundError) or isinstance(exc, FileNotFoundError)
            raise (NotFoundError if missing else VibenchError)(
                f"{url}: cannot download ({printable(reason)})"
            ) from None
        unreachable = _unreachable(url, reason)
        if unreachable is not None:
            raise unreachable from None
        raise TransientError(f"{url}: cannot download ({printable(reason)})") from None


def _length(resp: Any) -> int | None:
    length = resp.headers.get("Content-Length")
    return int(length) if length is not None and length.isdigit() else None


def _ranged(resp: Any) -> bool:
    return (getattr(resp, "status", None) or 200) == 206


def _range_start(resp: Any) -> int | None:
    """Where a 206 response's bytes start (its Content-Range), None if it does not say."""
    m = re.match(r"bytes\s+(\d+)-", resp.headers.get("Content-Range", "") or "")
    return int(m.group(1)) if m else None


def _validator(resp: Any) -> str | None:
    """What identifies this version of the file: a strong ETag, else its Last-Modified."""
    etag = resp.headers.get("ETag")
    if etag and not etag.startswith("W/"):
        return str(etag)
    modified = resp.headers.get("Last-Modified")
    return str(modified) if modified else None


def _open(
    url: str,
    start: int,
    span: tuple[int, int] | None,
    validator: str | None = None,
    timeout_s: float = TIMEOUT_S,
) -> tuple[Any, int, int | None]:
    """(response, where its bytes start in the file or ``span``, the total size): of the whole
    file, or of ``span`` = (offset, length) -- a part of the file (a member of a remote zip) --
    which only a server answering byte ranges can send. A resume names the version of the part on
    disk (``validator``, If-Range): a file changed since is sent from byte 0, never spliced."""
    if span is None:
        resp = open_url(url, start, if_range=validator if start else None, timeout_s=timeout_s)
        if resp is None:
            return None, start, None
        at = start if start and _ranged(resp) and _range_start(resp) == start else 0
        if start and _ranged(resp) and at == 0:  # a range other than the one asked for
            resp.close()
            resp = open_url(url, timeout_s=timeout_s)
        length = _length(resp)
        return resp, at, None if length is None else length + at
    offset, length = span
    if start >= length:
        return None, start, length
    last = offset + length - 1
    resp = open_url(url, offset + start, last, if_range=validator if start else None, timeout_s=timeout_s)
    if resp is not None and start and not (_ranged(resp) and _range_start(resp) == offset + start):
        resp.close()  # changed since the part was fetched (If-Range failed): from its start again
        start = 0
        resp = open_url(url, offset, last, timeout_s=timeout_s)
    if resp is None or not _ranged(resp) or _range_start(resp) != offset + start:
        if resp is not None:
            resp.close()
        raise VibenchError(
            f"{url}: the server does not answer byte ranges, so one file cannot be taken out of the "
            "archive there; fetch the whole archive instead (`whole_bundles`)"
        )
    return resp, start, length


def download(
    url: str,
    dest: str | Path,
    *,
    size: int | None = None,
    sha256: str | None = None,
    md5: str | None = None,
    progress: Callable[[int, int | None], None] | None = None,
    expected_from: str = "its registry entry",
    span: tuple[int, int] | None = None,
    retries: int = 0,
    wait_s: float = 2.0,
    on_retry: Callable[[str], None] | None = None,
    timeout_s: float = TIMEOUT_S,
) -> Fetched:
    """Fetch ``url`` to ``dest`` (see the module docstring); ``progress(done, total)`` after each
    chunk. A ``dest`` that already exists is verified and kept, not fetched again (without a
    checksum, only when it came from ``url``). ``expected_from`` says where the size and checksums
    come from, for the error. ``span`` = (offset, length) fetches only those bytes of the URL
    (HTTP Range), resumable the same way. A dropped connection, a timeout, a transfer slower than
    ``MIN_RATE`` over ``timeout_s`` or HTTP 429/5xx is tried again ``retries`` times, from where
    it stopped, after the server's Retry-After or ``wait_s`` doubling each time (at most 60 s);
    ``on_retry`` hears why. A host that cannot be reached raises :class:`UnreachableError` at once."""
    from vibench.data.fetch.source_record import discard, same_source

    dest = Path(dest)
    scheme = url.split(":", 1)[0].lower()
    if scheme not in ("http", "https", "file"):
        raise VibenchError(f"{url}: only http, https and file URLs are fetched")
    if dest.exists() and (sha256 is not None or md5 is not None or same_source(dest, url, span)):
        return _verified(dest, dest, size, sha256, md5, 0, expected_from)
    discard(dest)  # of another source, and nothing to check it against: fetched again
    dest.parent.mkdir(parents=True, exist_ok=True)
    part = dest.with_name(dest.name + ".part")
    if span is not None:
        size = span[1]
    if part.exists() and (
        (size is not None and part.stat().st_size > size)  # longer than the file: not a prefix of it
        or not same_source(part, url, span)  # bytes of another source: never spliced onto
    ):
        discard(part)
    start = part.stat().st_size if part.exists() else 0
    with_retries(
        lambda: _transfer(
            url, part, dest, part.stat().st_size if part.exists() else 0, size, span, progress, timeout_s
        ),
        retries,
        wait_s,
        on_retry,
    )
    return _verified(part, dest, size, sha256, md5, start, expected_from)


def _transfer(
    url: str,
    part: Path,
    dest: Path,
    start: int,
    size: int | None,
    span: tuple[int, int] | None,
    progress: Callable[[int, int | None], None] | None,
    timeout_s: float = TIMEOUT_S,
) -> None:
    """Append the rest of ``url`` (from byte ``start``) to ``part``; its source record keeps the
    URL, the span and the version of the file the part holds (for If-Range), written when a
    transfer starts afresh."""
    from vibench.data.fetch.source_record import discard, record_source, source_of

    validator = source_of(part).get("validator") if start else None
    resp, done, total = _open(url, start, span, validator, timeout_s)
    if resp is None:
        return
    mode = "ab" if done else "wb"
    if not done:
        record_source(part, url, span, _validator(resp))
    total = total if total is not None else size
    if total is not None:
        try:
            ensure_space(dest.parent, total - done, f"the rest of {dest.name}")
        except VibenchError:
            resp.close()
            raise
    room = free_bytes(dest.parent) - SPACE_MARGIN if total is None else None  # no length: the disk's
    keeps = f"{part} keeps them, and the same command continues from there"
    watch = RateWatch(f"{url}: the transfer", MIN_RATE, timeout_s, keeps)
    with resp, open(part, mode) as fh:
        while total is None or done < total:  # never past the length asked for
            try:
                block = read_some(resp, CHUNK if total is None else min(CHUNK, total - done))
            except (OSError, urllib.error.URLError, http.client.HTTPException) as exc:
                raise TransientError(
                    f"{url}: the transfer stopped after {done} bytes ({printable(exc)}); {keeps}"
                ) from None
            if not block:
                break
            if room is not None and done + len(block) > room:
                fh.close()
                discard(part)
                raise VibenchError(
                    f"{url}: sent more than the {size_text(room)} free beside {dest.name} without "
                    "saying its size (and the registry gives none); stopped, nothing kept"
                )
            try:
                fh.write(block)
            except OSError as exc:
                raise VibenchError(
                    f"{part}: cannot write ({exc.strerror or exc}) after {done} bytes; it keeps "
                    "them, and the same command continues from there once that is fixed"
                ) from None
            done += len(block)
            watch.seen(len(block), done)
            if progress is not None:
                progress(done, total)
        fh.flush()
        os.fsync(fh.fileno())
    if total is not None and done < total:
        raise TransientError(f"{url}: the transfer stopped after {done} of {total} bytes; {keeps}")


def _verified(
    path: Path,
    dest: Path,
    size: int | None,
    sha256: str | None,
    md5: str | None,
    start: int,
    expected_from: str,
) -> Fetched:
    """Check ``path``'s size and checksum; rename it to ``dest`` (a part), or move it aside."""
    actual = path.stat().st_size
    problem = None
    if size is not None and actual != size:
        problem = f"{actual} bytes, expected {size}"
    digests = _digests(path, "sha256", *(("md5",) if md5 is not None else ()))
    digest = digests["sha256"]
    if problem is None and sha256 is not None and digest != sha256.lower():
        problem = f"sha256 {digest}, expected {sha256.lower()}"
    if problem is None and md5 is not None and digests["md5"] != md5.lower():
        problem = f"md5 {digests['md5']}, expected {md5.lower()}"
    if problem is not None:
        from vibench.data.fetch.source_record import set_aside

        bad = set_aside(path, dest)
        raise InputFileError(bad, f"does not match {expected_from} ({problem}); kept aside, not used")
    if path != dest:
        from vibench.data.fetch.source_record import move

        move(path, dest)
    return Fetched(dest, actual, digest, start)
