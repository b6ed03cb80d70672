"""Issue #34: a fetch that recovers from every refusal. Each refusal below (against a local server
on 127.0.0.1 or a local archive) is one line, leaves the root as it was (but for a named ``.bad``
file or a resumable part of a still-valid source, which `vibench data check` confirms), shows no
control character from the remote side, and the same command with a good source then succeeds
without anything deleted by hand."""

from __future__ import annotations

import io
import json
import os
import shutil
import struct
import tarfile
import zipfile
from pathlib import Path

import pytest
from local_server import RangeServer
from test_fetch import MICRO, _data_home, micro_zip, one_line_error, server, zip_folder  # noqa: F401

from conftest import shared
from plot_fixtures import run

DOWNLOADS = Path(".vibench-fetch") / "downloads" / "V1_01"


def fetch(root: Path, url: str, *extra: object):
    return run("data", "fetch", "euroc", "-s", "V1_01", "--root", root, "--from", url, *extra)


def tree(root: Path, allowed: tuple[str, ...] = ()) -> set[str]:
    """Every path under ``root`` (files and folders), but for the files ending in ``allowed`` and
    the folders holding them."""
    kept = {p for p in root.rglob("*") if p.is_file() and p.name.endswith(allowed)} if allowed else set()
    holders = {a for p in kept for a in p.parents if a.is_relative_to(root)}
    return {str(p.relative_to(root)) for p in root.rglob("*") if p not in kept and p not in holders}


def assert_root_as_before(root: Path, before: set[str], *allowed: str) -> None:
    check = run("data", "check", "euroc", "-s", "V1_01", "--data-root", root, "-f", "json")
    assert check.exit_code != 0, check.output  # `data check` agrees: not there
    if not before and not root.exists():  # the root the refused command made is gone again
        assert "is not on disk" in check.stderr and "does not exist" in check.stderr
        return
    assert tree(root, allowed) == before
    assert not (root / "vibench-fetch.json").exists()  # nothing pinned
    (report,) = json.loads(check.stdout)
    assert not report["present"] and report["errors"][0].startswith(f"missing: {root / 'V1_01_easy'}")


def assert_no_control_characters(res) -> None:
    for text in (res.stdout, res.stderr):
        assert "\x1b" not in text and "\r" not in text, repr(text)


@pytest.fixture
def good(micro_zip):  # noqa: F811 -- the fixture of test_fetch
    s = RangeServer({"/V1_01_easy.zip": micro_zip})
    yield s
    s.close()


# ----------------------------------------------------------------------------- 1: refused files


def test_a_refused_download_is_set_aside_and_a_good_source_then_succeeds(server, good, tmp_path):  # noqa: F811
    server.files["/V1_01_easy.zip"] = zip_folder(shared(MICRO), {"../../x": b"owned"})
    root = tmp_path / "euroc"
    res = fetch(root, server.url)
    bad = root / DOWNLOADS / "V1_01_easy.zip.bad"
    one_line_error(res, "'../../x'", "leads out of the folder", str(bad), "never used again")
    assert "next: vibench data fetch euroc -s V1_01" in res.stderr and "--from URL_OR_DIR" in res.stderr
    assert bad.exists() and not (root / DOWNLOADS / "V1_01_easy.zip").exists()
    assert_root_as_before(root, set(), ".bad")
    res = fetch(root, server.url)  # the same bad source again: downloaded again, refused again
    one_line_error(res, "leads out of the folder")
    res = fetch(root, good.url)
    assert res.exit_code == 0, res.output
    assert good.ranges == [None]  # a fresh transfer
    assert not (root / ".vibench-fetch").exists()  # the refused copy goes once a good one is in place


