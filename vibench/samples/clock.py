"""The frame clock of a sequence (camera frames, or a virtual clock for an inertial-only sequence),
the tuples of frames around a frame, and where an interval's IMU window lies."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vibench import geometry
from vibench.errors import UnknownNameError, VibenchError
from vibench.samples.constants import (
    DEFAULT_IMU_WINDOW,
    IMU_WINDOW,
    IMU_WINDOWS,
    VIRTUAL_RATE_HZ,
)
from vibench.trajectory.sequence import Sequence


@dataclass(frozen=True)
class FrameClock:
    """The frames samples are drawn from: stamps, ground-truth poses, camera rows (or None)."""

    t_ns: np.ndarray  # (K,) int64
    p: np.ndarray  # (K, 3) float64, world frame
    q: np.ndarray  # (K, 4) float64 xyzw, w >= 0
    image_rows: np.ndarray | None  # (K,) int64 rows of the camera stream; None: virtual clock

    @property
    def virtual(self) -> bool:
        return self.image_rows is None

    def __len__(self) -> int:
        return len(self.t_ns)


def _gt_span_ns(seq: Sequence) -> tuple[int, int]:
    gt = seq.groundtruth
    if gt.t_ns is not None:
        return int(gt.t_ns[0]), int(gt.t_ns[-1])
    return round(gt.t[0] * 1e9), round(gt.t[-1] * 1e9)


def virtual_stamps(seq: Sequence, rate_hz: float = VIRTUAL_RATE_HZ) -> np.ndarray:
    """Ticks at ``rate_hz`` from the first ground-truth stamp to the last (int64 ns)."""
    if not rate_hz > 0:
        raise VibenchError(f"virtual frame rate must be positive, got {rate_hz}")
    start, end = _gt_span_ns(seq)
    period = round(1e9 / rate_hz)
    return start + period * np.arange((end - start) // period + 1, dtype=np.int64)


def frame_clock(seq: Sequence, virtual_rate_hz: float = VIRTUAL_RATE_HZ) -> FrameClock:
    """Camera frames inside the ground truth, or a virtual clock for an inertial-only sequence."""
    camera = seq.camera if seq.has_camera else None
    if camera is not None:
        rows = np.asarray(seq.frame_index, dtype=np.int64)
        poses = seq.frame_poses
        return FrameClock(camera.t_ns[rows], poses.xyz, geometry.canonical(poses.q), rows)
    t_ns = virtual_stamps(seq, virtual_rate_hz)
    poses = seq.poses_at(t_ns)
    return FrameClock(t_ns, poses.xyz, geometry.canonical(poses.q), None)


def tuple_indices(centers: np.ndarray | int, steps: int, gap: int, lo: int, hi: int) -> np.ndarray:
    """MapNet tuple frames around ``centers``: ``(..., steps)`` indices clamped to ``[lo, hi)``."""
    if steps < 1 or gap < 1:
        raise VibenchError(f"tuples need steps >= 1 and gap >= 1, got steps={steps}, gap={gap}")
    offsets = np.arange(steps, dtype=np.int64) * gap
    offsets -= offsets[steps // 2]
    return np.clip(np.asarray(centers, dtype=np.int64)[..., None] + offsets, lo, hi - 1)


def window_ends(imu_t_ns: np.ndarray, frame_t_ns: np.ndarray) -> np.ndarray:
    """Per frame stamp, the index of the last IMU sample at or before it (-1 if none)."""
    return np.searchsorted(imu_t_ns, frame_t_ns, side="right").astype(np.int64) - 1


def check_imu_window(mode: str) -> str:
    if mode not in IMU_WINDOWS:
        raise UnknownNameError("imu_window", str(mode), IMU_WINDOWS)
    return mode


def imu_window_starts(
    imu_t_ns: np.ndarray,
    t_a_ns: np.ndarray | int,
    t_b_ns: np.ndarray | int,
    window: int = IMU_WINDOW,
    mode: str = DEFAULT_IMU_WINDOW,
) -> np.ndarray:
    """Index of the first IMU sample of the window of each interval ``(t_a, t_b)`` (may lie
    before 0 or leave the stream at its end; :func:`window_indices` clamps)."""
    t_a, t_b = np.asarray(t_a_ns, dtype=np.int64), np.asarray(t_b_ns, dtype=np.int64)
    if check_imu_window(mode) == "causal":
        return window_ends(imu_t_ns, t_b) - window + 1
    return window_ends(imu_t_ns, t_a + (t_b - t_a) // 2) - (window - 1) // 2


def window_indices(
    start: int, window: int = IMU_WINDOW, n: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Samples ``start .. start + window - 1`` clamped to ``[0, n)``, and the mask of the
    unclamped ones (``n`` None: no upper bound)."""
    idx = np.arange(start, start + window, dtype=np.int64)
    valid = idx >= 0 if n is None else (idx >= 0) & (idx < n)
    hi = np.iinfo(np.int64).max if n is None else max(n - 1, 0)
    return np.clip(idx, 0, hi), valid
