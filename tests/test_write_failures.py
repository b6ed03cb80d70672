"""A write the system refuses (a full disk, a quota, a read-only or forbidden folder): one error
naming the file and the cause, no temporary file left, the old file as it was; through the command
line one ``error:`` line and a non-zero exit, never torch's ``inline_container.cc`` traceback.

No disk is filled: the file's ``write`` (or ``fsync``, or the temporary file's creation) raises the
OSError a full disk raises.
"""

from __future__ import annotations

import errno
import io
import os
from pathlib import Path

import pytest

from vibench.errors import OutputFileError
from vibench.files.atomic import atomic_open, write_text_atomic

ENOSPC = os.strerror(errno.ENOSPC)  # "No space left on device"


class FullDisk(io.FileIO):
    """A file on a disk that is full after ``room`` bytes."""

    room = 100

    def write(self, data):  # type: ignore[override]
        if self.tell() + len(data) > self.room:
            raise OSError(errno.ENOSPC, ENOSPC)
        return super().write(data)


def fill_disk(monkeypatch, room: int = 100, modes: str = "wb") -> None:
    """Files ``atomic_open`` opens in one of ``modes`` (all: ``"w wb"``) hold ``room`` bytes."""
    fdopen = os.fdopen

    def full_fdopen(fd, mode="r", *args, **kwargs):
        if mode not in modes.split():
            return fdopen(fd, mode, *args, **kwargs)
        raw = FullDisk(fd, "w")
        raw.room = room
        buffered = io.BufferedWriter(raw)
        return buffered if "b" in mode else io.TextIOWrapper(buffered, **kwargs)

    monkeypatch.setattr(os, "fdopen", full_fdopen)


def _temporaries(folder: Path) -> list[Path]:
    return sorted(folder.glob(".*.tmp"))


@pytest.mark.parametrize("size", [10, 100_000])  # fails when the buffer is flushed / while writing
def test_a_full_disk_keeps_the_old_file(tmp_path, monkeypatch, size):
    path = tmp_path / "out.txt"
    path.write_text("old\n")
    fill_disk(monkeypatch, room=5, modes="w")
    with pytest.raises(OutputFileError) as err:
        write_text_atomic(path, "x" * size)
    assert str(err.value) == f"{path}: cannot write ({ENOSPC})"
    assert path.read_text() == "old\n" and _temporaries(tmp_path) == []


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES])
def test_a_refused_fsync_or_temporary_names_the_file_not_the_temporary(tmp_path, monkeypatch, code):
    path = tmp_path / "out.txt"
    path.write_text("old\n")

    def refuse_fsync(fd):
        raise OSError(code, os.strerror(code))

    monkeypatch.setenv("VIBENCH_FSYNC", "1")  # the suite turns fsync off; this test needs it
    with monkeypatch.context() as mp:
        mp.setattr(os, "fsync", refuse_fsync)
        with pytest.raises(OutputFileError) as err:
            write_text_atomic(path, "new\n")
    assert str(err.value) == f"{path}: cannot write ({os.strerror(code)})"
    assert path.read_text() == "old\n" and _temporaries(tmp_path) == []
    real_open = os.open

    def refuse_temporaries(name, flags, mode=0o777, **kwargs):
        if str(name).endswith(".tmp"):
            raise OSError(code, os.strerror(code), str(name))
        return real_open(name, flags, mode, **kwargs)

    with monkeypatch.context() as mp:
        mp.setattr(os, "open", refuse_temporaries)
        with pytest.raises(OutputFileError) as err:
            write_text_atomic(path, "new\n")
    assert str(err.value) == f"{path}: cannot write ({os.strerror(code)})"  # not the .tmp name
    assert path.read_text() == "old\n"


def test_other_errors_pass_unchanged(tmp_path):
    path = tmp_path / "out.txt"
    with pytest.raises(ValueError, match="not mine"):
        with atomic_open(path) as fh:
            fh.write("half")
            raise ValueError("not mine")
    with pytest.raises(FileNotFoundError):  # an error on another file is that file's error
        with atomic_open(path) as fh:
            fh.write((tmp_path / "absent.txt").read_text())
    with pytest.raises(PermissionError):
        with atomic_open(path) as fh:
            raise PermissionError(errno.EACCES, "Permission denied", str(tmp_path / "other"))
    assert not path.exists() and _temporaries(tmp_path) == []


# ----------------------------------------------------------------------------- checkpoints


