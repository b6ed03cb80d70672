"""Resumable, verified downloads (``vibench.data.fetch.download``) against a local HTTP server on
127.0.0.1 that honours Range requests and can be told to drop the connection midway or to serve
other bytes."""

from __future__ import annotations

import hashlib

import pytest
from local_server import RangeServer

from vibench.data.fetch.download import download
from vibench.errors import InputFileError, VibenchError

PAYLOAD = bytes(range(256)) * 4096  # 1 MiB, not compressible by accident


@pytest.fixture
def server():
    s = RangeServer({"/V1_01_easy.zip": PAYLOAD})
    yield s
    s.close()


SHA = hashlib.sha256(PAYLOAD).hexdigest()


def test_a_download_is_verified_and_lands_whole(server, tmp_path):
    seen = []
    got = download(
        f"{server.url}/V1_01_easy.zip",
        tmp_path / "V1_01_easy.zip",
        size=len(PAYLOAD),
        sha256=SHA,
        progress=lambda done, total: seen.append((done, total)),
    )
    assert got.path.read_bytes() == PAYLOAD and got.sha256 == SHA and got.resumed_from == 0
    assert seen[-1] == (len(PAYLOAD), len(PAYLOAD)) and not (tmp_path / "V1_01_easy.zip.part").exists()
    # present and verified: not fetched again
    again = download(f"{server.url}/V1_01_easy.zip", tmp_path / "V1_01_easy.zip", sha256=SHA)
    assert again.size == len(PAYLOAD) and len(server.ranges) == 1


def test_an_interrupted_download_resumes_where_it_stopped(server, tmp_path):
    dest = tmp_path / "V1_01_easy.zip"
    server.drop_after = 300_000
    with pytest.raises(VibenchError, match="the same command continues from there"):
        download(f"{server.url}/V1_01_easy.zip", dest, size=len(PAYLOAD), sha256=SHA)
    part = tmp_path / "V1_01_easy.zip.part"
    assert not dest.exists() and part.stat().st_size == 300_000  # no half file where the whole one goes
    got = download(f"{server.url}/V1_01_easy.zip", dest, size=len(PAYLOAD), sha256=SHA)
    assert server.ranges == [None, "bytes=300000-"]  # the bytes on disk were not fetched again
    assert got.resumed_from == 300_000 and dest.read_bytes() == PAYLOAD and not part.exists()


def test_a_server_that_ignores_range_restarts_the_part(server, tmp_path):
    dest = tmp_path / "V1_01_easy.zip"
    (tmp_path / "V1_01_easy.zip.part").write_bytes(PAYLOAD[:1000])
    server.ignore_range = True
    got = download(f"{server.url}/V1_01_easy.zip", dest, sha256=SHA)
    assert dest.read_bytes() == PAYLOAD and got.size == len(PAYLOAD)


def test_wrong_bytes_are_refused_and_kept_aside(server, tmp_path):
    server.files["/V1_01_easy.zip"] = PAYLOAD[:-1] + b"\x00"
    dest = tmp_path / "V1_01_easy.zip"
    with pytest.raises(InputFileError) as err:
        download(f"{server.url}/V1_01_easy.zip", dest, size=len(PAYLOAD), sha256=SHA)
    message = str(err.value)
    assert "V1_01_easy.zip.bad" in message and "sha256" in message and "not used" in message
    assert not dest.exists() and (tmp_path / "V1_01_easy.zip.bad").exists()
    # the publisher's md5 where that is all there is
    server.files["/V1_01_easy.zip"] = PAYLOAD
    with pytest.raises(InputFileError, match="md5"):
        download(f"{server.url}/V1_01_easy.zip", tmp_path / "b.zip", md5="0" * 32)