def test_a_part_of_another_source_is_not_resumed(server, good, micro_zip, tmp_path):  # noqa: F811
    other = zip_folder(shared(MICRO), {"extra.txt": b"another copy"})
    server.files["/V1_01_easy.zip"] = other
    server.drop_after = 3_000_000
    root = tmp_path / "euroc"
    one_line_error(fetch(root, server.url, "--retries", "0"), "the same command continues from there")
    part = root / DOWNLOADS / "V1_01_easy.zip.part"
    assert part.stat().st_size == 3_000_000
    assert (
        json.loads(part.with_name(part.name + ".json").read_text())["url"] == server.url + "/V1_01_easy.zip"
    )
    assert_root_as_before(root, set(), ".part", ".part.json")  # a resumable part of a valid source
    res = fetch(root, good.url)  # another --from: its bytes are never spliced onto the part
    assert res.exit_code == 0, res.output
    assert good.ranges == [None] and "already on disk" not in res.stderr
    entry = json.loads((root / "vibench-fetch.json").read_text())["files"]["V1_01/V1_01_easy.zip"]
    assert entry["size"] == len(micro_zip) and not (root / "V1_01_easy" / "extra.txt").exists()


# ----------------------------------------------------------------------------- 2: whole in staging


def test_a_sequence_without_ground_truth_is_refused_in_staging_and_nothing_is_pinned(
    server,  # noqa: F811
    good,
    tmp_path,
):
    partial = tmp_path / "partial"
    shutil.copytree(shared(MICRO), partial)
    shutil.rmtree(partial / "mav0" / "state_groundtruth_estimate0")
    server.files["/V1_01_easy.zip"] = zip_folder(partial)
    root = tmp_path / "euroc"
    res = fetch(root, server.url)
    gt = root / "V1_01_easy" / "mav0" / "state_groundtruth_estimate0" / "data.csv"
    one_line_error(res, "not whole", f"missing: {gt}", "nothing placed or recorded", "--from URL_OR_DIR")
    assert not (root / "V1_01_easy").exists() and not (root / ".vibench-fetch" / "staging").exists()
    assert_root_as_before(root, set(), ".bad")
    res = fetch(root, good.url)
    assert res.exit_code == 0, res.output
    assert "V1_01/V1_01_easy.zip" in json.loads((root / "vibench-fetch.json").read_text())["files"]


def _tar_of(folder: Path) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tf:
        tf.add(folder, arcname="V1_01_easy")
    return buf.getvalue()


def test_a_file_of_zeros_is_not_an_empty_tar(tmp_path):
    """Published as a tar (another registry): a file of zeros is refused before it is opened;
    a real tar of the sequence from the same folder then goes in."""
    registry = tmp_path / "tar.yaml"
    registry.write_text(
        "datasets:\n  euroc:\n    loader: euroc\n    sequences: {V1_01: V1_01_easy}\n"
        "    download: {base: http://example.invalid/, strip: 1, files: {V1_01: V1_01_easy.tar}}\n"
    )
    mirror = tmp_path / "mirror"
    mirror.mkdir()
    (mirror / "V1_01_easy.tar").write_bytes(bytes(1 << 20))
    root = tmp_path / "euroc"
    res = fetch(root, mirror, "--datasets", registry)
    one_line_error(res, "V1_01_easy.tar", "neither a zip nor a tar", "first 512 bytes are zeros")
    assert_root_as_before(root, set(), ".bad")
    (mirror / "V1_01_easy.tar").write_bytes(_tar_of(shared(MICRO)))
    res = fetch(root, mirror, "--datasets", registry)
    assert res.exit_code == 0, res.output
    assert len(list((root / "V1_01_easy" / "mav0" / "cam0" / "data").glob("*.png"))) == 95


# ----------------------------------------------------------------------------- 3: slow servers


