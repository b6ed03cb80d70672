"""The torch ``Dataset``s of the paper's sample types (``apr``, ``rpr_v``, ``rpr_i``, ``fusion``)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt
import torch
from torch.utils.data import Dataset

from vibench import geometry
from vibench.errors import UnknownNameError, VibenchError
from vibench.samples.cache import ImageStore
from vibench.samples.clock import check_imu_window, tuple_indices, window_indices
from vibench.samples.constants import DEFAULT_IMU_WINDOW, IMU_WINDOW, Sample
from vibench.samples.corruptions import ImageCorruption, parse_corruption
from vibench.samples.normalization import NormStats, normalize_image
from vibench.samples.sequence_data import SequenceData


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


#: Memory the corrupted frames of one dataset (per loader worker) are kept in: a corruption is
#: deterministic per camera row, and neighbouring samples share frames (a pair shares one, a
#: fusion window of ``steps`` frames shares ``steps - 1``), so each frame is corrupted once.
CORRUPTED_CACHE_BYTES = 128 * 2**20


class CorruptedFrames:
    """A least-recently-used store of corrupted frames by camera row, bounded in bytes."""

    def __init__(self, corruption: ImageCorruption, pool: Any, budget: int = CORRUPTED_CACHE_BYTES) -> None:
        from collections import OrderedDict

        self.corruption, self.pool, self.budget = corruption, pool, budget
        self.frames: OrderedDict[int, np.ndarray] = OrderedDict()
        self.bytes = 0
        self.misses = 0

    def __call__(self, row: int, image: np.ndarray) -> np.ndarray:
        hit = self.frames.get(row)
        if hit is not None:
            self.frames.move_to_end(row)
            return hit
        self.misses += 1
        out = self.corruption(image, key=row, pool=self.pool)
        self.frames[row] = out
        self.bytes += out.nbytes
        while self.bytes > self.budget and len(self.frames) > 1:
            _, old = self.frames.popitem(last=False)
            self.bytes -= old.nbytes
        return out


class SampleDataset(Dataset[Sample]):
    """Base of the sample types: one sequence's frames ``frames`` (default: all)."""

    kind: ClassVar[str] = ""
    needs_images: ClassVar[bool] = False
    needs_imu: ClassVar[bool] = False
    #: images as the cache holds them, uint8 ``(..., H, W, C)``, normalised later by whole batches
    #: on the device (:mod:`vibench.samples.device_images`); set on a copy, never on the original
    raw_images: bool = False

    def __init__(
        self,
        data: SequenceData,
        frames: range | None = None,
        *,
        stats: NormStats,
        corruption: ImageCorruption | str | None = None,
        corrupt: str = "all",
        window: int = IMU_WINDOW,
        imu_window: str = DEFAULT_IMU_WINDOW,
    ) -> None:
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
        self._corrupted = None if self.corruption is None else CorruptedFrames(self.corruption, store)

    def _require(self) -> None:
        if self.needs_images and not self.data.has_images:
            raise VibenchError(
                f"{self.data.name}: '{self.kind}' samples need camera images, and "
                "this sequence has none (or images were not loaded)"
            )
        if self.uses_imu and not self.data.has_imu:
            raise VibenchError(
                f"{self.data.name}: '{self.kind}' samples need IMU data, and this sequence has none"
            )

    # -- parts of a sample
    def _image(self, k: int, corrupt: bool) -> np.ndarray:
        row = int(self._rows[k])
        image = self._store[row]
        if corrupt and self._corrupted is not None:
            image = self._corrupted(row, image)
        if self.raw_images:
            return image
        return normalize_image(image, self._scale, self._offset)

    def batch_of(self, idx: np.ndarray) -> Sample | None:
        """Samples ``idx`` collated at once, the per-sample path's numbers: IMU windows gathered by
        one index of the stream, uint8 images (``raw_images`` only, uncorrupted) by one index of
        the image store; None where this kind has no batch path here (then sample by sample)."""
        return None

    def window_starts(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """First IMU sample of each interval's window (may lie outside the stream: clamped)."""
        return np.asarray(self.data.imu_window_starts(a, b, self.window, self.imu_window), dtype=np.int64)

    def _windows(self, a: np.ndarray, b: np.ndarray) -> Sample:
        """Windows of the intervals ``a -> b`` (frame arrays of one shape), ``(..., W, 3)``,
        gathered by one index of the stream (clamped to it, ``imu_valid`` False outside)."""
        n = len(self.data.imu_t_ns)
        idx = self.window_starts(a, b)[..., None] + np.arange(self.window, dtype=np.int64)
        valid = (idx >= 0) & (idx < n)
        idx = np.clip(idx, 0, max(n - 1, 0))
        return {
            "gyro": _tensor(self._gyro[idx]),
            "accel": _tensor(self._accel[idx]),
            "imu_valid": torch.from_numpy(valid),
        }

    def _read_images(self, ks: np.ndarray) -> torch.Tensor:
        """uint8 images of frames ``ks`` (any shape), ``(*ks.shape, H, W, C)``, by one gather."""
        pixels = self._store.read(self._rows[ks].ravel())
        return torch.from_numpy(pixels.reshape(*ks.shape, *pixels.shape[1:]))

    def _gyro_interval_batch(self, a: np.ndarray, b: np.ndarray) -> Sample:
        """:meth:`_gyro_intervals` of frame arrays ``a -> b`` of any shape, in that shape."""
        out = self._gyro_intervals(a.ravel(), b.ravel())
        return {k: v.reshape(*a.shape, *v.shape[1:]) for k, v in out.items()}

    def _pixels(self, images: np.ndarray) -> torch.Tensor:
        """Images of a sample as a tensor: float32 normalised, or uint8 as read (raw_images)."""
        if not self.raw_images:
            return _tensor(images)
        images = np.ascontiguousarray(images)  # a cache row is a read-only view of the memory map
        return torch.from_numpy(images if images.flags.writeable else images.copy())

    def _images(self, ks: np.ndarray) -> np.ndarray:
        last = len(ks) - 1
        return np.stack([self._image(int(k), self.corrupt == "all" or i == last) for i, k in enumerate(ks)])

    def _imu(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The window of the interval from frame ``a`` to ``b``: gyro, accel, valid mask."""
        start = int(self.data.imu_window_starts(a, b, self.window, self.imu_window))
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

    def _gyro_intervals(self, starts: np.ndarray, ends: np.ndarray) -> Sample:
        """``gyro_dq`` (n, 4) and ``gyro_dq_jac`` (n, 3, 3) of the intervals ``starts[j] ->
        ends[j]``, each of one frame step or none (a repeated frame: identity, zero Jacobian)."""
        q, jac = self.data.gyro_preintegration
        starts, ends = np.asarray(starts, dtype=np.int64), np.asarray(ends, dtype=np.int64)
        step = ends == starts + 1
        if np.any(~step & (ends != starts)):
            raise VibenchError("gyro_rotation: intervals must be consecutive frames (gap 1)")
        out_q = np.tile(np.array([0.0, 0.0, 0.0, 1.0]), (len(starts), 1))
        out_j = np.zeros((len(starts), 3, 3))
        out_q[step], out_j[step] = q[starts[step]], jac[starts[step]]
        return {"gyro_dq": _tensor(out_q), "gyro_dq_jac": _tensor(out_j)}

    def _window_sample(self, starts: np.ndarray, ends: np.ndarray) -> Sample:
        """Windows of the intervals ``starts[j] -> ends[j]``, stacked."""
        parts = [self._imu(int(a), int(b)) for a, b in zip(starts, ends, strict=False)]
        return {
            "gyro": _tensor(np.stack([p[0] for p in parts])),
            "accel": _tensor(np.stack([p[1] for p in parts])),
            "imu_valid": torch.from_numpy(np.stack([p[2] for p in parts])),
        }


class AprSamples(SampleDataset):
    """APR: one image (``steps=None``) or a MapNet tuple of ``steps`` images with gap ``gap``."""

    kind = "apr"
    needs_images = True

    def __init__(
        self,
        data: SequenceData,
        frames: range | None = None,
        *,
        stats: NormStats,
        steps: int | None = None,
        gap: int = 1,
        **options: Any,
    ) -> None:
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

    def _batch_frames(self, idx: np.ndarray) -> np.ndarray:
        """Frame-clock indices of samples ``idx``: ``(B,)``, or ``(B, S)`` for tuples."""
        k = self.frames.start + np.asarray(idx, dtype=np.int64)
        if self.steps is None:
            return k
        return tuple_indices(k, self.steps, self.gap, self.frames.start, self.frames.stop)

    def batch_of(self, idx: np.ndarray) -> Sample | None:
        if not self.raw_images or self._corrupted is not None:
            return None
        ks = self._batch_frames(idx)
        p, q = self._absolute(ks)
        images = {"image" if self.steps is None else "images": self._read_images(ks)}
        # stamps (B, 1) of one image: a sample's 0-d index is a 1-vector (np.ascontiguousarray)
        stamps = self._stamps(ks[:, None] if self.steps is None else ks)
        return {**images, "p": _tensor(p), "q": _tensor(q), **stamps}

    def __getitem__(self, idx: int) -> Sample:
        ks = self.frames_of(idx)
        p, q = self._absolute(ks)
        if self.steps is None:
            images = {"image": self._pixels(self._image(int(ks), corrupt=True))}
        else:
            images = {"images": self._pixels(self._images(ks))}
        return {**images, "p": _tensor(p), "q": _tensor(q), **self._stamps(ks)}


class _PairSamples(SampleDataset):
    """Consecutive frames ``(i, i+1)`` inside the range."""

    def __len__(self) -> int:
        return max(len(self.frames) - 1, 0)

    def frames_of(self, idx: int) -> np.ndarray:
        i = self.frames.start + _item(idx, len(self))
        return np.array([i, i + 1], dtype=np.int64)

    def _pair_batch(self, a: np.ndarray) -> Sample:
        """Labels and stamps of the pairs starting at frames ``a`` (``(B,)``)."""
        dp, dq = self.data.consecutive
        return {"dp": _tensor(dp[a]), "dq": _tensor(dq[a]), **self._stamps(np.stack([a, a + 1], axis=1))}

    def _pair_labels(self, ks: np.ndarray) -> Sample:
        dp, dq = self.data.consecutive
        i = int(ks[0])
        return {"dp": _tensor(dp[i]), "dq": _tensor(dq[i]), **self._stamps(ks)}


class RprVisualSamples(_PairSamples):
    """RPR_V: image pairs ``(i, i+1)``; ``with_imu=True`` adds the interval's IMU window."""

    kind = "rpr_v"
    needs_images = True

    def __init__(
        self,
        data: SequenceData,
        frames: range | None = None,
        *,
        stats: NormStats,
        with_imu: bool = False,
        **options: Any,
    ) -> None:
        self.with_imu = with_imu
        super().__init__(data, frames, stats=stats, **options)

    @property
    def uses_imu(self) -> bool:
        return self.with_imu

    def batch_of(self, idx: np.ndarray) -> Sample | None:
        if not self.raw_images or self._corrupted is not None:
            return None
        a = self.frames.start + np.asarray(idx, dtype=np.int64)
        out = {"images": self._read_images(np.stack([a, a + 1], axis=1)), **self._pair_batch(a)}
        if self.with_imu:
            out.update(self._windows(a, a + 1))
        return out

    def __getitem__(self, idx: int) -> Sample:
        ks = self.frames_of(idx)
        sample = {"images": self._pixels(self._images(ks)), **self._pair_labels(ks)}
        if self.with_imu:
            sample.update({k: v[0] for k, v in self._window_sample(ks[:1], ks[1:]).items()})
        return sample


class RprInertialSamples(_PairSamples):
    """RPR_I: the IMU window of the interval ``(i, i+1)``; ``gyro_rotation=True`` adds
    ``gyro_dq``, the raw gyroscope integrated over the interval, and ``gyro_dq_jac``, its
    Jacobian in a constant gyroscope bias (the gyro-integration references)."""

    kind = "rpr_i"
    needs_imu = True

    def __init__(
        self,
        data: SequenceData,
        frames: range | None = None,
        *,
        stats: NormStats,
        gyro_rotation: bool = False,
        **options: Any,
    ) -> None:
        super().__init__(data, frames, stats=stats, **options)
        self.gyro_rotation = gyro_rotation

    def batch_of(self, idx: np.ndarray, *, windows: bool = True) -> Sample:
        """Samples ``idx`` collated (any mode: no images); ``windows=False``: without the IMU
        windows (:mod:`vibench.samples.resident` gathers them on the device)."""
        a = self.frames.start + np.asarray(idx, dtype=np.int64)
        out = self._pair_batch(a)
        if windows:
            out.update(self._windows(a, a + 1))
        if self.gyro_rotation:
            out.update(self._gyro_intervals(a, a + 1))
        return out

    def __getitem__(self, idx: int) -> Sample:
        ks = self.frames_of(idx)
        window = {k: v[0] for k, v in self._window_sample(ks[:1], ks[1:]).items()}
        sample = {**window, **self._pair_labels(ks)}
        if self.gyro_rotation:
            sample.update({k: v[0] for k, v in self._gyro_intervals(ks[:1], ks[1:]).items()})
        return sample


class FusionSamples(AprSamples):
    """VI fusion: a tuple of ``steps >= 2`` frames, the windows between them, both label kinds;
    ``gyro_rotation=True`` adds the integrated raw gyroscope of each step's interval and its
    bias Jacobian (``gyro_dq``, ``gyro_dq_jac``; with ``imu_per_frame`` the interval ending at
    each frame, the first frame's the identity), for the fusion methods' ``gyro_residual``."""

    kind = "fusion"
    needs_imu = True

    def __init__(
        self,
        data: SequenceData,
        frames: range | None = None,
        *,
        stats: NormStats,
        steps: int = 3,
        gap: int = 1,
        imu_per_frame: bool = False,
        gyro_rotation: bool = False,
        **options: Any,
    ) -> None:
        if steps is None or steps < 2:
            raise VibenchError(f"fusion samples need steps >= 2 frames, got {steps}")
        if gyro_rotation and gap != 1:
            raise VibenchError(f"gyro_rotation needs consecutive frames (gap 1), got gap {gap}")
        super().__init__(data, frames, stats=stats, steps=steps, gap=gap, **options)
        self.imu_per_frame = imu_per_frame
        self.gyro_rotation = gyro_rotation

    def __getitem__(self, idx: int) -> Sample:
        ks = self.frames_of(idx)
        p, q = self._absolute(ks)
        dp, dq = self._relative(ks[:-1], ks[1:])
        starts, ends = (ks, ks) if self.imu_per_frame else (ks[:-1], ks[1:])
        sample = {
            "images": self._pixels(self._images(ks)),
            "p": _tensor(p),
            "q": _tensor(q),
            "dp": _tensor(dp),
            "dq": _tensor(dq),
            **self._window_sample(starts, ends),
            **self._stamps(ks),
        }
        if self.gyro_rotation:  # apr: the interval ending at each frame (the relative head's)
            a, b = (np.concatenate([ks[:1], ks[:-1]]), ks) if self.imu_per_frame else (ks[:-1], ks[1:])
            sample.update(self._gyro_intervals(a, b))
        return sample

    def batch_of(self, idx: np.ndarray) -> Sample | None:
        if not self.raw_images or self._corrupted is not None:
            return None
        ks = self._batch_frames(idx)  # (B, S)
        p, q = self._absolute(ks)
        dp, dq = self._relative(ks[:, :-1], ks[:, 1:])
        starts, ends = (ks, ks) if self.imu_per_frame else (ks[:, :-1], ks[:, 1:])
        out = {
            "images": self._read_images(ks),
            "p": _tensor(p),
            "q": _tensor(q),
            "dp": _tensor(dp),
            "dq": _tensor(dq),
            **self._windows(starts, ends),
            **self._stamps(ks),
        }
        if self.gyro_rotation:
            first = np.concatenate([ks[:, :1], ks[:, :-1]], axis=1)
            a, b = (first, ks) if self.imu_per_frame else (ks[:, :-1], ks[:, 1:])
            out.update(self._gyro_interval_batch(a, b))
        return out


def _item(idx: int, n: int) -> int:
    idx = int(idx)
    if idx < 0:
        idx += n
    if not 0 <= idx < n:
        raise IndexError(f"sample {idx} out of range for {n} samples")
    return idx
