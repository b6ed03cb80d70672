"""One member of a zip on a server that answers byte ranges, without the rest of the zip.

EuRoC's host ships one zip per room (6-13 GB, each sequence's own zip inside, stored). A zip's
central directory sits at its end: :func:`find_member` reads it with a few HTTP Range requests
(``zipfile`` itself parses it, zip64 included, through :class:`RangeReader`), then the member's
local header, and returns where its bytes lie. :mod:`vibench.data.fetch` downloads just those
(resumable, :func:`vibench.data.fetch.download.download` with ``span``) and checks the CRC-32 the
directory gives; :func:`extract` turns the downloaded bytes into the member's file.
"""

from __future__ import annotations

import io
import os
import re
import struct
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

from vibench.data.fetch.download import CHUNK, TIMEOUT_S, open_url, read_upto
from vibench.errors import InputFileError, VibenchError
from vibench.terminal.untrusted import printable

BLOCK = 1 << 16  # bytes per ranged read of the directory


@dataclass(frozen=True)
class RemoteMember:
    name: str  # its name in the zip
    offset: int  # where its (compressed) bytes start
    compress_size: int
    file_size: int
    crc: int
    method: int  # zipfile.ZIP_STORED or ZIP_DEFLATED


def remote_size(url: str, timeout_s: float = TIMEOUT_S) -> int:
    """The size of ``url`` from a one-byte range request; refuses a server without ranges."""
    resp = open_url(url, 0, 0, timeout_s=timeout_s)
    if resp is None:
        raise VibenchError(f"{url}: the server answered 416 to a one-byte range; is the archive empty?")
    with resp:
        rng = resp.headers.get("Content-Range", "")
        m = re.match(r"bytes\s+\d+-\d+/(\d+)", rng)
        if (getattr(resp, "status", None) or 200) != 206 or m is None:
            raise VibenchError(
                f"{url}: the server does not answer byte ranges, so one file cannot be taken out of "
                "the archive there; fetch the whole archive instead (`whole_bundles`)"
            )
        return int(m.group(1))


class RangeReader(io.RawIOBase):
    """A read-only, seekable file over HTTP Range requests (reads ahead ``BLOCK`` bytes)."""

    def __init__(self, url: str, size: int, timeout_s: float = TIMEOUT_S) -> None:
        self.url, self.size, self.pos, self.timeout_s = url, size, 0, timeout_s
        self._buf_start, self._buf = 0, b""
        self.requests = 0

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def tell(self) -> int:
        return self.pos

    def seek(self, offset: int, whence: int = io.SEEK_SET) -> int:
        base = {io.SEEK_SET: 0, io.SEEK_CUR: self.pos, io.SEEK_END: self.size}[whence]
        self.pos = max(0, base + offset)
        return self.pos

    def readinto(self, b: bytearray | memoryview) -> int:  # type: ignore[override]
        want = min(len(b), self.size - self.pos)
        if want <= 0:
            return 0
        end = self._buf_start + len(self._buf)
        if not (self._buf_start <= self.pos and self.pos + want <= end):
            first = self.pos
            last = min(self.size, first + max(want, BLOCK)) - 1
            resp = open_url(self.url, first, last, timeout_s=self.timeout_s)
            if resp is None or (getattr(resp, "status", None) or 200) != 206:
                if resp is not None:
                    resp.close()
                raise VibenchError(
                    f"{self.url}: the server stopped answering byte ranges (or the archive changed); "
                    "fetch the whole archive instead (`whole_bundles`)"
                )
            with resp:
                self._buf = read_upto(resp, last - first + 1, f"{self.url}: bytes {first}-", self.timeout_s)
                self._buf_start = first
            self.requests += 1
        i = self.pos - self._buf_start
        chunk = self._buf[i : i + want]
        b[: len(chunk)] = chunk
        self.pos += len(chunk)
        return len(chunk)


def find_member(url: str, path: str, timeout_s: float = TIMEOUT_S) -> RemoteMember:
    """The member ``path`` of the zip at ``url`` (or the one whose name ends with ``/<name>``)."""
    name = path.strip("/").rsplit("/", 1)[-1]
    reader = RangeReader(url, remote_size(url, timeout_s), timeout_s)
    try:
        with zipfile.ZipFile(io.BufferedReader(reader, BLOCK)) as zf:
            names = zf.namelist()
            member = path.strip("/") if path.strip("/") in names else None
            if member is None:
                member = next((n for n in names if n.endswith("/" + name) or n == name), None)
            if member is None:
                raise VibenchError(f"{url}: the archive holds no {path} (nor any */{name})")
            info = zf.getinfo(member)
    except zipfile.BadZipFile as exc:
        raise VibenchError(f"{url}: not a readable zip ({printable(exc)})") from None
    if info.flag_bits & 0x1:
        raise VibenchError(f"{url}: {printable(member)} is encrypted (needs a password); refused")
    if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
        raise VibenchError(
            f"{url}: {printable(member)} is compressed with method {info.compress_type}, not stored or "
            "deflated"
        )
    reader.seek(info.header_offset)
    header = reader.read(30)
    if len(header) != 30 or header[:4] != b"PK\x03\x04":
        raise VibenchError(f"{url}: no local header for {printable(member)} at byte {info.header_offset}")
    name_len, extra_len = struct.unpack("<HH", header[26:30])
    return RemoteMember(
        name=member,
        offset=info.header_offset + 30 + name_len + extra_len,
        compress_size=info.compress_size,
        file_size=info.file_size,
        crc=info.CRC,
        method=info.compress_type,
    )


def extract(
    raw: Path, member: RemoteMember, dest: Path, sha256: str | None = None, expected_from: str = ""
) -> str:
    """Turn ``raw`` (the member's bytes as the zip holds them) into ``dest``, checking its size and
    CRC-32 (and ``sha256`` where one is expected); the file's sha256. A mismatch moves ``raw``
    aside to ``.bad``. A stored member is renamed in place, a deflated one inflated."""
    import hashlib

    crc, size, digest = 0, 0, hashlib.sha256()
    stored = member.method == zipfile.ZIP_STORED
    inflate = None if stored else zlib.decompressobj(-15)
    part = dest.with_name(dest.name + ".unpacking")
    try:
        with open(raw, "rb") as src, open(os.devnull, "wb") if stored else open(part, "wb") as out:
            for block in iter(lambda: src.read(CHUNK), b""):
                data = block if inflate is None else inflate.decompress(block)
                crc, size = zlib.crc32(data, crc), size + len(data)
                digest.update(data)
                out.write(data)
            if inflate is not None:
                tail = inflate.flush()
                crc, size = zlib.crc32(tail, crc), size + len(tail)
                digest.update(tail)
                out.write(tail)
    except zlib.error as exc:
        part.unlink(missing_ok=True)
        raise InputFileError(raw, f"is not the deflated {member.name} ({exc})") from None
    problem = None
    if crc != member.crc or size != member.file_size:
        problem = (
            f"does not match the archive's directory ({size} bytes, CRC-32 {crc:08x}; expected "
            f"{member.file_size}, {member.crc:08x})"
        )
    elif sha256 is not None and digest.hexdigest() != sha256:
        problem = f"does not match {expected_from} (sha256 {digest.hexdigest()}, expected {sha256})"
    if problem is not None:
        part.unlink(missing_ok=True)
        bad = raw.with_name(raw.name + ".bad")
        raw.replace(bad)
        raise InputFileError(bad, f"{problem}; kept aside, not used")
    if stored:
        raw.replace(dest)
    else:
        raw.unlink()
        part.replace(dest)
    return digest.hexdigest()
