"""``vibench data fetch`` end to end, with real bytes: the real micro EuRoC sequence
(../shared/data/euroc/V1_01_easy_micro) zipped in the publisher's layout (``V1_01_easy.zip``
holding ``mav0/``) and served from a local HTTP server on 127.0.0.1 (tests/local_server.py)."""

from __future__ import annotations

import hashlib
import io
import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest
from local_server import RangeServer

from conftest import shared
from plot_fixtures import run

MICRO = "euroc/V1_01_easy_micro"


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def zip_folder(folder: Path, extra: dict[str, bytes] | None = None) -> bytes:
    """``folder``'s contents as a zip (members relative to it), plus ``extra`` members."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf:
        for path in sorted(folder.rglob("*")):
            zf.write(path, path.relative_to(folder).as_posix())
        for name, data in (extra or {}).items():
            zf.writestr(name, data)
    return buf.getvalue()


@pytest.fixture(scope="module")
def micro_zip() -> bytes:
    return zip_folder(shared(MICRO))


@pytest.fixture
def server(micro_zip):
    s = RangeServer({"/V1_01_easy.zip": micro_zip})
    yield s
    s.close()


def one_line_error(res, *fragments: str) -> None:
    """A refusal: non-zero exit, no traceback, one error line (last, after the progress lines)."""
    assert res.exit_code != 0, res.output
    lines = res.stderr.strip().splitlines()
    errors = [line for line in lines if line.startswith("error: ")]
    assert len(errors) == 1 and lines[-1] == errors[0], res.stderr
    assert "Traceback" not in res.output
    for f in fragments:
        assert f in errors[0], errors[0]


def _fetch(root: Path, server: RangeServer, *extra: str):
    return run("data", "fetch", "euroc", "-s", "V1_01", "--root", root, "--from", server.url + "/", *extra)


@pytest.fixture(autouse=True)
def _data_home(tmp_path, monkeypatch):
    monkeypatch.setenv("VIBENCH_DATA", str(tmp_path))  # `vibench datasets` looks in tmp_path/euroc


def _present(root: Path) -> list[str]:
    assert root.parent == Path(os.environ["VIBENCH_DATA"])
    res = run("datasets", "-f", "json")
    assert res.exit_code == 0, res.output
    return next(d for d in json.loads(res.stdout) if d["name"] == "euroc")["present_sequences"]


def test_fetch_verifies_unpacks_records_and_checks(server, micro_zip, tmp_path):
    root = tmp_path / "euroc"
    dry = _fetch(root, server, "--dry-run")
    assert dry.exit_code == 0, dry.output
    assert "V1_01_easy.zip" in dry.stdout and "trust on first use" in dry.stdout
    assert server.ranges == [] and not root.exists()  # a dry run fetches nothing
    res = _fetch(root, server)
    assert res.exit_code == 0, res.output
    assert "ok" in res.stdout and "V1_01" in res.stdout  # `vibench data check` ran after
    assert "no published checksum" in res.stderr and "trust on first use" in res.stderr
    mav0 = root / "V1_01_easy" / "mav0"
    src = shared(MICRO) / "mav0"
    images = sorted((mav0 / "cam0" / "data").glob("*.png"))
    assert len(images) == 95
    assert images[40].read_bytes() == (src / "cam0" / "data" / images[40].name).read_bytes()
    assert (mav0 / "imu0" / "data.csv").read_bytes() == (src / "imu0" / "data.csv").read_bytes()
    record = json.loads((root / "vibench-fetch.json").read_text())
    entry = record["files"]["V1_01/V1_01_easy.zip"]
    assert entry["sha256"] == hashlib.sha256(micro_zip).hexdigest() and entry["size"] == len(micro_zip)
    assert "trust on first use" in entry["verified"]
    assert not (root / ".vibench-fetch").exists()  # archive and staging gone once in place
    assert _present(root) == ["V1_01"]
    again = _fetch(root, server)
    assert again.exit_code == 0 and "not fetched again" in again.stderr and len(server.ranges) == 1


def test_a_later_fetch_is_checked_against_the_recorded_sha256(server, micro_zip, tmp_path):
    root = tmp_path / "euroc"
    assert _fetch(root, server).exit_code == 0
    import shutil

    shutil.rmtree(root / "V1_01_easy")
    server.files["/V1_01_easy.zip"] = micro_zip[:-10] + b"0123456789"  # the mirror now serves other bytes
    res = _fetch(root, server)
    one_line_error(res, "V1_01_easy.zip.bad", "sha256", "recorded at its first fetch", "not used")
    assert not (root / "V1_01_easy").exists()


def test_a_dropped_connection_is_tried_again_from_where_it_stopped(server, micro_zip, tmp_path):
    root = tmp_path / "euroc"
    server.drop_after = 10_000_000
    res = _fetch(root, server)
    assert res.exit_code == 0, res.output
    assert "trying again in 2 s (1 of 3)" in res.stderr
    assert server.ranges == [None, "bytes=10000000-"]  # the second try asked for the rest only
    assert _present(root) == ["V1_01"]


def test_killed_midway_the_same_command_resumes(server, micro_zip, tmp_path):
    root = tmp_path / "euroc"
    server.drop_after = 10_000_000
    res = _fetch(root, server, "--retries", "0")
    one_line_error(res, "the same command continues from there")
    part = root / ".vibench-fetch" / "downloads" / "V1_01" / "V1_01_easy.zip.part"
    assert part.stat().st_size == 10_000_000
    assert not (root / "V1_01_easy").exists() and _present(root) == []  # never half present
    res = _fetch(root, server)
    assert res.exit_code == 0, res.output
    assert server.ranges == [None, "bytes=10000000-"]  # the bytes on disk were not fetched again
    assert "9.9 MB already on disk" in res.stderr or "10.0 MB already on disk" in res.stderr
    assert _present(root) == ["V1_01"]


def test_ctrl_c_during_the_download_keeps_the_part_and_the_next_run_resumes(server, micro_zip, tmp_path):
    root = tmp_path / "euroc"
    server.delay_s = 0.02  # 64 KiB per 20 ms: about ten seconds for the whole file, so the
    # interrupt lands mid-download (at 10 ms a full-suite run once saw the fetch end with 0 first)
    part = root / ".vibench-fetch" / "downloads" / "V1_01" / "V1_01_easy.zip.part"
    cmd = [
        sys.executable,
        "-m",
        "vibench",
        "data",
        "fetch",
        "euroc",
        "-s",
        "V1_01",
        "--root",
        str(root),
        "--from",
        server.url,
    ]
    # the child hears Ctrl-C whatever this process's disposition: a child started while SIGINT is
    # ignored (as it is here after some earlier tests of the suite) inherits that, and Python then
    # installs no KeyboardInterrupt handler
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60
    while not (part.exists() and part.stat().st_size > 1_000_000):
        assert time.monotonic() < deadline and proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "error: interrupted"
    kept = part.stat().st_size
    assert 1_000_000 < kept < len(micro_zip) and not (root / "V1_01_easy").exists()
    server.delay_s = 0.0
    res = _fetch(root, server)
    assert res.exit_code == 0, res.output
    assert server.ranges[-1] == f"bytes={kept}-"


def test_a_corrupted_archive_is_refused_and_nothing_is_unpacked(server, micro_zip, tmp_path):
    root = tmp_path / "euroc"
    bad = bytearray(micro_zip)
    bad[len(bad) // 2 : len(bad) // 2 + 64] = b"\xff" * 64  # inside an image's stored bytes: a CRC error
    server.files["/V1_01_easy.zip"] = bytes(bad)
    res = _fetch(root, server)
    one_line_error(res, "V1_01_easy.zip", "corrupted")
    assert not (root / "V1_01_easy").exists() and _present(root) == []
    # with the publisher's checksum in the registry, the bytes are refused before unpacking
    user = tmp_path / "datasets.yaml"
    user.write_text(
        "datasets:\n  euroc:\n    loader: euroc\n    sequences: {V1_01: V1_01_easy}\n"
        "    download:\n      base: http://example.invalid/\n"
        f"      files: {{V1_01: {{path: x/V1_01_easy.zip, sha256: {_sha(micro_zip)}}}}}\n"
    )
    res = _fetch(tmp_path / "other", server, "--datasets", user)
    one_line_error(res, "V1_01_easy.zip.bad", "does not match its registry entry")
    assert not (tmp_path / "other" / "V1_01_easy").exists()


@pytest.mark.parametrize(
    ("member", "says"),
    [("../evil.txt", "leads out of the folder"), ("/tmp/evil.txt", "absolute path")],
)
def test_an_unsafe_archive_is_refused_and_nothing_is_unpacked(server, member, says, tmp_path):
    server.files["/V1_01_easy.zip"] = zip_folder(shared(MICRO), {member: b"owned"})
    root = tmp_path / "data" / "euroc"
    res = _fetch(root, server)
    one_line_error(res, "V1_01_easy.zip", says, "nothing unpacked")
    assert not (root / "V1_01_easy").exists() and not (root / "evil.txt").exists()
    assert not (tmp_path / "data" / "evil.txt").exists()
    assert not any((root / ".vibench-fetch" / "staging").rglob("*.png"))


def test_a_full_disk_is_found_before_the_download(server, tmp_path, monkeypatch):
    import shutil as sh
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(sh, "disk_usage", lambda path: usage(10**9, 10**9 - 1000, 1000))
    root = tmp_path / "euroc"
    res = _fetch(root, server)
    one_line_error(res, "not enough free space", "V1_01_easy.zip")
    assert not (root / ".vibench-fetch" / "downloads" / "V1_01" / "V1_01_easy.zip.part").exists()


def test_fetch_names_what_it_cannot_do(tmp_path):
    one_line_error(run("data", "fetch", "synthetic", "--root", tmp_path), "has no download entry")
    one_line_error(run("data", "fetch", "euroc", "-s", "V9_99", "--root", tmp_path), "V9_99")
    user = tmp_path / "d.yaml"
    user.write_text(
        "datasets:\n  mine:\n    loader: euroc\n    sequences: [a]\n"
        "    download: {base: http://x/, files: {a: {path: a.zip, md5: nothex}}}\n"
    )
    one_line_error(run("data", "fetch", "mine", "--datasets", user), str(user), "md5", "32 hex digits")


def test_the_missing_data_message_names_the_fetch_command(tmp_path):
    from vibench.data.loaders import DatasetMissingError, open_dataset

    loader = open_dataset("euroc", data_root=tmp_path / "none")
    with pytest.raises(DatasetMissingError, match="vibench data fetch euroc"):
        loader.require_present()


def _room_bundle(micro_zip: bytes, bag_mb: int = 20) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf:
        zf.writestr("vicon_room1/V1_01_easy/V1_01_easy.bag", b"#ROSBAG V2.0\n" + bytes(bag_mb << 20))
        zf.writestr("vicon_room1/V1_01_easy/V1_01_easy.zip", micro_zip)
        zf.writestr("vicon_room1/V1_02_medium/V1_02_medium.bag", b"#ROSBAG V2.0\n" + bytes(bag_mb << 20))
    return buf.getvalue()


def _bundle_registry(tmp_path: Path, url: str, bundle: bytes, md5: str) -> Path:
    user = tmp_path / f"{md5[:6]}.yaml"
    user.write_text(
        "datasets:\n  euroc:\n    loader: euroc\n    sequences: {V1_01: V1_01_easy}\n"
        f"    download:\n      base: {url}/bitstreams/\n"
        "      bundles:\n"
        f"        vicon_room1.zip: {{path: 0001/content, size: {len(bundle)}, md5: '{md5}'}}\n"
        "      files: {V1_01: {path: vicon_room1/V1_01_easy/V1_01_easy.zip, in: vicon_room1.zip}}\n"
    )
    return user


@pytest.fixture
def bundle_server(micro_zip):
    bundle = _room_bundle(micro_zip)
    s = RangeServer({"/bitstreams/0001/content": bundle})
    yield s, bundle
    s.close()


def test_a_sequence_inside_a_remote_room_zip_is_fetched_alone_by_byte_ranges(
    bundle_server, micro_zip, tmp_path
):
    """EuRoC's current host: one zip per room holding <SEQ>/<SEQ>.zip and the bags. Only the
    sequence's zip is transferred (its directory read by a few ranges), its CRC-32 checked."""
    server, bundle = bundle_server
    md5 = hashlib.md5(bundle).hexdigest()  # noqa: S324 -- the publisher's checksum kind
    root = tmp_path / "euroc"
    res = run(
        "data",
        "fetch",
        "euroc",
        "--root",
        root,
        "--datasets",
        _bundle_registry(tmp_path, server.url, bundle, md5),
    )
    assert res.exit_code == 0, res.output
    assert "CRC-32 matches vicon_room1.zip's directory" in res.stderr and "trust on first use" in res.stderr
    assert len(list((root / "V1_01_easy" / "mav0" / "cam0" / "data").glob("*.png"))) == 95
    assert len(micro_zip) <= server.sent < len(micro_zip) + 300_000  # not the 40 MB of bags beside it
    assert not (root / ".vibench-fetch").exists()
    record = json.loads((root / "vibench-fetch.json").read_text())["files"]["V1_01/V1_01_easy.zip"]
    assert record["sha256"] == _sha(micro_zip) and record["member"] == "vicon_room1/V1_01_easy/V1_01_easy.zip"


