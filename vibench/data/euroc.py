"""Readers of the EuRoC ASL layout (also used for IndustryVI and the synthetic dataset).

Per sequence ``<root>/<SEQ>/mav0/``:

- ``cam0/data.csv`` (``#timestamp [ns],filename``), images in ``cam0/data/``, ``cam0/sensor.yaml``
  (``T_BS`` camera-to-body, ``rate_hz``, ``resolution``, ``intrinsics`` fu fv cu cv, distortion);
- ``imu0/data.csv`` (``#timestamp [ns],w_x,w_y,w_z [rad/s],a_x,a_y,a_z [m/s^2]``: gyro first),
  ``imu0/sensor.yaml`` (``T_BS``, ``rate_hz``, noise densities and random walks);
- ``state_groundtruth_estimate0/data.csv``: 17 columns (t, p, q w-first, v, b_w, b_a), body frame
  (TUM-VI's EuRoC export: ``mocap0/data.csv``, 8 columns t, p, q w-first, of the IMU).

A sequence without ``cam0`` still loads, for inertial-only methods.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from vibench.errors import InputFileError
from vibench.trajectory import read_euroc
from vibench.trajectory.sequence import CameraStream, ImuStream, Sequence
from vibench.trajectory.text import line_of_row

IMU_NOISE_KEYS = (
    "gyroscope_noise_density",
    "gyroscope_random_walk",
    "accelerometer_noise_density",
    "accelerometer_random_walk",
)


def read_sensor_yaml(path: Path) -> dict[str, Any]:
    """An EuRoC ``sensor.yaml`` (its OpenCV ``%YAML:1.0`` first line is not YAML and is skipped)."""
    import yaml

    if not path.exists():
        raise InputFileError(path, "no such file")
    text = path.read_text(encoding="utf-8", errors="replace")  # binary: a YAML error naming it
    if text.startswith("%YAML"):
        text = text.split("\n", 1)[1] if "\n" in text else ""
    try:
        data = yaml.safe_load(text) or {}
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        raise InputFileError(
            path, f"not valid YAML ({exc.__class__.__name__})", None if line is None else line + 2
        ) from None
    if not isinstance(data, dict):
        raise InputFileError(path, "expected a mapping of sensor fields")
    return data


def matrix_field(data: dict[str, Any], key: str, path: Path) -> np.ndarray:
    value = data.get(key)
    if value is None:
        return np.eye(4)
    try:
        arr = np.asarray(value["data"] if isinstance(value, dict) else value, dtype=float)
        return arr.reshape(4, 4)
    except (KeyError, TypeError, ValueError):
        raise InputFileError(path, f"field '{key}' is not a 4x4 matrix") from None


def _csv_table(path: Path, ncols: int, what: str) -> tuple[np.ndarray, list[list[str]]]:
    """Rows of a comma-separated file with ``#`` header: (int64 first column, other fields)."""
    if not path.exists():
        raise InputFileError(path, "no such file")
    stamps: list[int] = []
    rest: list[list[str]] = []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, start=1):
            text = line.strip()
            if not text or text.startswith("#"):
                continue
            fields = [f.strip() for f in text.split(",")]
            if len(fields) != ncols:
                raise InputFileError(path, f"expected {ncols} columns ({what}), found {len(fields)}", lineno)
            try:
                stamps.append(int(fields[0]))
            except ValueError:
                raise InputFileError(
                    path, f"timestamp '{fields[0]}' is not an integer (ns)", lineno
                ) from None
            rest.append(fields[1:])
    if not stamps:
        raise InputFileError(path, "no data rows")
    t = np.asarray(stamps, dtype=np.int64)
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        raise InputFileError(
            path, "timestamps must increase strictly", line_of_row(path, ",", int(bad[0]) + 1)
        )
    return t, rest