def test_a_server_that_sends_a_byte_now_and_then_is_stopped_and_the_part_resumes(server, tmp_path):  # noqa: F811
    server.trickle_s = 0.25  # 4 bytes a second: the 60 s read timeout would never trip
    root = tmp_path / "euroc"
    res = fetch(root, server.url, "--timeout", "1", "--retries", "0")
    one_line_error(res, "slower than 1.0 kB/s", "--timeout", "keeps them", "continues from there")
    part = root / DOWNLOADS / "V1_01_easy.zip.part"
    kept = part.stat().st_size
    assert 0 < kept < 40  # read as they came, not waiting to fill a block
    res = fetch(root, server.url, "--timeout", "1")
    assert res.exit_code == 0, res.output
    assert server.ranges[-1] == f"bytes={kept}-"  # the kept bytes were not fetched again


def test_a_slow_transfer_is_tried_again_from_where_it_stopped(server, micro_zip, tmp_path):  # noqa: F811
    from vibench.data.fetch.download import download

    server.trickle_s = 0.25
    retried: list[str] = []
    got = download(
        f"{server.url}/V1_01_easy.zip",
        tmp_path / "f.zip",
        retries=1,
        wait_s=0,
        on_retry=retried.append,
        timeout_s=1,
    )
    assert got.path.read_bytes() == micro_zip and len(retried) == 1 and "slower than" in retried[0]
    assert server.ranges[0] is None and server.ranges[1].startswith("bytes=")


def test_without_a_length_no_more_than_the_registry_size_or_the_free_space_is_written(
    server,  # noqa: F811
    micro_zip,  # noqa: F811
    tmp_path,
    monkeypatch,
):
    from collections import namedtuple

    import vibench.data.fetch.download as dl
    from vibench.errors import VibenchError

    server.endless = True  # no Content-Length, and zeros after the file until the client goes
    url = f"{server.url}/V1_01_easy.zip"
    got = dl.download(url, tmp_path / "a.zip", size=len(micro_zip))
    assert got.path.read_bytes() == micro_zip  # capped at the registry's size
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(dl.shutil, "disk_usage", lambda p: usage(10**12, 0, dl.SPACE_MARGIN + 2_000_000))
    with pytest.raises(VibenchError, match="without saying its size.*nothing kept"):
        dl.download(url, tmp_path / "b.zip")
    assert not (tmp_path / "b.zip.part").exists() and not (tmp_path / "b.zip").exists()


# ----------------------------------------------------------------------------- 4: no tracebacks


def _patched_zip(data: bytes, *, flag: int = 0, method: int | None = None) -> bytes:
    """``data`` (a zip) with every member's flag bits or compression method rewritten, in the
    local headers and the central directory alike."""
    out = bytearray(data)
    for sig, flag_at, method_at in ((b"PK\x03\x04", 6, 8), (b"PK\x01\x02", 8, 10)):
        i = out.find(sig)
        while i != -1:
            if flag:
                struct.pack_into("<H", out, i + flag_at, struct.unpack_from("<H", out, i + flag_at)[0] | flag)
            if method is not None:
                struct.pack_into("<H", out, i + method_at, method)
            i = out.find(sig, i + 4)
    return bytes(out)


@pytest.mark.parametrize(
    ("patch", "says"),
    [({"flag": 1}, "is encrypted (needs a password)"), ({"method": 99}, "compressed with method 99")],
)
def test_an_encrypted_or_unsupported_member_is_one_line_then_a_good_source_works(
    server,  # noqa: F811
    good,
    micro_zip,  # noqa: F811
    patch,
    says,
    tmp_path,
):
    server.files["/V1_01_easy.zip"] = _patched_zip(micro_zip, **patch)
    root = tmp_path / "euroc"
    res = fetch(root, server.url)
    one_line_error(res, "V1_01_easy.zip", "member 'mav0/", says, "refused")
    assert_root_as_before(root, set(), ".bad")
    assert fetch(root, good.url).exit_code == 0


def test_the_unpacker_names_an_encrypted_member_even_when_only_its_bytes_say_so(tmp_path, monkeypatch):
    """Past the directory's checks (a member zipfile still cannot open): one line, not a traceback."""
    from vibench.data.fetch import unpack as unpack_module

    archive = tmp_path / "a.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("mav0/x.csv", b"1,2")
    monkeypatch.setattr(unpack_module, "ZIP_METHODS", {**unpack_module.ZIP_METHODS, 99: "test"})
    archive.write_bytes(_patched_zip(archive.read_bytes(), method=99))
    with pytest.raises(unpack_module.RefusedArchiveError, match="'mav0/x.csv' cannot be unpacked"):
        unpack_module.unpack(archive, tmp_path / "out")