def test_a_ranged_member_download_resumes_and_a_wrong_crc_is_refused(bundle_server, micro_zip, tmp_path):
    server, bundle = bundle_server
    registry = _bundle_registry(tmp_path, server.url, bundle, hashlib.md5(bundle).hexdigest())  # noqa: S324
    server.drop_after = 5_000_000
    root = tmp_path / "euroc"
    res = run("data", "fetch", "euroc", "--root", root, "--datasets", registry, "--retries", "0")
    one_line_error(res, "the same command continues from there")
    res = run("data", "fetch", "euroc", "--root", root, "--datasets", registry)
    assert res.exit_code == 0, res.output
    offset = bundle.index(micro_zip)
    assert server.ranges[-1] == f"bytes={offset + 5_000_000}-{offset + len(micro_zip) - 1}"
    # the member's bytes changed on the server: its CRC-32 no longer matches the directory
    i = bundle.index(micro_zip) + len(micro_zip) // 2
    server.files["/bitstreams/0001/content"] = bundle[:i] + b"\x00" * 16 + bundle[i + 16 :]
    res = run("data", "fetch", "euroc", "--root", tmp_path / "other", "--datasets", registry)
    one_line_error(res, "V1_01_easy.zip.zipped.bad", "CRC-32", "not used")
    assert not (tmp_path / "other" / "V1_01_easy").exists()


