"""Training samples: torch ``Dataset``s of the paper's sample types over vibench sequences.

Frames. Samples index the *frame clock* of a sequence (:func:`frame_clock`): the camera frames
inside the ground-truth span (``Sequence.frame_index``, poses ``Sequence.frame_poses``), or, for a
sequence without camera (inertial-only), a virtual clock at ``virtual_rate_hz`` (default 20 Hz)
from the first ground-truth stamp, with ground-truth poses interpolated at its ticks. Frame ``k``
below is an index into that clock; ``index`` in a sample holds it, ``t_ns`` its stamps.

Sample types (``kind`` in :func:`make_dataset`), each item a dict of tensors. ``S`` = ``steps``,
``W`` = ``window`` (200), ``C, H, W_img`` = channels and image size:

=========== ============== ====================== ===========================================
kind        key            shape                  meaning
=========== ============== ====================== ===========================================
``apr``     ``image``      (C, H, W_img)          ``steps=None``: one frame ``k``
            ``p``, ``q``   (3,), (4,)             absolute pose of frame ``k``
            ``images``     (S, C, H, W_img)       ``steps=S``: frames :func:`tuple_indices`
            ``p``, ``q``   (S, 3), (S, 4)         (MapNet: gap ``gap``, centred on ``k``)
``rpr_v``   ``images``     (2, C, H, W_img)       frames ``(i, i+1)``
            ``dp``, ``dq`` (3,), (4,)             relative pose from ``i`` to ``i+1``
            ``gyro`` ...   as ``rpr_i``           only with ``with_imu=True`` (RPR-RPR fusion)
``rpr_i``   ``gyro``       (W, 3)                 IMU window of the interval ``(i, i+1)``
            ``accel``      (W, 3)
            ``imu_valid``  (W,) bool              False where the window was padded
            ``dp``, ``dq`` (3,), (4,)             relative pose from ``i`` to ``i+1``
            ``gyro_dq``    (4,)                   only with ``gyro_rotation=True``: the raw
                                                  gyroscope integrated from ``t_i`` to
                                                  ``t_{i+1}`` (:mod:`vibench.data.inertial`)
``fusion``  ``images``     (S, C, H, W_img)       frames :func:`tuple_indices` (``S >= 2``)
            ``p``, ``q``   (S, 3), (S, 4)         absolute poses of the S frames
            ``dp``, ``dq`` (S-1, 3), (S-1, 4)     relative poses between consecutive frames
            ``gyro`` ...   (S-1, W, 3)            the window of each consecutive interval;
                                                  ``imu_per_frame=True``: (S, W, 3), the window
                                                  of each frame (the interval ``(k, k)``;
                                                  APR_V-RPR_I fusion)
all         ``index``      () or (S,) int64       frame-clock indices of the frames used
            ``t_ns``       () or (S,) int64       their stamps (ns)
=========== ============== ====================== ===========================================

Labels are float32: positions in metres (world frame; :class:`NormStats` has the training
position mean/std for methods that normalise), quaternions xyzw with ``w >= 0``; relative poses
from frame a to b in frame a, ``dp = R_a^T (p_b - p_a)``, ``dq = q_a^-1 q_b`` (geometry.relative).

Images: uint8 from the image store (:mod:`vibench.data.cache`), optionally corrupted
(:mod:`vibench.data.corruptions`, keyed by the camera row), then ``(x / 255 - mean) / std`` per
channel with the training-split :class:`NormStats`, as float32 ``C x H x W``.

IMU windows (IMUNet's 200 samples, separate gyro and accelerometer branches; raw sensor-frame
values, normalised with the training gyro/accel mean and std). ``imu_window`` (sample option, and
``--set imu_window=...`` of the methods that take IMU windows) places the window of the interval
from frame a to frame b, with ``last(t)`` the last IMU sample whose stamp is ``<= t``
(``searchsorted(t_imu, t, "right") - 1``):

- ``centred`` (default, the paper's "past and future IMU readings" and the IMUNet reference
  implementation, ``jpsml/6-DOF-Inertial-Odometry`` ``load_dataset_6d_quat``: samples
  ``idx+1 .. idx+200`` around the label pair ``idx+95, idx+105``): with ``c = last(m)`` at the
  interval's midpoint ``m = t_a + (t_b - t_a) // 2``, samples ``c - (W - 1) // 2`` onwards (``W``
  samples), so the interval sits in the middle and the window reads about ``W / 2`` samples
  (0.5 s at 200 Hz) beyond ``t_b`` -- an offline set-up;
- ``causal`` (online use): the window *ends at b's stamp*, samples ``last(t_b) - W + 1 ..
  last(t_b)``.

Samples are in time order. Every IMU sample of the stream is used, also those outside the
ground-truth span. Indices before the stream's start are clamped to 0 (sample 0 repeated), those
after its end to the last sample, and ``imu_valid`` is False for them.

Tuples (``apr`` with ``steps``, ``fusion``): MapNet's ``MF.get_indices``, offsets
``0, gap, 2 gap, ...`` re-centred on the middle (``offsets -= offsets[S // 2]``), added to ``k``
and clamped to the dataset's frame range, so ends repeat frames (a repeated pair has identity
relative pose) and the dataset has one sample per frame. Pairs (``rpr_v``, ``rpr_i``) are
``(i, i+1)`` with both frames in the range: ``len = frames - 1``.

Validation: :func:`split_validation` carves the last ``fraction`` (10 %) of each training
sequence's frames, contiguous in time; since tuples and pairs stay inside their range, no training
sample uses a validation frame or label. IMU *inputs* cross the boundary: a window of the first
validation intervals reads samples of the training span, and with ``centred`` windows the last
training intervals read up to ``W / 2`` samples (0.5 s) of the validation span.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt
import torch
from torch.utils.data import ConcatDataset, Dataset

from vibench import geometry
from vibench.data.cache import ImageStore, Progress, as_size, check_color, open_images
from vibench.data.corruptions import ImageCorruption, parse_corruption
from vibench.data.sequence import Sequence
from vibench.errors import UnknownNameError, VibenchError

IMU_WINDOW = 200
#: Where an interval's IMU window lies: around the interval (the paper's) or ending at its end.
IMU_WINDOWS = ("centred", "causal")
DEFAULT_IMU_WINDOW = "centred"
VIRTUAL_RATE_HZ = 20.0
VAL_FRACTION = 0.1
_STD_FLOOR = 1e-8  # a constant channel gets std 1 instead of dividing by ~0

Sample = dict[str, torch.Tensor]


# ----------------------------------------------------------------------------- frame clock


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


def window_starts(imu_t_ns: np.ndarray, t_a_ns: np.ndarray | int, t_b_ns: np.ndarray | int,
                  window: int = IMU_WINDOW, mode: str = DEFAULT_IMU_WINDOW) -> np.ndarray:
    """Index of the first IMU sample of the window of each interval ``(t_a, t_b)`` (may lie
    before 0 or leave the stream at its end; :func:`window_indices` clamps)."""
    t_a, t_b = np.asarray(t_a_ns, dtype=np.int64), np.asarray(t_b_ns, dtype=np.int64)
    if check_imu_window(mode) == "causal":
        return window_ends(imu_t_ns, t_b) - window + 1
    return window_ends(imu_t_ns, t_a + (t_b - t_a) // 2) - (window - 1) // 2


def window_indices(start: int, window: int = IMU_WINDOW,
                   n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Samples ``start .. start + window - 1`` clamped to ``[0, n)``, and the mask of the
    unclamped ones (``n`` None: no upper bound)."""
    idx = np.arange(start, start + window, dtype=np.int64)
    valid = idx >= 0 if n is None else (idx >= 0) & (idx < n)
    hi = np.iinfo(np.int64).max if n is None else max(n - 1, 0)
    return np.clip(idx, 0, hi), valid