def test_a_bag_image_shorter_than_height_times_step_is_one_line(tmp_path):
    pytest.importorskip("rosbags")
    import numpy as np
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    T = ts.types
    bag = tmp_path / "short.bag"
    with Writer(bag) as w:
        cam = w.add_connection("/cam0/image_raw", "sensor_msgs/msg/Image", typestore=ts)
        header = T["std_msgs/msg/Header"](
            seq=0, stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=5), frame_id="c"
        )
        msg = T["sensor_msgs/msg/Image"](
            header=header,
            height=10,
            width=10,
            encoding="mono8",
            is_bigendian=0,
            step=10,
            data=np.zeros(50, np.uint8),
        )
        w.write(cam, 1, ts.serialize_ros1(msg, "sensor_msgs/msg/Image"))
    res = run("data", "convert", "rosbag", bag, tmp_path / "out")
    one_line_error(res, "short.bag", "message 1 on /cam0/image_raw (stamp 1000000005 ns)", "holds 50 bytes")
    assert not (tmp_path / "out").exists() and not (tmp_path / "out.partial").exists()


# ----------------------------------------------------------------------------- 5: remote text


FAKE = "\x1b[2K\rV1_01: in place"


@pytest.mark.parametrize(
    ("setup", "says"),
    [
        (lambda s: setattr(s, "status", (403, FAKE)), "answered 403 \\x1b[2K\\rV1_01: in place"),
        (lambda s: setattr(s, "raw_status", b"EVIL\x1b[1A\r status\r\n"), "EVIL\\x1b[1A\\r status"),
        (
            lambda s: (setattr(s, "redirect_loop", True), setattr(s, "status", (302, FAKE))),
            "redirects in a loop",
        ),
    ],
    ids=["reason-phrase", "status-line", "redirect-loop"],
)
def test_a_servers_words_reach_the_terminal_escaped(server, good, setup, says, tmp_path):  # noqa: F811
    setup(server)
    root = tmp_path / "euroc"
    res = fetch(root, server.url, "--retries", "0")
    one_line_error(res, says)
    assert_no_control_characters(res)
    assert_root_as_before(root, set())
    assert fetch(root, good.url).exit_code == 0


def test_archive_member_names_and_bag_topics_reach_the_terminal_escaped(server, good, tmp_path):  # noqa: F811
    server.files["/V1_01_easy.zip"] = zip_folder(shared(MICRO), {"../\x1b[2K\rV1_01: in place": b"x"})
    root = tmp_path / "euroc"
    res = fetch(root, server.url)
    one_line_error(res, "'../\\x1b[2K\\rV1_01: in place'", "leads out of the folder")
    assert_no_control_characters(res)
    assert fetch(root, good.url).exit_code == 0
    pytest.importorskip("rosbags")
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    bag = tmp_path / "topics.bag"
    with Writer(bag) as w:
        w.add_connection("/evil\x1b[2K\rok", "std_msgs/msg/String", typestore=ts)
    res = run("data", "convert", "rosbag", bag, tmp_path / "out")
    one_line_error(res, "/evil\\x1b[2K\\rok")
    assert_no_control_characters(res)


def test_the_helper_escapes_control_characters_once_and_keeps_text():
    from vibench.terminal.untrusted import printable

    text = "é ok\r\x1b[31m\u202e\n\x7f\x85\t"
    shown = printable(text)
    assert shown == "é ok\\r\\x1b[31m\\u202e\\n\\x7f\\x85\\t" and shown.isprintable()
    assert printable(shown) == shown and printable("plain V1_01") == "plain V1_01"


