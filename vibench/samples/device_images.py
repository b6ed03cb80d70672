"""Images normalised on the device, by whole batches: samples carry uint8 pixels as the image cache
holds them, and :func:`normalize_batch` turns a batch's images into the float32 ``(..., C, H, W)``
the per-sample path gives (``x * scale - offset`` per channel, the same two float32 operations, so
the numbers are the same) after the batch is on the device.

Why: at the paper's size a float32 image is four times the bytes of its uint8 pixels, and turning
pixels into floats is most of a sample's cost on a loader worker (bench_scale.py measures both);
on a GPU the conversion costs nothing and the host sends a quarter of the bytes.

:func:`raw_images` makes the uint8 view of a dataset (a copy; the original keeps normalising, for
every other reader of it), each sample with its ``image_scale`` and ``image_offset`` (the training
split's statistics, float32 per channel); :func:`normalize_batch` consumes those two keys. It is
fetched a batch at a time (``__getitems__``; a loader over it takes :func:`collate`): one gather of
the image store and one of the IMU stream per batch where the kind has a batch path (every kind
but corrupted images), so no per-sample Python either.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch.utils.data import ConcatDataset, Dataset, Subset, default_collate

from vibench.samples.datasets import SampleDataset

#: the keys of a sample that hold images
IMAGE_KEYS = ("image", "images")
AFFINE_KEYS = ("image_scale", "image_offset")


class _Batched(Dataset[dict[str, Any]]):
    """A sample dataset fetched a batch at a time; in raw mode (``affine``) its samples also carry
    their images' normalisation."""

    def __init__(self, inner: Any, affine: bool) -> None:  # a SampleDataset (raw mode: affine)
        self.inner = inner
        self.affine = None
        if affine:
            scale, offset = inner._scale, inner._offset
            self.affine = torch.from_numpy(scale.copy()), torch.from_numpy(offset.copy())

    def __len__(self) -> int:
        return len(self.inner)

    def __getitem__(self, idx: int) -> dict[str, Any]:
        sample = self.inner[idx]
        if self.affine is not None:
            sample["image_scale"], sample["image_offset"] = self.affine
        return sample

    def __getitems__(self, indices: Sequence[int]) -> dict[str, Any]:
        """A whole batch, collated: one gather of the image store and of the IMU stream where the
        kind has a batch path (:meth:`SampleDataset.batch_of`), else sample by sample."""
        batch = self.inner.batch_of(np.asarray(indices, dtype=np.int64))
        if batch is None:
            return default_collate([self[i] for i in indices])
        if self.affine is not None:
            n = len(indices)
            batch["image_scale"] = self.affine[0].expand(n, -1)
            batch["image_offset"] = self.affine[1].expand(n, -1)
        return batch


class _RawConcat(ConcatDataset):
    """Raw sample datasets end to end, fetched a batch at a time: each part's samples at once,
    put back in the order asked for."""

    def __getitems__(self, indices: Sequence[int]) -> dict[str, Any]:
        idx = np.asarray(indices, dtype=np.int64)
        part = np.searchsorted(self.cumulative_sizes, idx, side="right")
        batches, order = [], []
        for d in np.unique(part):
            sel = np.flatnonzero(part == d)
            start = self.cumulative_sizes[d - 1] if d > 0 else 0
            batches.append(self.datasets[d].__getitems__((idx[sel] - start).tolist()))
            order.append(sel)
        if len(batches) == 1:
            return batches[0]
        out = {}
        for key, first in batches[0].items():  # each part's rows written where they were asked for
            whole = torch.empty((len(idx), *first.shape[1:]), dtype=first.dtype)
            rows = whole.numpy()  # numpy's row copies: torch's gather of uint8 images is slower
            for batch, sel in zip(batches, order, strict=True):
                rows[sel] = np.asarray(batch[key])
            out[key] = whole
        return out


def collate(data: Any) -> Any:
    """The collate function of a loader over :func:`raw_images`: its batches come collated."""
    return data if isinstance(data, dict) else default_collate(data)


def raw_images(dataset: Any) -> Any:
    """``dataset`` fetched a batch at a time (:func:`collate`), with uint8 images and their
    affine in each sample (concatenations and subsets of sample datasets too); a dataset that
    is not made of sample datasets is returned as it is."""
    if isinstance(dataset, ConcatDataset):
        parts = [raw_images(d) for d in dataset.datasets]
        whole = all(isinstance(d, (_Batched, _RawConcat)) for d in parts)
        return _RawConcat(parts) if whole else ConcatDataset(parts)
    if isinstance(dataset, Subset):
        return Subset(raw_images(dataset.dataset), dataset.indices)
    if isinstance(dataset, SampleDataset) and dataset.needs_images:
        raw = copy.copy(dataset)
        raw.raw_images = True
        return _Batched(raw, affine=True)
    if isinstance(dataset, SampleDataset):
        return _Batched(dataset, affine=False)
    return dataset


def normalize_batch(batch: dict[str, Any]) -> dict[str, Any]:
    """A collated batch (on its device) with uint8 ``(..., H, W, C)`` images as float32
    ``(..., C, H, W)``, ``x * scale - offset``; a batch without the affine keys is returned as it is."""
    if "image_scale" not in batch:
        return batch
    out = {k: v for k, v in batch.items() if k not in AFFINE_KEYS}
    scale, offset = batch["image_scale"][0], batch["image_offset"][0]  # one split's statistics
    for key in IMAGE_KEYS:
        if key in out and out[key].dtype == torch.uint8:
            pixels = out[key].float() * scale - offset  # (..., H, W, C), per-channel affine
            out[key] = pixels.movedim(-1, -3).clone(memory_format=torch.contiguous_format)
    return out