def test_whole_bundles_are_checked_against_the_publishers_md5(bundle_server, tmp_path):
    server, bundle = bundle_server
    md5 = hashlib.md5(bundle).hexdigest()  # noqa: S324 -- the publisher's checksum kind
    root = tmp_path / "euroc"
    res = run(
        "data",
        "fetch",
        "euroc",
        "--root",
        root,
        "--whole-bundles",
        "--datasets",
        _bundle_registry(tmp_path, server.url, bundle, md5),
    )
    assert res.exit_code == 0, res.output
    assert "md5 matches the registry" in res.stderr and "taken out of vicon_room1.zip" in res.stderr
    assert (
        server.sent == len(bundle)
        and len(list((root / "V1_01_easy" / "mav0" / "cam0" / "data").glob("*.png"))) == 95
    )
    assert not (root / ".vibench-fetch").exists()  # the bundle goes once its sequences are in place
    res = run(
        "data",
        "fetch",
        "euroc",
        "--root",
        tmp_path / "other",
        "--whole-bundles",
        "--datasets",
        _bundle_registry(tmp_path, server.url, bundle, "f" * 32),
    )
    one_line_error(res, "vicon_room1.zip.bad", "md5")
    assert not (tmp_path / "other" / "V1_01_easy").exists()


def test_an_interrupted_unpack_leaves_nothing_in_place_and_the_next_run_finishes(
    server, tmp_path, monkeypatch
):
    import vibench.data.fetch.unpack as unpack_module

    real = unpack_module.unpack

    def interrupted(archive, target, *args, **kwargs):
        real(archive, target, *args, **kwargs)  # everything written to staging ...
        raise KeyboardInterrupt  # ... and Ctrl-C before it is placed

    monkeypatch.setattr(unpack_module, "unpack", interrupted)
    root = tmp_path / "euroc"
    res = _fetch(root, server)
    one_line_error(res, "interrupted")
    assert not (root / "V1_01_easy").exists() and _present(root) == []
    assert (root / ".vibench-fetch" / "downloads" / "V1_01" / "V1_01_easy.zip").exists()  # verified, kept
    monkeypatch.setattr(unpack_module, "unpack", real)
    res = _fetch(root, server)
    assert res.exit_code == 0, res.output
    assert len(server.ranges) == 1  # the verified archive was not fetched again
    assert _present(root) == ["V1_01"]