# ----------------------------------------------------------------------------- per-sequence data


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

    def __init__(self, seq: Sequence, *, images: ImageOptions | None = ImageOptions(),
                 virtual_rate_hz: float = VIRTUAL_RATE_HZ, progress: Progress | None = None) -> None:
        self.name = f"{seq.dataset}/{seq.name}"
        self.clock = frame_clock(seq, virtual_rate_hz)
        self.images: ImageStore | None = None
        self.color: str | None = None
        camera = seq.camera if seq.has_camera else None
        if images is not None and camera is not None:
            self.color = check_color(images.color or camera.color)
            self.images = open_images(camera.paths, key=self.name, size=as_size(images.size),
                                      color=self.color, cache=images.cache,
                                      cache_dir=images.cache_dir, workers=images.workers,
                                      progress=progress)
        imu = seq.imu if seq.has_imu else None
        self.imu_t_ns = imu.t_ns if imu is not None else np.zeros(0, dtype=np.int64)
        self.gyro = imu.gyro if imu is not None else np.zeros((0, 3))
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

    def window_starts(self, a: np.ndarray | int, b: np.ndarray | int, window: int = IMU_WINDOW,
                      mode: str = DEFAULT_IMU_WINDOW) -> np.ndarray:
        """First IMU sample of the window of the interval from frame ``a`` to frame ``b``."""
        t = self.clock.t_ns
        return window_starts(self.imu_t_ns, t[a], t[b], window, mode)

    def imu_span(self, frames: range, window: int = IMU_WINDOW,
                 mode: str = DEFAULT_IMU_WINDOW) -> range:
        """IMU sample indices read by the windows of the intervals inside ``frames``."""
        if len(frames) < 2 or not self.has_imu:
            return range(0)
        n = len(self.imu_t_ns)
        first = int(self.window_starts(frames.start, frames.start + 1, window, mode))
        stop = int(self.window_starts(frames.stop - 2, frames.stop - 1, window, mode)) + window
        first, stop = min(max(first, 0), n), min(max(stop, 0), n)
        return range(first, max(stop, first))

    @cached_property
    def gyro_rotations(self) -> np.ndarray:
        """``(K-1, 4)``: the raw gyroscope integrated over each consecutive frame interval."""
        from vibench.data.inertial import integrate_gyro

        t = self.clock.t_ns
        return integrate_gyro(self.imu_t_ns, self.gyro, t[:-1], t[1:])