def test_a_checkpoint_on_a_full_disk_is_one_error_and_the_old_one_stays(tmp_path, monkeypatch):
    torch = pytest.importorskip("torch")
    from vibench.engine.runs import checkpoint as ckpt

    path = tmp_path / "last.pt"
    ckpt.save(path, {"model": {"w": torch.zeros(3)}, "epoch": 1})
    before = path.read_bytes()
    with monkeypatch.context() as mp:  # torch raises inline_container.cc's RuntimeError here
        fill_disk(mp, room=600)
        with pytest.raises(OutputFileError) as err:
            ckpt.save(path, {"model": {"w": torch.zeros(100_000)}, "epoch": 2})
    assert str(err.value) == f"{path}: cannot write ({ENOSPC})"
    assert path.read_bytes() == before and _temporaries(tmp_path) == []
    # torch's own message, without the OSError behind it
    message = (
        "[enforce fail at inline_container.cc:626] . PytorchStreamWriter failed writing "
        "file data/0: file write failed"
    )

    def failing_save(obj, fh):
        fh.write(b"PK\x03\x04 half a zip")
        raise RuntimeError(message)

    monkeypatch.setattr(torch, "save", failing_save)
    with pytest.raises(OutputFileError) as err:
        ckpt.save(path, {"model": {}, "epoch": 3})
    assert str(err.value) == (
        f"{path}: cannot write the checkpoint (torch: [enforce fail at "
        "inline_container.cc:626] . PytorchStreamWriter failed writing file "
        "data/0: file write failed)"
    )
    assert ckpt.load(path)["epoch"] == 1 and _temporaries(tmp_path) == []

    def buggy_save(obj, fh):
        raise RuntimeError("bug")

    monkeypatch.setattr(torch, "save", buggy_save)
    with pytest.raises(RuntimeError, match="^bug$"):  # not a write failure: not hidden as one
        ckpt.save(path, {"model": {}, "epoch": 3})


def test_train_on_a_full_disk_exits_with_one_line_and_keeps_last_pt(tiny, monkeypatch):
    pytest.importorskip("torch")
    from typer.testing import CliRunner

    from conftest import TINY_SETS
    from vibench.cli import app
    from vibench.engine.runs import checkpoint as ckpt

    kept = {}
    save = ckpt.save

    def fill_before_epoch_2(path, state):  # the disk fills up after epoch 1 was committed
        if path.name == "last.pt" and state["epoch"] == 2:
            kept[path] = path.read_bytes()
            fill_disk(monkeypatch, room=4096)  # every checkpoint is larger
        save(path, state)

    monkeypatch.setattr(ckpt, "save", fill_before_epoch_2)
    res = CliRunner().invoke(
        app,
        [
            "train",
            "-m",
            "imunet",
            "-d",
            "tiny",
            "--epochs",
            "2",
            "--batch-size",
            "8",
            "-q",
            "--no-eval",
            "--out",
            str(tiny / "runs"),
            *sum((["--set", s] for s in TINY_SETS), []),
        ],
    )
    assert res.exit_code == 1, res.output
    assert isinstance(res.exception, SystemExit), res.exception  # nothing escaped: no traceback
    ((last, before),) = kept.items()
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert lines == [f"error: {last}: cannot write ({ENOSPC})"], res.stderr
    assert last.read_bytes() == before and ckpt.load(last)["epoch"] == 1
    assert list((tiny / "runs").rglob("*.tmp")) == []


# ----------------------------------------------------------------------------- the image cache


def test_an_image_cache_on_a_full_disk_is_one_error_not_a_sigbus(tiny, monkeypatch):
    from vibench.samples.cache import cached_images

    if not hasattr(os, "posix_fallocate"):
        pytest.skip("no posix_fallocate on this system: the cache cannot reserve its space")
    images = sorted((tiny / "tiny" / "s1" / "mav0" / "cam0" / "data").glob("*.png"))
    folder = tiny / "cache"

    def full(fd, offset, length):
        raise OSError(errno.ENOSPC, ENOSPC)

    with monkeypatch.context() as mp:
        mp.setattr(os, "posix_fallocate", full)
        with pytest.raises(OutputFileError) as err:
            cached_images(images, key="tiny/s1", size=32, cache_dir=folder)
    name, sep, cause = str(err.value).partition(": cannot write ")
    assert Path(name).parent == folder and Path(name).suffix == ".npy" and cause == f"({ENOSPC})"
    assert list(folder.iterdir()) == []  # no temporary file, no cache
    store = cached_images(images, key="tiny/s1", size=32, cache_dir=folder)
    assert store.path == Path(name) and store.array.shape == (80, 32, 32, 1)


def test_fsync_can_be_turned_off_and_the_rename_stays_atomic(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(os, "fsync", lambda fd: calls.append(fd))
    monkeypatch.setenv("VIBENCH_FSYNC", "1")
    write_text_atomic(tmp_path / "a.txt", "a\n")
    assert len(calls) == 2  # the file, then its folder
    monkeypatch.setenv("VIBENCH_FSYNC", "0")
    write_text_atomic(tmp_path / "b.txt", "b\n")
    assert len(calls) == 2 and (tmp_path / "b.txt").read_text() == "b\n"
    assert _temporaries(tmp_path) == []
