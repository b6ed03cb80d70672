"""The :class:`Sequence` a dataset loader returns: camera, IMU and ground truth of one recording.

Conventions (docs/architecture.md, "Conventions"): timestamps are int64 nanoseconds (``t_ns``),
never passed through float64 before differencing; quaternions are xyzw; poses are body-to-world
``T_WB``; ``T_BS`` is the sensor-to-body extrinsic (EuRoC ``sensor.yaml``: a point in the sensor
frame maps to the body frame).

Streams are loaded lazily: constructing a Sequence reads nothing; the first access to ``camera``,
``imu`` or ``groundtruth`` reads the files once and caches them.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from vibench.trajectory import Trajectory, interpolate


class SequenceWarning(UserWarning):
    """Data that vibench dropped or repaired while loading a sequence."""


@dataclass
class CameraStream:
    t_ns: np.ndarray  # (N,) int64
    paths: list[Path]  # image file per frame
    intrinsics: tuple[float, float, float, float]  # fx, fy, cx, cy (pixels)
    resolution: tuple[int, int]  # width, height
    T_BS: np.ndarray = field(default_factory=lambda: np.eye(4))  # camera -> body
    rate_hz: float = 20.0
    distortion: tuple[float, ...] = ()
    distortion_model: str = "none"
    color: str = "gray"  # "gray" | "rgb"

    def __len__(self) -> int:
        return len(self.t_ns)


@dataclass
class ImuStream:
    t_ns: np.ndarray  # (M,) int64
    gyro: np.ndarray  # (M, 3) rad/s, sensor frame
    accel: np.ndarray  # (M, 3) m/s^2, specific force, sensor frame
    T_BS: np.ndarray = field(default_factory=lambda: np.eye(4))  # imu -> body
    rate_hz: float = 200.0
    noise: dict[str, float] = field(default_factory=dict)  # EuRoC sensor.yaml noise keys

    def __len__(self) -> int:
        return len(self.t_ns)


@dataclass
class Sequence:
    """One recording. Loaders pass callables; the streams are read on first access."""

    dataset: str
    name: str
    root: Path
    load_groundtruth: Callable[[], Trajectory]
    load_camera: Callable[[], CameraStream | None] = lambda: None
    load_imu: Callable[[], ImuStream | None] = lambda: None
    meta: dict[str, Any] = field(default_factory=dict)

    @cached_property
    def groundtruth(self) -> Trajectory:
        return self.load_groundtruth()

    @cached_property
    def camera(self) -> CameraStream | None:
        return self.load_camera()

    @cached_property
    def imu(self) -> ImuStream | None:
        return self.load_imu()

    @property
    def has_camera(self) -> bool:
        return self.camera is not None and len(self.camera) > 0

    @property
    def has_imu(self) -> bool:
        return self.imu is not None and len(self.imu) > 0

    def covered(self, t_ns: np.ndarray) -> np.ndarray:
        """Mask of stamps inside the ground-truth time span."""
        gt = self.groundtruth
        lo, hi = (gt.t_ns[0], gt.t_ns[-1]) if gt.t_ns is not None else (gt.t[0] * 1e9, gt.t[-1] * 1e9)
        return (t_ns >= lo) & (t_ns <= hi)

    def poses_at(self, t_ns: np.ndarray) -> Trajectory:
        """Ground truth interpolated at ``t_ns`` (linear position, slerp), which must be covered."""
        gt = self.groundtruth
        t_ns = np.asarray(t_ns, dtype=np.int64)
        if gt.t_ns is not None:
            base = gt.t_ns[0]
            src = Trajectory((gt.t_ns - base) / 1e9, gt.xyz, gt.q)
            out = interpolate(src, (t_ns - base) / 1e9)
        else:
            out = interpolate(gt, t_ns / 1e9)
        return Trajectory(t_ns / 1e9, out.xyz, out.q, t_ns, {"sequence": self.name}, None)

    def _covered_index(self, stream: CameraStream | ImuStream | None, what: str) -> np.ndarray:
        """Indices of a stream's stamps inside the ground-truth span; others dropped, with a warning."""
        if stream is None:
            return np.zeros(0, dtype=np.int64)
        mask = self.covered(stream.t_ns)
        dropped = int((~mask).sum())
        if dropped:
            warnings.warn(
                f"{self.dataset}/{self.name}: {dropped} of {len(mask)} {what} lie outside the "
                "ground-truth time span and are dropped",
                SequenceWarning,
                stacklevel=3,
            )
        return np.flatnonzero(mask)

    @cached_property
    def frame_index(self) -> np.ndarray:
        """Indices of camera frames inside the ground-truth span (others dropped, with a warning)."""
        return self._covered_index(self.camera, "camera frames")

    @cached_property
    def frame_poses(self) -> Trajectory:
        """Ground-truth body poses at the kept camera frames."""
        cam = self.camera
        if cam is None:
            raise ValueError(f"{self.dataset}/{self.name} has no camera")
        return self.poses_at(cam.t_ns[self.frame_index])

    @cached_property
    def imu_index(self) -> np.ndarray:
        return self._covered_index(self.imu, "IMU samples")

    @cached_property
    def imu_poses(self) -> Trajectory:
        imu = self.imu
        if imu is None:
            raise ValueError(f"{self.dataset}/{self.name} has no IMU")
        return self.poses_at(imu.t_ns[self.imu_index])