# ----------------------------------------------------------------------------- statistics


def _floats(values: Iterable[float]) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


def _affine(image: np.ndarray, scale: np.ndarray, offset: np.ndarray) -> np.ndarray:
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
        "image_mean", "image_std", "gyro_mean", "gyro_std", "accel_mean", "accel_std",
        "position_mean", "position_std",
    )

    @classmethod
    def identity(cls, image_channels: int = 1) -> NormStats:
        """No-op statistics (mean 0, std 1): images only scaled to [0, 1], IMU and poses raw."""
        zeros, ones = (0.0,) * image_channels, (1.0,) * image_channels
        return cls(zeros, ones, (0.0,) * 3, (1.0,) * 3, (0.0,) * 3, (1.0,) * 3, (0.0,) * 3,
                   (1.0,) * 3)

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
            raise VibenchError(f"images have {image_channels} channels but the normalisation "
                               f"statistics {len(mean)}")
        return (1.0 / (255.0 * std)).astype(np.float32), (mean / std).astype(np.float32)

    def normalize_image(self, image: np.ndarray) -> np.ndarray:
        """uint8 ``(H, W, C)`` -> float32 ``(C, H, W)``, ``(x / 255 - mean) / std``."""
        return _affine(image, *self.image_affine(image.shape[-1]))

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
        return _floats(self.mean), _floats(np.where(std < _STD_FLOOR, 1.0, std))


def _merge_all(parts: Iterable[Moments], dim: int) -> Moments:
    total = Moments(0, np.zeros(dim), np.zeros(dim))
    for part in parts:
        total = total.merge(part)
    return total


def _image_moments(data: SequenceData, frames: range, chunk: int = 256) -> Moments:
    """Per-channel moments of the pixels (on the [0, 1] scale) of ``frames``."""
    assert data.images is not None and data.clock.image_rows is not None
    c = data.images.frame_shape[2]
    rows = data.clock.image_rows[frames.start:frames.stop]
    return _merge_all((Moments.of(data.images.read(rows[i:i + chunk]).reshape(-1, c) / 255.0)
                       for i in range(0, len(rows), chunk)), c)


