"""Normalisation statistics of the training split (images, IMU channels, positions), computed in
one streaming pass with mergeable moments."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from vibench.errors import VibenchError
from vibench.samples.constants import DEFAULT_IMU_WINDOW, IMU_WINDOW, STD_FLOOR
from vibench.samples.sequence_data import SequenceData


def _floats(values: Iterable[float]) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


def normalize_image(image: np.ndarray, scale: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """uint8 ``(H, W, C)`` -> float32 ``(C, H, W)`` ``x * scale - offset``."""
    return np.ascontiguousarray((image.astype(np.float32) * scale - offset).transpose(2, 0, 1))


@dataclass(frozen=True)
class NormStats:
    """Training-split normalisation statistics, saved with a run (``to_dict`` / ``from_dict``).

    Image mean/std per channel on the ``[0, 1]`` scale (``x / 255``); gyro (rad/s) and accel
    (m/s^2) mean/std per axis; position mean/std per axis (m) of the training frames' poses.
    An empty tuple means "not computed" (no images / no IMU in the training split). A std below
    1e-8 (constant channel) is stored as 1.
    """

    image_mean: tuple[float, ...] = ()
    image_std: tuple[float, ...] = ()
    gyro_mean: tuple[float, ...] = ()
    gyro_std: tuple[float, ...] = ()
    accel_mean: tuple[float, ...] = ()
    accel_std: tuple[float, ...] = ()
    position_mean: tuple[float, ...] = ()
    position_std: tuple[float, ...] = ()
    n_images: int = 0
    n_imu: int = 0
    n_frames: int = 0

    FIELDS: ClassVar[tuple[str, ...]] = (
        "image_mean",
        "image_std",
        "gyro_mean",
        "gyro_std",
        "accel_mean",
        "accel_std",
        "position_mean",
        "position_std",
    )

    @classmethod
    def identity(cls, image_channels: int = 1) -> NormStats:
        """No-op statistics (mean 0, std 1): images only scaled to [0, 1], IMU and poses raw."""
        zeros, ones = (0.0,) * image_channels, (1.0,) * image_channels
        return cls(zeros, ones, (0.0,) * 3, (1.0,) * 3, (0.0,) * 3, (1.0,) * 3, (0.0,) * 3, (1.0,) * 3)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {name: list(getattr(self, name)) for name in self.FIELDS}
        out.update(n_images=self.n_images, n_imu=self.n_imu, n_frames=self.n_frames)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> NormStats:
        unknown = set(data) - set(cls.FIELDS) - {"n_images", "n_imu", "n_frames"}
        if unknown:
            raise VibenchError(f"normalisation statistics: unknown keys {sorted(unknown)}")
        try:
            values: dict[str, Any] = {name: _floats(data.get(name, ())) for name in cls.FIELDS}
            values.update({k: int(data.get(k, 0)) for k in ("n_images", "n_imu", "n_frames")})
        except (TypeError, ValueError):
            raise VibenchError("normalisation statistics: values must be lists of numbers") from None
        return cls(**values)

    def _pair(self, name: str, what: str) -> tuple[np.ndarray, np.ndarray]:
        mean, std = getattr(self, f"{name}_mean"), getattr(self, f"{name}_std")
        if not mean:
            raise VibenchError(f"normalisation statistics have no {what} (none in the training split)")
        return np.asarray(mean, dtype=np.float32), np.asarray(std, dtype=np.float32)

    def image_affine(self, image_channels: int) -> tuple[np.ndarray, np.ndarray]:
        """``(scale, offset)`` float32 per channel with ``(x / 255 - mean) / std = x * scale - offset``."""
        mean, std = self._pair("image", "image statistics")
        if image_channels != len(mean):
            raise VibenchError(
                f"images have {image_channels} channels but the normalisation statistics {len(mean)}"
            )
        return (1.0 / (255.0 * std)).astype(np.float32), (mean / std).astype(np.float32)

    def normalize_image(self, image: np.ndarray) -> np.ndarray:
        """uint8 ``(H, W, C)`` -> float32 ``(C, H, W)``, ``(x / 255 - mean) / std``."""
        return normalize_image(image, *self.image_affine(image.shape[-1]))

    def normalize_imu(self, gyro: np.ndarray, accel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g_mean, g_std = self._pair("gyro", "IMU statistics")
        a_mean, a_std = self._pair("accel", "IMU statistics")
        return ((gyro - g_mean) / g_std).astype(np.float32), ((accel - a_mean) / a_std).astype(np.float32)

    def normalize_position(self, p: np.ndarray) -> np.ndarray:
        mean, std = self._pair("position", "position statistics")
        return (np.asarray(p) - mean) / std

    def denormalize_position(self, p: np.ndarray) -> np.ndarray:
        mean, std = self._pair("position", "position statistics")
        return np.asarray(p) * std + mean


@dataclass(frozen=True)
class Moments:
    """Count, mean and sum of squared deviations per column; merged exactly (Chan et al.)."""

    count: int
    mean: np.ndarray
    m2: np.ndarray

    @classmethod
    def of(cls, values: np.ndarray) -> Moments:
        """Two-pass moments of the rows of ``values`` (no cancellation for large means)."""
        values = np.asarray(values, dtype=np.float64)
        if len(values) == 0:
            return cls(0, np.zeros(values.shape[1]), np.zeros(values.shape[1]))
        mean = values.mean(axis=0)
        return cls(len(values), mean, ((values - mean) ** 2).sum(axis=0))

    def merge(self, other: Moments) -> Moments:
        n = self.count + other.count
        if other.count == 0 or self.count == 0:
            return other if self.count == 0 else self
        delta = other.mean - self.mean
        mean = self.mean + delta * (other.count / n)
        m2 = self.m2 + other.m2 + delta**2 * (self.count * other.count / n)
        return Moments(n, mean, m2)

    def mean_std(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Mean and population std; empty when there were no values; std < 1e-8 becomes 1."""
        if self.count == 0:
            return (), ()
        std = np.sqrt(self.m2 / self.count)
        return _floats(self.mean), _floats(np.where(std < STD_FLOOR, 1.0, std))