def test_unknown_checksums_return_the_files_sha256_and_errors_name_the_url(server, tmp_path):
    got = download(f"{server.url}/V1_01_easy.zip", tmp_path / "a.zip")
    assert got.sha256 == SHA  # for the caller to record (trust on first use)
    with pytest.raises(VibenchError, match="answered 404"):
        download(f"{server.url}/nothing.zip", tmp_path / "n.zip")
    with pytest.raises(VibenchError, match="only http, https and file URLs"):
        download("ftp://example.org/x.zip", tmp_path / "x.zip")
    local = tmp_path / "copy" / "V1_01_easy.zip"
    local.parent.mkdir()
    local.write_bytes(PAYLOAD)
    assert download(local.as_uri(), tmp_path / "from-file.zip", sha256=SHA).size == len(PAYLOAD)


def test_a_busy_server_and_a_dropped_connection_are_tried_again(server, tmp_path):
    said = []
    server.busy = 2
    got = download(
        f"{server.url}/V1_01_easy.zip", tmp_path / "a.zip", sha256=SHA, retries=3, on_retry=said.append
    )
    assert got.size == len(PAYLOAD) and len(said) == 2 and "answered 429" in said[0]
    assert "trying again in 0 s (1 of 3)" in said[0]  # the server's Retry-After
    server.busy = 4
    with pytest.raises(VibenchError, match="answered 429"):  # tries used up: one line, the part kept
        download(f"{server.url}/V1_01_easy.zip", tmp_path / "b.zip", retries=3, wait_s=0.0)
    server.busy, server.drop_after = 0, 200_000
    got = download(f"{server.url}/V1_01_easy.zip", tmp_path / "c.zip", sha256=SHA, retries=1, wait_s=0.0)
    assert server.ranges[-1] == "bytes=200000-" and got.resumed_from == 0


def test_a_full_disk_midway_is_one_line_and_the_bytes_written_are_kept(server, tmp_path, monkeypatch):
    import builtins
    import errno

    import vibench.data.fetch.download as dl

    class Full:
        """A file whose disk fills after 300 000 bytes."""

        def __init__(self, fh):
            self.fh, self.written = fh, 0

        def write(self, block):
            if self.written + len(block) > 300_000:
                raise OSError(errno.ENOSPC, "No space left on device")
            self.written += len(block)
            return self.fh.write(block)

        def __getattr__(self, name):
            return getattr(self.fh, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

    monkeypatch.setattr(dl, "CHUNK", 100_000)
    monkeypatch.setattr(dl, "open", lambda *a, **k: Full(builtins.open(*a, **k)), raising=False)
    dest = tmp_path / "V1_01_easy.zip"
    with pytest.raises(VibenchError, match="No space left on device") as err:
        download(f"{server.url}/V1_01_easy.zip", dest, sha256=SHA, retries=3, wait_s=0.0)
    assert "V1_01_easy.zip.part" in str(err.value) and "continues from there" in str(err.value)
    assert len(server.ranges) == 1  # a full disk is not retried
    monkeypatch.undo()
    kept = (tmp_path / "V1_01_easy.zip.part").stat().st_size  # the blocks written before the disk filled
    assert 200_000 < kept <= 300_000 and not dest.exists()  # (reads take what arrived: any block size)
    got = download(f"{server.url}/V1_01_easy.zip", dest, sha256=SHA)
    assert got.resumed_from == kept and dest.read_bytes() == PAYLOAD


def test_a_file_changed_on_the_server_since_the_part_restarts_rather_than_splices(server, tmp_path):
    dest = tmp_path / "V1_01_easy.zip"
    server.drop_after = 300_000
    with pytest.raises(VibenchError, match="continues from there"):
        download(f"{server.url}/V1_01_easy.zip", dest)
    newer = bytes(reversed(PAYLOAD))
    server.files["/V1_01_easy.zip"] = newer  # the publisher replaced the file meanwhile
    got = download(f"{server.url}/V1_01_easy.zip", dest)
    assert server.if_ranges[0] is None and server.if_ranges[-1] is not None  # the resume named its version
    assert server.ranges[-1] == "bytes=300000-" and dest.read_bytes() == newer  # sent whole, no splice
    assert (
        got.sha256 == hashlib.sha256(newer).hexdigest()
        and not (tmp_path / "V1_01_easy.zip.part.json").exists()
    )
