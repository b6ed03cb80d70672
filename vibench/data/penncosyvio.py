"""PennCOSYVIO reader.

The release ships sensor data as per-sensor zips and the ground truth in the GitHub repository;
where the release layout is uncertain, vibench reads exactly this (per sequence ``as``, ``af``, ``bs``,
``bf``)::

    <root>/ground_truth/<seq>/pose.txt              13 columns: t r11 r12 r13 tx r21 r22 r23 ty r31 r32 r33 tz
                                                    (seconds from the start; rig body -> world)
    <root>/visensor/<seq>/imu.txt                   t [s], acc x y z [m/s^2], gyro x y z [rad/s]
                                                    (accelerometer FIRST, the reverse of EuRoC)
    <root>/visensor/<seq>/timestamps_cameras.txt    one line per left frame: t [s]
                                                    (a leading frame index/name column is allowed)
    <root>/visensor/<seq>/left_cam_frames/          frame_0001.png, frame_0002.png, ... in frame order
    <root>/visensor/<seq>/camera.yaml               optional: EuRoC sensor.yaml keys (intrinsics,
                                                    resolution, T_BS camera -> body, rate_hz)
    <root>/visensor/<seq>/imu.yaml                  optional: EuRoC sensor.yaml keys (T_BS IMU -> body)

A flat layout ``<root>/<seq>/{pose.txt, imu.txt, timestamps_cameras.txt, left_cam_frames/}`` is read as
well. All PennCOSYVIO clocks count seconds from the start of the sequence; vibench stores them as int64
nanoseconds from that start. The body frame of the ground truth is the rig's (centre GoPro C2), not
the VI sensor's: without ``camera.yaml`` and ``imu.yaml`` the VI sensor's extrinsics are taken as
identity (PennCOSYVIO's extrinsic_calib page gives the real ones; vibench ships none), and then the
gyroscope's rotations (``gyro-integration``, ``gyro_residual``) are the VI sensor's, compared with
the rig's. With ``imu.yaml`` its ``T_BS`` turns the rates into the rig's frame
(:func:`vibench.inertial.body_rates`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vibench.data.euroc import matrix_field, read_sensor_yaml
from vibench.errors import InputFileError
from vibench.trajectory import read_penncosyvio
from vibench.trajectory.sequence import CameraStream, ImuStream, Sequence
from vibench.trajectory.text import read_matrix


def _dirs(root: Path, folder: str) -> tuple[Path, Path]:
    """(ground-truth folder, VI-sensor folder) of a sequence, in the split or the flat layout."""
    flat = root / folder
    if (flat / "pose.txt").exists() or (flat / "imu.txt").exists():
        return flat, flat
    return root / "ground_truth" / folder, root / "visensor" / folder


def groundtruth_path(root: Path, folder: str) -> Path:
    return _dirs(root, folder)[0] / "pose.txt"


def _seconds_to_ns(t: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def read_imu(path: Path) -> ImuStream:
    """``imu.txt`` (accelerometer first), with the IMU -> rig extrinsic of ``imu.yaml`` beside it
    where there is one (else identity)."""
    mat = read_matrix(path, None, (7,), "PennCOSYVIO imu.txt: t acc_x acc_y acc_z gyro_x gyro_y gyro_z")
    yaml_path = path.with_name("imu.yaml")
    meta = read_sensor_yaml(yaml_path) if yaml_path.exists() else {}
    t_ns = _seconds_to_ns(mat[:, 0])
    bad = np.flatnonzero(np.diff(t_ns) <= 0)
    if bad.size:
        raise InputFileError(path, "timestamps must increase strictly", int(bad[0]) + 2)
    rate = 1e9 / float(np.median(np.diff(t_ns))) if len(t_ns) > 1 else 200.0
    return ImuStream(
        t_ns=t_ns,
        gyro=mat[:, 4:7],
        accel=mat[:, 1:4],
        T_BS=matrix_field(meta, "T_BS", yaml_path),
        rate_hz=rate,
    )


def read_camera(folder: Path) -> CameraStream:
    stamps = folder / "timestamps_cameras.txt"
    if not stamps.exists():
        raise InputFileError(stamps, "no such file")
    t: list[float] = []
    with open(stamps, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, start=1):
            fields = line.split("#", 1)[0].replace(",", " ").split()
            if not fields:
                continue
            if len(fields) > 2:
                raise InputFileError(
                    stamps, f"expected 't' or 'index t', found {len(fields)} columns", lineno
                )
            try:
                t.append(float(fields[-1]))
            except ValueError:
                raise InputFileError(stamps, f"'{fields[-1]}' is not a number", lineno) from None
    t_ns = _seconds_to_ns(np.asarray(t))
    paths = [folder / "left_cam_frames" / f"frame_{i + 1:04d}.png" for i in range(len(t_ns))]
    yaml_path = folder / "camera.yaml"
    meta = read_sensor_yaml(yaml_path) if yaml_path.exists() else {}
    fx, fy, cx, cy = (float(v) for v in meta.get("intrinsics", [0, 0, 0, 0]))
    w, h = (int(v) for v in meta.get("resolution", [0, 0]))
    return CameraStream(
        t_ns=t_ns,
        paths=paths,
        intrinsics=(fx, fy, cx, cy),
        resolution=(w, h),
        T_BS=matrix_field(meta, "T_BS", yaml_path),
        rate_hz=float(meta.get("rate_hz", 20.0)),
        color="gray",
    )


def load_sequence(dataset: str, name: str, root: Path, folder: str) -> Sequence:
    gt_dir, vi_dir = _dirs(Path(root), folder)

    def groundtruth():
        traj = read_penncosyvio(gt_dir / "pose.txt")
        traj.t_ns = _seconds_to_ns(traj.t)
        return traj

    return Sequence(
        dataset=dataset,
        name=name,
        root=vi_dir,
        load_groundtruth=groundtruth,
        load_camera=lambda: read_camera(vi_dir) if (vi_dir / "timestamps_cameras.txt").exists() else None,
        load_imu=lambda: read_imu(vi_dir / "imu.txt") if (vi_dir / "imu.txt").exists() else None,
        meta={"layout": "penncosyvio"},
    )
