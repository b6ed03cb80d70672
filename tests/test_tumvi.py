"""TUM-VI through `vibench data fetch tumvi`: a tar in the publisher's EuRoC-format export layout
(``dataset-<seq>_512_16/mav0/{cam0,imu0,mocap0}``, 16-bit PNGs, the mocap0 ground truth of 8
columns, a ``dso/`` folder beside) built from the real micro EuRoC sequence, served with its
``.md5`` beside it from a local server."""

from __future__ import annotations

import hashlib
import io
import tarfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from local_server import RangeServer
from test_fetch import one_line_error

from conftest import shared
from plot_fixtures import run

NAME = "dataset-room2_512_16"


def _add(tf: tarfile.TarFile, name: str, data: bytes) -> None:
    info = tarfile.TarInfo(name)
    info.size = len(data)
    tf.addfile(info, io.BytesIO(data))


def tumvi_tar(micro: Path, images: int = 20) -> tuple[bytes, list[np.ndarray]]:
    """The export's tar of the micro sequence's first ``images`` frames; and those frames (8 bits)."""
    mav0 = micro / "mav0"
    buf = io.BytesIO()
    frames = []
    with tarfile.open(fileobj=buf, mode="w") as tf:
        rows = [
            r for r in (mav0 / "cam0" / "data.csv").read_text().splitlines() if r and not r.startswith("#")
        ]
        rows = rows[:images]
        _add(
            tf, f"{NAME}/mav0/cam0/data.csv", ("#timestamp [ns],filename\n" + "\n".join(rows) + "\n").encode()
        )
        _add(tf, f"{NAME}/mav0/cam0/sensor.yaml", (mav0 / "cam0" / "sensor.yaml").read_bytes())
        for row in rows:
            png = row.split(",")[1].strip()
            gray = cv2.imread(str(mav0 / "cam0" / "data" / png), cv2.IMREAD_GRAYSCALE)
            frames.append(gray)
            ok, enc = cv2.imencode(".png", gray.astype(np.uint16) * 257)  # 16 bits, linear
            assert ok
            _add(tf, f"{NAME}/mav0/cam0/data/{png}", enc.tobytes())
        _add(tf, f"{NAME}/mav0/imu0/data.csv", (mav0 / "imu0" / "data.csv").read_bytes())
        gt = (mav0 / "state_groundtruth_estimate0" / "data.csv").read_text().splitlines()
        mocap = [
            "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []"
        ]
        mocap += [",".join(r.split(",")[:8]) for r in gt if r and not r.startswith("#")]
        _add(tf, f"{NAME}/mav0/mocap0/data.csv", ("\n".join(mocap) + "\n").encode())
        _add(tf, f"{NAME}/dso/camchain.yaml", b"cam0: {}\n")
    return buf.getvalue(), frames


@pytest.fixture(scope="module")
def tar_and_frames():
    return tumvi_tar(shared("euroc/V1_01_easy_micro"))


def test_tumvi_fetch_checks_the_publishers_md5_and_reads_16_bit_images(tar_and_frames, tmp_path):
    data, frames = tar_and_frames
    md5 = hashlib.md5(data).hexdigest()  # noqa: S324 -- the publisher's checksum kind
    server = RangeServer({f"/{NAME}.tar": data, f"/{NAME}.tar.md5": f"{md5}  {NAME}.tar\n".encode()})
    try:
        root = tmp_path / "tumvi"
        res = run("data", "fetch", "tumvi", "-s", "room2", "--root", root, "--from", server.url)
        assert res.exit_code == 0, res.output
        assert "md5 matches the publisher's .md5 file" in res.stderr
        assert "room2" in res.stdout and "ok" in res.stdout  # `vibench data check`
        assert (root / NAME / "mav0" / "mocap0" / "data.csv").exists() and (root / NAME / "dso").is_dir()

        from vibench.data.loaders import open_dataset
        from vibench.samples.cache import decode_image

        seq = open_dataset("tumvi", data_root=root).sequence("room2")
        cam = seq.camera
        assert len(cam) == 20 and len(seq.groundtruth.t) == 95
        first = decode_image(cam.paths[0], (752, 480), "gray")
        assert first.dtype == np.uint8 and np.array_equal(first[..., 0], frames[0])  # 16 -> 8 bits exactly
        # a publisher's .md5 that does not match: refused, nothing in place
        server.files[f"/{NAME}.tar.md5"] = b"0123456789abcdef0123456789abcdef  x.tar\n"
        res = run("data", "fetch", "tumvi", "-s", "room2", "--root", tmp_path / "b", "--from", server.url)
        one_line_error(res, f"{NAME}.tar.bad", "the publisher's .md5 file")
        assert not (tmp_path / "b" / NAME).exists()
        # no .md5 at a mirror: fetched, with its sha256 recorded (trust on first use), and said so
        del server.files[f"/{NAME}.tar.md5"]
        res = run("data", "fetch", "tumvi", "-s", "room2", "--root", tmp_path / "c", "--from", server.url)
        assert res.exit_code == 0, res.output
        assert (
            "no dataset-room2_512_16.tar.md5 beside it" in res.stderr and "trust on first use" in res.stderr
        )
    finally:
        server.close()


def test_tumvi_registers_only_sequences_with_full_ground_truth():
    from vibench.data.registry import get_dataset

    cfg = get_dataset("tumvi")
    assert list(cfg.sequences) == [f"room{i}" for i in range(1, 7)]
    assert set(cfg.splits) == {"apr", "rpr"} and cfg.splits["rpr"]["default"].test == ("room5", "room6")
    assert cfg.download is not None and all(
        f.strip == 1 and f.md5_file for fs in cfg.download.files.values() for f in fs
    )