# ----------------------------------------------------------------------------- 6: planted links


@pytest.mark.parametrize("where", ["staging", "downloads", "downloads/V1_01/V1_01_easy.zip.part"])
def test_a_link_in_the_roots_own_state_is_refused_and_nothing_is_written_through_it(
    server,  # noqa: F811
    where,
    tmp_path,
):
    root = tmp_path / "euroc"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.txt").write_text("mine")
    link = root / ".vibench-fetch" / where
    link.parent.mkdir(parents=True)
    target = elsewhere / "keep.txt" if where.endswith(".part") else elsewhere
    link.symlink_to(target)
    res = fetch(root, server.url)
    one_line_error(res, str(link), "is a link", "not what vibench made", "nothing was written through it")
    assert server.ranges == []  # refused before any transfer
    assert (
        sorted(p.name for p in elsewhere.iterdir()) == ["keep.txt"]
        and (elsewhere / "keep.txt").read_text() == "mine"
    )
    assert not (root / "V1_01_easy").exists()
    link.unlink()  # the planted link (not vibench's) moved away, as the line says
    assert fetch(root, server.url).exit_code == 0


# ----------------------------------------------------------------------------- 7: junk, fast


def test_a_256_mib_file_of_zeros_is_refused_from_its_first_bytes(tmp_path, monkeypatch):
    from vibench.data.fetch import unpack as unpack_module

    def never(*args, **kwargs):
        raise AssertionError("tarfile tried to open the zeros")

    monkeypatch.setattr(tarfile, "is_tarfile", never)
    monkeypatch.setattr(tarfile, "open", never)
    monkeypatch.setattr(zipfile, "is_zipfile", never)
    zeros = tmp_path / "V1_01_easy.tar"
    with open(zeros, "wb") as fh:
        fh.truncate(256 << 20)  # sparse: 256 MiB of zeros without writing them
    reads: list[int] = []
    real_open = open

    class Counted:  # the zeros' file, counting what is read of it
        def __init__(self, fh):
            self.fh = fh

        def read(self, n=-1):
            reads.append(n)
            return self.fh.read(n)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

    def counting_open(path, mode="r", *args, **kwargs):
        fh = real_open(path, mode, *args, **kwargs)
        return Counted(fh) if os.fspath(path) == os.fspath(zeros) else fh

    monkeypatch.setattr(unpack_module, "open", counting_open, raising=False)
    with pytest.raises(unpack_module.RefusedArchiveError, match="first 512 bytes are zeros"):
        unpack_module.unpack(zeros, tmp_path / "out")
    assert reads == [512]  # decided from one read of 512 bytes
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("name", "data", "says"),
    [
        ("a.tar", None, "is named a tar, but holds a zip"),
        ("a.zip", b"\x1f\x8b" + bytes(600), "not a readable archive"),
        ("a.tar.gz", "gz-of-zeros", "a gzip stream, but not of a tar"),
        ("a.zip", b"<html>503 Service Unavailable</html>", "it starts with '<html>503 Service Unavai'"),
    ],
)
def test_the_format_is_decided_once_from_the_name_and_the_first_bytes(tmp_path, name, data, says):
    import gzip

    from vibench.data.fetch.unpack import RefusedArchiveError, archive_format, unpack

    path = tmp_path / name
    if data is None:
        with zipfile.ZipFile(path, "w") as zf:
            zf.writestr("x", b"1")
    else:
        path.write_bytes(gzip.compress(bytes(4096)) if data == "gz-of-zeros" else data)
    with pytest.raises(RefusedArchiveError, match=says):
        unpack(path, tmp_path / "out")
    tgz = tmp_path / "b.tgz"
    with tarfile.open(tgz, "w:gz") as tf:
        info = tarfile.TarInfo("x.csv")
        info.size = 3
        tf.addfile(info, io.BytesIO(b"1,2"))
    assert archive_format(tgz) == "tar.gz" and unpack(tgz, tmp_path / "ok") == 1