def compute_stats(data: list[SequenceData], frames: list[range], window: int = IMU_WINDOW,
                  imu_window: str = DEFAULT_IMU_WINDOW) -> NormStats:
    """Statistics of the training split only: ``frames[i]`` of ``data[i]``.

    Images: every pixel of the (uncorrupted) training frames. IMU: the samples the training
    windows read (:meth:`SequenceData.imu_span`). Positions: the training frames' poses.
    """
    if len(data) != len(frames):
        raise ValueError("one frame range per sequence")
    image_channels = {d.images.frame_shape[2] for d in data if d.images is not None}
    if len(image_channels) > 1:
        raise VibenchError("training sequences mix gray and colour images")
    with_images = [(d, f) for d, f in zip(data, frames) if d.has_images and len(f)]
    spans = [d.imu_span(f, window, imu_window) for d, f in zip(data, frames)]
    image = _merge_all((_image_moments(d, f) for d, f in with_images),
                       image_channels.pop() if image_channels else 1)
    gyro = _merge_all((Moments.of(d.gyro[s.start:s.stop]) for d, s in zip(data, spans)), 3)
    accel = _merge_all((Moments.of(d.accel[s.start:s.stop]) for d, s in zip(data, spans)), 3)
    pos = _merge_all((Moments.of(d.clock.p[f.start:f.stop]) for d, f in zip(data, frames)), 3)
    return NormStats(*image.mean_std(), *gyro.mean_std(), *accel.mean_std(), *pos.mean_std(),
                     n_images=sum(len(f) for _, f in with_images), n_imu=gyro.count,
                     n_frames=pos.count)


# ----------------------------------------------------------------------------- validation split


@dataclass(frozen=True)
class SplitRanges:
    """Frame-clock index ranges of one training sequence: ``train`` then ``val``, contiguous."""

    sequence: str
    train: range
    val: range


def carve_validation(n_frames: int, fraction: float = VAL_FRACTION) -> tuple[range, range]:
    """``(train, val)``: the last ``round(fraction * n)`` frames (at least 1 if fraction > 0)."""
    if not 0.0 <= fraction < 1.0:
        raise VibenchError(f"validation fraction must be in [0, 1), got {fraction}")
    n_val = math.floor(fraction * n_frames + 0.5)
    if fraction > 0 and n_val == 0:
        n_val = 1
    if n_val >= n_frames:
        raise VibenchError(f"cannot carve {fraction:.0%} validation frames out of {n_frames} "
                           "frames: nothing left to train on")
    return range(n_frames - n_val), range(n_frames - n_val, n_frames)


def split_validation(sequences: Iterable[Sequence | SequenceData], fraction: float = VAL_FRACTION,
                     *, virtual_rate_hz: float = VIRTUAL_RATE_HZ) -> list[SplitRanges]:
    """Train/val frame ranges per training sequence (the last ``fraction`` of each, in time)."""
    out = []
    for item in sequences:
        if isinstance(item, SequenceData):
            name, n = item.name, len(item)
        else:
            name, n = f"{item.dataset}/{item.name}", len(frame_clock(item, virtual_rate_hz))
        try:
            train, val = carve_validation(n, fraction)
        except VibenchError as exc:
            raise VibenchError(f"{name}: {exc}") from None
        out.append(SplitRanges(name, train, val))
    return out


# ----------------------------------------------------------------------------- datasets


def _tensor(array: np.ndarray, dtype: npt.DTypeLike = np.float32) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(array, dtype=dtype))


def _check_range(frames: range | None, n: int, name: str) -> range:
    if frames is None:
        return range(n)
    if frames.step != 1 or frames.start < 0 or frames.stop > n or frames.start > frames.stop:
        raise VibenchError(f"{name}: frame range {frames} is not a contiguous part of 0..{n}")
    return frames


def _as_corruption(corruption: ImageCorruption | str | None) -> ImageCorruption | None:
    return parse_corruption(corruption) if isinstance(corruption, str) else corruption