def test_a_first_download_that_does_not_unpack_is_not_trusted(server, micro_zip, tmp_path):
    """Trust on first use records a sha256 only once its file unpacked and is in place: an error
    page served instead of the zip does not pin a wrong checksum for the next try."""
    root = tmp_path / "euroc"
    server.files["/V1_01_easy.zip"] = b"<html>503 Service Unavailable</html>"
    res = _fetch(root, server)
    one_line_error(res, "V1_01_easy.zip", "neither a zip nor a tar")
    record = root / "vibench-fetch.json"
    assert not record.exists() or "V1_01/V1_01_easy.zip" not in json.loads(record.read_text())["files"]
    bad = root / ".vibench-fetch" / "downloads" / "V1_01" / "V1_01_easy.zip.bad"
    assert bad.read_bytes() == b"<html>503 Service Unavailable</html>"  # set aside, named in the error
    assert str(bad) in res.stderr and not bad.with_suffix("").exists()
    server.files["/V1_01_easy.zip"] = micro_zip  # nothing deleted by hand: the same command again
    res = _fetch(root, server)
    assert res.exit_code == 0, res.output
    assert json.loads(record.read_text())["files"]["V1_01/V1_01_easy.zip"]["sha256"] == _sha(micro_zip)


def test_a_second_fetch_into_the_same_root_stops_at_once(server, tmp_path):
    from vibench.files.locks import run_lock

    root = tmp_path / "euroc"
    root.mkdir()
    with run_lock(root, "dataset root"):  # as a running fetch holds it
        code = (
            "import sys\nfrom vibench.cli import app\n"
            f"sys.argv = ['vibench', 'data', 'fetch', 'euroc', '-s', 'V1_01', '--root', {str(root)!r}, "
            f"'--from', {server.url!r}]\napp()"
        )
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode != 0 and "Traceback" not in res.stderr
    assert "in use by process" in res.stderr and "another vibench data fetch" in res.stderr
    assert server.ranges == []  # nothing fetched