def read_camera(folder: Path, color: str = "gray") -> CameraStream:
    """``cam0``: timestamps, image paths (not checked here; see ``vibench data check``), calibration."""
    csv = folder / "data.csv"
    t_ns, rows = _csv_table(csv, 2, "#timestamp [ns],filename")
    meta = read_sensor_yaml(folder / "sensor.yaml") if (folder / "sensor.yaml").exists() else {}
    ypath = folder / "sensor.yaml"
    intr = meta.get("intrinsics", [0.0, 0.0, 0.0, 0.0])
    res = meta.get("resolution", [0, 0])
    try:
        fx, fy, cx, cy = (float(v) for v in intr)
        width, height = (int(v) for v in res)
    except (TypeError, ValueError):
        raise InputFileError(ypath, "intrinsics must be [fu, fv, cu, cv], resolution [w, h]") from None
    return CameraStream(
        t_ns=t_ns,
        paths=[folder / "data" / r[0] for r in rows],
        intrinsics=(fx, fy, cx, cy),
        resolution=(width, height),
        T_BS=matrix_field(meta, "T_BS", ypath),
        rate_hz=float(meta.get("rate_hz", 20.0)),
        distortion=tuple(float(v) for v in meta.get("distortion_coefficients", ()) or ()),
        distortion_model=str(meta.get("distortion_model", "none")),
        color=str(meta.get("color", color)),
    )


def read_imu(folder: Path) -> ImuStream:
    """``imu0``: gyro first, then accelerometer (EuRoC column order)."""
    csv = folder / "data.csv"
    t_ns, rows = _csv_table(csv, 7, "#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z")
    try:
        values = np.asarray(rows, dtype=np.float64)
    except ValueError:
        for i, r in enumerate(rows):
            try:
                np.asarray(r, dtype=np.float64)
            except ValueError:
                raise InputFileError(csv, "non-numeric IMU value", line_of_row(csv, ",", i)) from None
        raise
    if not np.isfinite(values).all():
        i = int(np.flatnonzero(~np.isfinite(values).all(axis=1))[0])
        raise InputFileError(csv, "NaN or inf IMU value", line_of_row(csv, ",", i))
    meta = read_sensor_yaml(folder / "sensor.yaml") if (folder / "sensor.yaml").exists() else {}
    noise = {k: float(meta[k]) for k in IMU_NOISE_KEYS if k in meta}
    return ImuStream(
        t_ns=t_ns,
        gyro=values[:, 0:3],
        accel=values[:, 3:6],
        T_BS=matrix_field(meta, "T_BS", folder / "sensor.yaml"),
        rate_hz=float(meta.get("rate_hz", 200.0)),
        noise=noise,
    )


GROUNDTRUTH = "state_groundtruth_estimate0"


def groundtruth_path(mav0: Path, folder: str = GROUNDTRUTH) -> Path:
    """The ground-truth csv: EuRoC's ``state_groundtruth_estimate0``; TUM-VI's export has ``mocap0``."""
    return mav0 / folder / "data.csv"


def load_sequence(
    dataset: str,
    name: str,
    seq_root: Path,
    *,
    camera: str = "cam0",
    imu: str = "imu0",
    color: str = "gray",
    groundtruth: str = GROUNDTRUTH,
) -> Sequence:
    """A lazily loaded EuRoC-layout sequence rooted at ``<seq_root>`` (the folder holding ``mav0``)."""
    mav0 = seq_root / "mav0" if (seq_root / "mav0").is_dir() else seq_root
    cam_dir, imu_dir = mav0 / camera, mav0 / imu
    return Sequence(
        dataset=dataset,
        name=name,
        root=seq_root,
        load_groundtruth=lambda: read_euroc(groundtruth_path(mav0, groundtruth)),
        load_camera=lambda: read_camera(cam_dir, color) if (cam_dir / "data.csv").exists() else None,
        load_imu=lambda: read_imu(imu_dir) if (imu_dir / "data.csv").exists() else None,
        meta={"layout": "euroc", "mav0": str(mav0)},
    )
