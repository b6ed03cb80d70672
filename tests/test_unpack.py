"""Safe unpacking (``vibench.data.fetch.unpack``): every member is checked before anything is written."""

from __future__ import annotations

import io
import tarfile
import zipfile

import pytest

from vibench.data.fetch.unpack import scan, unpack
from vibench.errors import InputFileError


def _tar(path, members):
    with tarfile.open(path, "w") as tf:
        for info, data in members:
            tf.addfile(info, io.BytesIO(data) if data is not None else None)
    return path


def _file(name, data=b"x"):
    info = tarfile.TarInfo(name)
    info.size = len(data)
    return info, data


def _link(name, target, kind=tarfile.SYMTYPE):
    info = tarfile.TarInfo(name)
    info.type, info.linkname = kind, target
    return info, None


def test_a_tar_with_strip_unpacks_below_its_top_folder(tmp_path):
    tar = _tar(
        tmp_path / "a.tar",
        [
            _file("dataset-room1/mav0/imu0/data.csv", b"1,2"),
            _link("dataset-room1/mav0/cam1", "imu0"),
            _file("dataset-room1/._junk"),
        ],
    )
    assert unpack(tar, tmp_path / "out", strip=1) == 1
    assert (tmp_path / "out" / "mav0" / "imu0" / "data.csv").read_bytes() == b"1,2"
    assert (tmp_path / "out" / "mav0" / "cam1").is_symlink()  # a link inside the folder is kept
    assert not (tmp_path / "out" / "._junk").exists()


@pytest.mark.parametrize(
    ("members", "says"),
    [
        ([_file("a/ok.txt"), _link("a/out", "../../etc")], "outside the folder"),
        ([_file("a/ok.txt"), _link("a/abs", "/etc/passwd")], "outside the folder"),
        ([_file("a/ok.txt"), _link("a/hard", "/etc/passwd", tarfile.LNKTYPE)], "not a file of the archive"),
        ([_file("a/../../x.txt")], "leads out of the folder"),
        ([_file("/x.txt")], "absolute path"),
    ],
)
def test_unsafe_tar_members_refuse_the_archive_before_anything_is_written(tmp_path, members, says):
    tar = _tar(tmp_path / "bad.tar", members)
    with pytest.raises(InputFileError, match=says):
        unpack(tar, tmp_path / "out")
    assert not (tmp_path / "out").exists() and not (tmp_path / "x.txt").exists()


def test_devices_are_refused_and_a_zip_symlink_out_is_refused(tmp_path):
    dev = tarfile.TarInfo("a/dev")
    dev.type = tarfile.CHRTYPE
    with pytest.raises(InputFileError, match="device or FIFO"):
        scan(_tar(tmp_path / "d.tar", [(dev, None)]))
    zpath = tmp_path / "l.zip"
    with zipfile.ZipFile(zpath, "w") as zf:
        info = zipfile.ZipInfo("mav0/link")
        info.external_attr = 0o120777 << 16
        zf.writestr(info, "../../outside")
    with pytest.raises(InputFileError, match="outside the folder"):
        scan(zpath)


def test_not_an_archive_and_a_truncated_one_name_the_file(tmp_path):
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not an archive")
    with pytest.raises(InputFileError, match="junk.zip.*neither a zip nor a tar"):
        scan(junk)
    tar = _tar(tmp_path / "t.tar", [_file("a/big.bin", bytes(100_000))])
    tar.write_bytes(tar.read_bytes()[:50_000])
    with pytest.raises(InputFileError, match="t.tar"):
        unpack(tar, tmp_path / "out")


def test_a_chain_of_links_that_leads_out_is_refused_and_nothing_lands_outside(tmp_path):
    """Each link alone stays inside; together they point at the folder's parent."""
    tar = _tar(tmp_path / "chain.tar", [_file("x/a.txt"), _link("x/up", ".."), _link("x/esc", "up/..")])
    out = tmp_path / "sub" / "out"
    with pytest.raises(InputFileError, match="leads out of the folder through other links"):
        unpack(tar, out)
    assert not (out / "x" / "esc").exists() and not (out / "x" / "up").is_symlink()


@pytest.mark.parametrize(
    "members",
    [
        [_link("x/up", ".."), _link("x/esc", "up/.."), _file("x/esc/EVIL")],  # a file through links
        [_link("x/f", "g"), _file("x/f")],  # a file over a link
    ],
)
def test_nothing_is_written_through_or_over_a_link_of_the_archive(tmp_path, members):
    tar = _tar(tmp_path / "through.tar", members)
    with pytest.raises(InputFileError, match="lies in or replaces the link"):
        unpack(tar, tmp_path / "sub" / "out")
    assert not (tmp_path / "sub" / "EVIL").exists() and not (tmp_path / "sub" / "out").exists()


def test_a_member_twice_and_a_hard_link_to_a_link_are_refused(tmp_path):
    with pytest.raises(InputFileError, match="appears twice"):
        scan(_tar(tmp_path / "dup.tar", [_file("a/b"), _file("a/b", b"other")]))
    with pytest.raises(InputFileError, match="not a file of the archive"):
        scan(
            _tar(tmp_path / "hl.tar", [_link("a/s", "b"), _file("a/b"), _link("a/h", "a/s", tarfile.LNKTYPE)])
        )
