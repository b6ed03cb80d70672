"""The real-image path, end to end: the real micro EuRoC sequence (95 real 752x480 8-bit grayscale
camera images, real IMU and ground truth on one clock) fetched from a local server by `vibench
data fetch`, split by time (first 3.25 s train, last 1.5 s test), then PoseNet and FlowNet trained
for an epoch on the real images, `predict`, `eval`, `table`. The MAV has not taken off in these
4.7 s (1.7 cm of path), so an SE(3)-aligned ATE is degenerate here: the checks are of the
mechanics (decode, channels, resize, stream alignment) and of what the numbers can say (median
errors, relative errors, finite and as many as frames)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest
from local_server import RangeServer
from test_fetch import zip_folder

from conftest import shared
from plot_fixtures import run

SPLIT_NS = 3_225_000_000  # train before first camera stamp + 3.225 s (between two frames), test after


def _rows(path: Path) -> tuple[str, list[str]]:
    lines = path.read_text().splitlines()
    return lines[0], [r for r in lines[1:] if r and not r.startswith("#")]


def split_by_time(seq: Path, root: Path) -> None:
    """``seq`` (a fetched EuRoC folder) as two sequences ``early`` and ``late`` of ``root``, cut
    at ``SPLIT_NS`` after the first frame: every stream's rows by their stamps, images linked."""
    mav0 = seq / "mav0"
    t0 = int(_rows(mav0 / "cam0" / "data.csv")[1][0].split(",")[0])
    cut = t0 + SPLIT_NS
    for name, keep in (("early", lambda t: t < cut), ("late", lambda t: t >= cut)):
        out = root / name / "mav0"
        for stream in ("cam0", "imu0", "state_groundtruth_estimate0"):
            (out / stream).mkdir(parents=True)
            (out / stream / "sensor.yaml").write_bytes((mav0 / stream / "sensor.yaml").read_bytes())
            header, rows = _rows(mav0 / stream / "data.csv")
            if stream == "imu0":  # keep IMU a little beyond the frames, as the recording has
                lo, hi = (
                    (t0 - 500_000_000, cut + 100_000_000) if name == "early" else (cut - 100_000_000, 2**62)
                )
                kept = [r for r in rows if lo <= int(r.split(",")[0]) < hi]
            else:
                kept = [r for r in rows if keep(int(r.split(",")[0]))]
            (out / stream / "data.csv").write_text(header + "\n" + "\n".join(kept) + "\n")
            if stream == "cam0":
                (out / "cam0" / "data").mkdir()
                for r in kept:
                    png = r.split(",")[1].strip()
                    os.symlink(mav0 / "cam0" / "data" / png, out / "cam0" / "data" / png)


def test_posenet_and_flownet_train_predict_and_score_on_real_euroc_images(tmp_path, monkeypatch):
    micro = shared("euroc/V1_01_easy_micro")
    server = RangeServer({"/V1_01_easy.zip": zip_folder(micro)})
    try:
        fetched = tmp_path / "euroc"
        res = run("data", "fetch", "euroc", "-s", "V1_01", "--root", fetched, "--from", server.url)
        assert res.exit_code == 0, res.output
    finally:
        server.close()
    split_by_time(fetched / "V1_01_easy", tmp_path / "micro")
    registry = tmp_path / "micro.yaml"
    registry.write_text(
        f"datasets:\n  micro:\n    loader: euroc\n    root: {tmp_path / 'micro'}\n"
        "    rates: {camera: 20, imu: 200, groundtruth: 20}\n"
        "    sequences: [early, late]\n"
        "    splits:\n      apr: {default: {train: [early], test: [late]}}\n"
        "      rpr: {default: {train: [early], test: [late]}}\n"
        "    validation: {fraction: 0.2}\n"
    )
    monkeypatch.setenv("VIBENCH_DATASETS", str(registry))
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "cache"))
    check = run("data", "check", "micro")
    assert check.exit_code == 0, check.output

    # decode, channels, resize: the loader's image is cv2's INTER_AREA resize of the real file
    from vibench.data.loaders import open_dataset
    from vibench.samples.cache import decode_image

    seq = open_dataset("micro").sequence("early")
    cam = seq.camera
    assert cam.color == "gray" and cam.resolution == (752, 480) and len(cam) == 65
    raw = cv2.imread(str(cam.paths[10]), cv2.IMREAD_UNCHANGED)
    assert raw.shape == (480, 752) and raw.dtype == np.uint8  # real EuRoC: one 8-bit channel
    img = decode_image(cam.paths[10], 32, "gray")
    assert img.shape == (32, 32, 1)
    assert np.array_equal(img[..., 0], cv2.resize(raw, (32, 32), interpolation=cv2.INTER_AREA))
    # camera, IMU and ground truth on one clock: the ground truth is at the camera stamps (to 256 ns:
    # open_vins wrote them through float64, which cannot hold 1.4e18 ns exactly), so the pose at
    # each frame is its own ground-truth row; ~10 IMU samples per frame interval
    gt = seq.groundtruth
    stamps = cam.t_ns[seq.frame_index]
    assert len(stamps) == len(gt.t_ns) and np.abs(stamps - gt.t_ns).max() <= 256
    assert np.allclose(seq.frame_poses.xyz, gt.xyz, atol=1e-9)
    per_frame = np.diff(np.searchsorted(seq.imu.t_ns, cam.t_ns))
    assert per_frame.min() >= 9 and per_frame.max() <= 11

    sets = ["--set", "image_size=32", "--set", "width=0.25", "--set", "max_batches=2"]
    runs = tmp_path / "runs"
    for method, task in (("posenet", "apr"), ("flownet", "rpr")):
        res = run(
            "train",
            "-m",
            method,
            "-d",
            "micro",
            "--task",
            task,
            "--epochs",
            "1",
            "--batch-size",
            "4",
            "--out",
            runs,
            "--no-eval",
            "-q",
            *sets,
        )
        assert res.exit_code == 0, res.output
    run_dirs = sorted(p.parent for p in runs.rglob("config.json"))
    assert len(run_dirs) == 2
    for run_dir in run_dirs:
        res = run("predict", run_dir)
        assert res.exit_code == 0, res.output
        pred = run_dir / "predictions" / "late.tum"
        rows = np.loadtxt(pred, comments="#")
        assert rows.shape == (30, 8) and np.isfinite(rows).all()  # one pose per real test frame
        assert np.allclose(np.linalg.norm(rows[:, 4:], axis=1), 1.0)
    records = tmp_path / "records.json"
    res = run(
        "eval",
        *[d / "predictions" for d in run_dirs],
        "-m",
        "ate",
        "-m",
        "rpe",
        "--align",
        "none",
        "-f",
        "json",
        "-o",
        records,
    )
    assert res.exit_code == 0, res.output
    data = json.loads(records.read_text())
    assert {r["method"] for r in data} == {"posenet", "flownet"} and {r["metric"] for r in data} == {
        "ate",
        "rpe",
    }
    for r in data:  # every real test frame matched (a pair per consecutive frames for rpe), finite
        assert (
            r["pairs"] == 30
            and r["count"] == (30 if r["metric"] == "ate" else 29)
            and np.isfinite([r["rmse"], r["median"]]).all()
        )
    table = run("table", records)
    assert table.exit_code == 0, table.output
    assert "posenet" in table.stdout and "flownet" in table.stdout


pytestmark = pytest.mark.filterwarnings("ignore::vibench.trajectory.sequence.SequenceWarning")