class SampleDataset(Dataset[Sample]):
    """Base of the sample types: one sequence's frames ``frames`` (default: all)."""

    kind: ClassVar[str] = ""
    needs_images: ClassVar[bool] = False
    needs_imu: ClassVar[bool] = False

    def __init__(self, data: SequenceData, frames: range | None = None, *, stats: NormStats,
                 corruption: ImageCorruption | str | None = None, corrupt: str = "all",
                 window: int = IMU_WINDOW, imu_window: str = DEFAULT_IMU_WINDOW) -> None:
        self.data = data
        self.frames = _check_range(frames, len(data), data.name)
        self.stats = stats
        self.corruption = _as_corruption(corruption)
        if corrupt not in ("all", "last"):
            raise UnknownNameError("corrupted frames choice", corrupt, ("all", "last"))
        self.corrupt = corrupt
        self.window = window
        self.imu_window = check_imu_window(imu_window)
        self._require()
        if self.needs_images:
            self._setup_images()
        self._gyro = self._accel = np.zeros((0, 3), dtype=np.float32)
        if self.uses_imu:
            self._gyro, self._accel = stats.normalize_imu(data.gyro, data.accel)

    @property
    def uses_imu(self) -> bool:
        return self.needs_imu

    def _setup_images(self) -> None:
        store, rows = self.data.images, self.data.clock.image_rows
        assert store is not None and rows is not None  # _require checked
        self._store: ImageStore = store
        self._rows: np.ndarray = rows
        self._scale, self._offset = self.stats.image_affine(store.frame_shape[2])

    def _require(self) -> None:
        if self.needs_images and not self.data.has_images:
            raise VibenchError(f"{self.data.name}: '{self.kind}' samples need camera images, and "
                               "this sequence has none (or images were not loaded)")
        if self.uses_imu and not self.data.has_imu:
            raise VibenchError(f"{self.data.name}: '{self.kind}' samples need IMU data, and this "
                               "sequence has none")

    # -- parts of a sample
    def _image(self, k: int, corrupt: bool) -> np.ndarray:
        row = int(self._rows[k])
        image = self._store[row]
        if corrupt and self.corruption is not None:
            image = self.corruption(image, key=row, pool=self._store)
        return _affine(image, self._scale, self._offset)

    def _images(self, ks: np.ndarray) -> np.ndarray:
        last = len(ks) - 1
        return np.stack([self._image(int(k), self.corrupt == "all" or i == last)
                         for i, k in enumerate(ks)])

    def _imu(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The window of the interval from frame ``a`` to ``b``: gyro, accel, valid mask."""
        start = int(self.data.window_starts(a, b, self.window, self.imu_window))
        idx, valid = window_indices(start, self.window, len(self.data.imu_t_ns))
        return self._gyro[idx], self._accel[idx], valid

    def _absolute(self, ks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.data.clock.p[ks], self.data.clock.q[ks]

    def _relative(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = self.data.clock
        dp, dq = geometry.relative(c.p[a], c.q[a], c.p[b], c.q[b])
        return dp, geometry.canonical(geometry.normalize(dq))

    def _stamps(self, ks: np.ndarray | int) -> Sample:
        ks = np.asarray(ks, dtype=np.int64)
        return {"index": _tensor(ks, np.int64), "t_ns": _tensor(self.data.clock.t_ns[ks], np.int64)}

    def _window_sample(self, starts: np.ndarray, ends: np.ndarray) -> Sample:
        """Windows of the intervals ``starts[j] -> ends[j]``, stacked."""
        parts = [self._imu(int(a), int(b)) for a, b in zip(starts, ends)]
        return {"gyro": _tensor(np.stack([p[0] for p in parts])),
                "accel": _tensor(np.stack([p[1] for p in parts])),
                "imu_valid": torch.from_numpy(np.stack([p[2] for p in parts]))}


class AprSamples(SampleDataset):
    """APR: one image (``steps=None``) or a MapNet tuple of ``steps`` images with gap ``gap``."""

    kind = "apr"
    needs_images = True

    def __init__(self, data: SequenceData, frames: range | None = None, *, stats: NormStats,
                 steps: int | None = None, gap: int = 1, **options: Any) -> None:
        super().__init__(data, frames, stats=stats, **options)
        if steps is not None:
            tuple_indices(0, steps, gap, 0, 1)  # validates steps and gap
        self.steps, self.gap = steps, gap

    def __len__(self) -> int:
        return len(self.frames)

    def frames_of(self, idx: int) -> np.ndarray:
        """Frame-clock indices of sample ``idx``: ``(S,)`` for tuples, ``()`` for one image."""
        k = self.frames.start + _item(idx, len(self))
        if self.steps is None:
            return np.asarray(k, dtype=np.int64)
        return tuple_indices(k, self.steps, self.gap, self.frames.start, self.frames.stop)

    def __getitem__(self, idx: int) -> Sample:
        ks = self.frames_of(idx)
        p, q = self._absolute(ks)
        if self.steps is None:
            images = {"image": _tensor(self._image(int(ks), corrupt=True))}
        else:
            images = {"images": _tensor(self._images(ks))}
        return {**images, "p": _tensor(p), "q": _tensor(q), **self._stamps(ks)}


class _PairSamples(SampleDataset):
    """Consecutive frames ``(i, i+1)`` inside the range."""

    def __len__(self) -> int:
        return max(len(self.frames) - 1, 0)

    def frames_of(self, idx: int) -> np.ndarray:
        i = self.frames.start + _item(idx, len(self))
        return np.array([i, i + 1], dtype=np.int64)

    def _pair_labels(self, ks: np.ndarray) -> Sample:
        dp, dq = self.data.consecutive
        i = int(ks[0])
        return {"dp": _tensor(dp[i]), "dq": _tensor(dq[i]), **self._stamps(ks)}


class RprVisualSamples(_PairSamples):
    """RPR_V: image pairs ``(i, i+1)``; ``with_imu=True`` adds the interval's IMU window."""

    kind = "rpr_v"
    needs_images = True

    def __init__(self, data: SequenceData, frames: range | None = None, *, stats: NormStats,
                 with_imu: bool = False, **options: Any) -> None:
        self.with_imu = with_imu
        super().__init__(data, frames, stats=stats, **options)

    @property
    def uses_imu(self) -> bool:
        return self.with_imu

    def __getitem__(self, idx: int) -> Sample:
        ks = self.frames_of(idx)
        sample = {"images": _tensor(self._images(ks)), **self._pair_labels(ks)}
        if self.with_imu:
            sample.update({k: v[0] for k, v in self._window_sample(ks[:1], ks[1:]).items()})
        return sample


class RprInertialSamples(_PairSamples):
    """RPR_I: the IMU window of the interval ``(i, i+1)``; ``gyro_rotation=True`` adds
    ``gyro_dq``, the raw gyroscope integrated over the interval (the ``gyro-integration``
    reference)."""

    kind = "rpr_i"
    needs_imu = True

    def __init__(self, data: SequenceData, frames: range | None = None, *, stats: NormStats,
                 gyro_rotation: bool = False, **options: Any) -> None:
        super().__init__(data, frames, stats=stats, **options)
        self.gyro_rotation = gyro_rotation

    def __getitem__(self, idx: int) -> Sample:
        ks = self.frames_of(idx)
        window = {k: v[0] for k, v in self._window_sample(ks[:1], ks[1:]).items()}
        sample = {**window, **self._pair_labels(ks)}
        if self.gyro_rotation:
            sample["gyro_dq"] = _tensor(self.data.gyro_rotations[int(ks[0])])
        return sample


class FusionSamples(AprSamples):
    """VI fusion: a tuple of ``steps >= 2`` frames, the windows between them, both label kinds."""

    kind = "fusion"
    needs_imu = True

    def __init__(self, data: SequenceData, frames: range | None = None, *, stats: NormStats,
                 steps: int = 3, gap: int = 1, imu_per_frame: bool = False,
                 **options: Any) -> None:
        if steps is None or steps < 2:
            raise VibenchError(f"fusion samples need steps >= 2 frames, got {steps}")
        super().__init__(data, frames, stats=stats, steps=steps, gap=gap, **options)
        self.imu_per_frame = imu_per_frame

    def __getitem__(self, idx: int) -> Sample:
        ks = self.frames_of(idx)
        p, q = self._absolute(ks)
        dp, dq = self._relative(ks[:-1], ks[1:])
        starts, ends = (ks, ks) if self.imu_per_frame else (ks[:-1], ks[1:])
        return {"images": _tensor(self._images(ks)), "p": _tensor(p), "q": _tensor(q),
                "dp": _tensor(dp), "dq": _tensor(dq), **self._window_sample(starts, ends),
                **self._stamps(ks)}


def _item(idx: int, n: int) -> int:
    idx = int(idx)
    if idx < 0:
        idx += n
    if not 0 <= idx < n:
        raise IndexError(f"sample {idx} out of range for {n} samples")
    return idx


# ----------------------------------------------------------------------------- building


SAMPLE_TYPES: dict[str, type[SampleDataset]] = {
    "apr": AprSamples,
    "rpr_v": RprVisualSamples,
    "rpr_i": RprInertialSamples,
    "fusion": FusionSamples,
}


def sample_type(kind: str) -> type[SampleDataset]:
    try:
        return SAMPLE_TYPES[kind]
    except KeyError:
        raise UnknownNameError("sample type", kind, SAMPLE_TYPES) from None


def make_dataset(kind: str, data: SequenceData, frames: range | None = None, *,
                 stats: NormStats, **options: Any) -> SampleDataset:
    """A dataset of ``kind`` over ``frames`` of ``data``; ``options`` go to its constructor
    (``steps``, ``gap``, ``with_imu``, ``imu_per_frame``, ``gyro_rotation``, ``corruption``,
    ``corrupt``, ``window``, ``imu_window``)."""
    return sample_type(kind)(data, frames, stats=stats, **options)


def load_data(kind: str, sequences: Iterable[Sequence], *, image: ImageOptions = ImageOptions(),
              virtual_rate_hz: float = VIRTUAL_RATE_HZ) -> list[SequenceData]:
    """:class:`SequenceData` per sequence, with images only when ``kind`` uses them."""
    uses_images = sample_type(kind).needs_images
    return [SequenceData(s, images=image if uses_images else None,
                         virtual_rate_hz=virtual_rate_hz) for s in sequences]


def concat(datasets: list[SampleDataset]) -> ConcatDataset[Sample]:
    """One dataset over several sequences (``ConcatDataset``; items unchanged)."""
    if not datasets:
        raise VibenchError("no sequences to build samples from")
    return ConcatDataset(datasets)


@dataclass
class TrainingSamples:
    """What :func:`training_datasets` returns: train and val datasets, stats, the split."""

    train: ConcatDataset[Sample]
    val: ConcatDataset[Sample]
    stats: NormStats
    splits: list[SplitRanges]
    data: list[SequenceData] = field(repr=False)


def training_datasets(kind: str, sequences: Iterable[Sequence], *,
                      val_fraction: float = VAL_FRACTION, image: ImageOptions = ImageOptions(),
                      virtual_rate_hz: float = VIRTUAL_RATE_HZ, stats: NormStats | None = None,
                      **options: Any) -> TrainingSamples:
    """Train/val datasets over the training sequences: the last ``val_fraction`` of each is val.

    ``stats`` None: computed from the training split (:func:`compute_stats`). ``options`` as in
    :func:`make_dataset` (a ``corruption`` applies to both splits).
    """
    data = load_data(kind, sequences, image=image, virtual_rate_hz=virtual_rate_hz)
    splits = split_validation(data, val_fraction)
    if stats is None:
        stats = compute_stats(data, [s.train for s in splits], options.get("window", IMU_WINDOW),
                              options.get("imu_window", DEFAULT_IMU_WINDOW))
    train = [make_dataset(kind, d, s.train, stats=stats, **options) for d, s in zip(data, splits)]
    val = [make_dataset(kind, d, s.val, stats=stats, **options) for d, s in zip(data, splits)]
    return TrainingSamples(concat(train), concat(val), stats, splits, data)


def sequence_datasets(kind: str, sequences: Iterable[Sequence], *, stats: NormStats,
                      image: ImageOptions = ImageOptions(),
                      virtual_rate_hz: float = VIRTUAL_RATE_HZ,
                      **options: Any) -> list[SampleDataset]:
    """One dataset per (test) sequence over all its frames, e.g. for ``vibench predict``
    (``corruption="blur:3"`` for a robustness run); ``stats`` are the run's training stats."""
    data = load_data(kind, sequences, image=image, virtual_rate_hz=virtual_rate_hz)
    return [make_dataset(kind, d, None, stats=stats, **options) for d in data]