def _merge_all(parts: Iterable[Moments], dim: int) -> Moments:
    total = Moments(0, np.zeros(dim), np.zeros(dim))
    for part in parts:
        total = total.merge(part)
    return total


def _image_moments(data: SequenceData, frames: range, chunk: int = 256) -> Moments:
    """Per-channel moments of the pixels (on the [0, 1] scale) of ``frames``."""
    assert data.images is not None and data.clock.image_rows is not None
    c = data.images.frame_shape[2]
    rows = data.clock.image_rows[frames.start : frames.stop]
    return _merge_all(
        (
            Moments.of(data.images.read(rows[i : i + chunk]).reshape(-1, c) / 255.0)
            for i in range(0, len(rows), chunk)
        ),
        c,
    )


def compute_stats(
    data: list[SequenceData],
    frames: list[range],
    window: int = IMU_WINDOW,
    imu_window: str = DEFAULT_IMU_WINDOW,
) -> NormStats:
    """Statistics of the training split only: ``frames[i]`` of ``data[i]``.

    Images: every pixel of the (uncorrupted) training frames. IMU: the samples the training
    windows read (:meth:`SequenceData.imu_span`). Positions: the training frames' poses.
    """
    if len(data) != len(frames):
        raise ValueError("one frame range per sequence")
    image_channels = {d.images.frame_shape[2] for d in data if d.images is not None}
    if len(image_channels) > 1:
        raise VibenchError("training sequences mix gray and colour images")
    with_images = [(d, f) for d, f in zip(data, frames, strict=False) if d.has_images and len(f)]
    spans = [d.imu_span(f, window, imu_window) for d, f in zip(data, frames, strict=False)]
    image = _merge_all(
        (_image_moments(d, f) for d, f in with_images), image_channels.pop() if image_channels else 1
    )
    gyro = _merge_all((Moments.of(d.gyro[s.start : s.stop]) for d, s in zip(data, spans, strict=False)), 3)
    accel = _merge_all((Moments.of(d.accel[s.start : s.stop]) for d, s in zip(data, spans, strict=False)), 3)
    pos = _merge_all((Moments.of(d.clock.p[f.start : f.stop]) for d, f in zip(data, frames, strict=False)), 3)
    return NormStats(
        *image.mean_std(),
        *gyro.mean_std(),
        *accel.mean_std(),
        *pos.mean_std(),
        n_images=sum(len(f) for _, f in with_images),
        n_imu=gyro.count,
        n_frames=pos.count,
    )
