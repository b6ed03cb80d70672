"""One sequence's arrays held for sampling: its frame clock, poses, image store and IMU stream."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from vibench import geometry
from vibench.samples.cache import ImageStore, Progress, as_size, check_color, open_images
from vibench.samples.clock import frame_clock, imu_window_starts
from vibench.samples.constants import (
    DEFAULT_IMU_WINDOW,
    IMU_WINDOW,
    VIRTUAL_RATE_HZ,
)
from vibench.trajectory.sequence import Sequence


@dataclass(frozen=True)
class ImageOptions:
    """How images are loaded: resized to ``size`` (width, height), colour, cached or decoded."""

    size: int | tuple[int, int] = 64
    color: str | None = None  # "gray" | "rgb"; None: the camera's own colour
    cache: bool = True  # False: decode the PNG at every access (slow; the reference path)
    cache_dir: str | Path | None = None  # None: $VIBENCH_CACHE or ~/.cache/vibench/images
    workers: int | None = None  # decoding threads of a cache build


class SequenceData:
    """What the samples of one sequence are made of: frame clock, image store, IMU stream.

    Holds arrays and an image store, not the :class:`Sequence`, so it pickles to DataLoader
    workers. ``images=None`` skips images (inertial samples only); a sequence without camera has
    no images whatever the options.
    """

    def __init__(
        self,
        seq: Sequence,
        *,
        images: ImageOptions | None = ImageOptions(),
        virtual_rate_hz: float = VIRTUAL_RATE_HZ,
        progress: Progress | None = None,
    ) -> None:
        self.name = f"{seq.dataset}/{seq.name}"
        self.clock = frame_clock(seq, virtual_rate_hz)
        self.images: ImageStore | None = None
        self.color: str | None = None
        camera = seq.camera if seq.has_camera else None
        if images is not None and camera is not None:
            self.color = check_color(images.color or camera.color)
            self.images = open_images(
                camera.paths,
                key=self.name,
                size=as_size(images.size),
                color=self.color,
                cache=images.cache,
                cache_dir=images.cache_dir,
                workers=images.workers,
                progress=progress,
            )
        imu = seq.imu if seq.has_imu else None
        self.imu_t_ns = imu.t_ns if imu is not None else np.zeros(0, dtype=np.int64)
        self.gyro = imu.gyro if imu is not None else np.zeros((0, 3))
        self.imu_T_BS = np.asarray(imu.T_BS) if imu is not None else np.eye(4)  # IMU -> body
        self.accel = imu.accel if imu is not None else np.zeros((0, 3))

    def __len__(self) -> int:
        return len(self.clock)

    @property
    def has_images(self) -> bool:
        return self.images is not None

    @property
    def has_imu(self) -> bool:
        return len(self.imu_t_ns) > 0

    @cached_property
    def consecutive(self) -> tuple[np.ndarray, np.ndarray]:
        """Relative poses ``(dp (K-1, 3), dq (K-1, 4))`` of consecutive frames, computed once."""
        c = self.clock
        dp, dq = geometry.relative(c.p[:-1], c.q[:-1], c.p[1:], c.q[1:])
        return dp, geometry.canonical(geometry.normalize(dq))

    def imu_window_starts(
        self,
        a: np.ndarray | int,
        b: np.ndarray | int,
        window: int = IMU_WINDOW,
        mode: str = DEFAULT_IMU_WINDOW,
    ) -> np.ndarray:
        """First IMU sample of the window of the interval from frame ``a`` to frame ``b``."""
        t = self.clock.t_ns
        return imu_window_starts(self.imu_t_ns, t[a], t[b], window, mode)

    def imu_span(self, frames: range, window: int = IMU_WINDOW, mode: str = DEFAULT_IMU_WINDOW) -> range:
        """IMU sample indices read by the windows of the intervals inside ``frames``."""
        if len(frames) < 2 or not self.has_imu:
            return range(0)
        n = len(self.imu_t_ns)
        first = int(self.imu_window_starts(frames.start, frames.start + 1, window, mode))
        stop = int(self.imu_window_starts(frames.stop - 2, frames.stop - 1, window, mode)) + window
        first, stop = min(max(first, 0), n), min(max(stop, 0), n)
        return range(first, max(stop, first))

    @cached_property
    def gyro_preintegration(self) -> tuple[np.ndarray, np.ndarray]:
        """``(K-1, 4)`` and ``(K-1, 3, 3)``: the raw gyroscope integrated over each consecutive
        frame interval, and that rotation's Jacobian in a constant gyroscope bias
        (:func:`vibench.inertial.integrate_gyro_jacobian`), in the ground truth's body frame:
        the rates are rotated by the IMU's extrinsic ``T_BS`` first
        (:func:`vibench.inertial.body_rates`), so the rotation compares with the labels' and
        the bias is the body frame's."""
        from vibench.inertial import body_rates, integrate_gyro_jacobian

        t = self.clock.t_ns
        return integrate_gyro_jacobian(self.imu_t_ns, body_rates(self.gyro, self.imu_T_BS), t[:-1], t[1:])

    @property
    def gyro_rotations(self) -> np.ndarray:
        """``(K-1, 4)``: the raw gyroscope integrated over each consecutive frame interval."""
        return self.gyro_preintegration[0]
