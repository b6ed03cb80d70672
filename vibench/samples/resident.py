"""Inertial samples resident on the device: a split's IMU streams, labels and window starts are
put on the accelerator once, and each batch is gathered there by index, with no loader process,
no per-batch transfer and no per-sample Python.

Why: IMUNet's sample is a 200 x 6 window (4.8 KB) and its model costs 0.4 GFLOP, so a GPU
consumes on the order of a million samples a second -- far more than any loader on the host can
collate and send (``benchmarks/bench_scale.py``: the rpr_i row). The data is small: EuRoC's whole
IMU stream is 23 MB of float32, where its windows laid out one per sample would be twenty times
that (neighbouring windows overlap by 190 of 200 samples).

:func:`resident` takes a split of ``rpr_i`` samples (one sequence, a concatenation, subsets) and
returns :class:`ResidentSamples` on a device, or None for anything else; :class:`ResidentLoader`
iterates it in a given order, as the engine's DataLoader would (same batches, same order,
``drop_last`` the same). The windows are the per-sample path's numbers: the same normalised
stream, the same clamping at the stream's ends and the same ``imu_valid`` mask
(tests/test_device_images.py).
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from typing import Any

import numpy as np
import torch
from torch.utils.data import ConcatDataset, Subset

from vibench.samples.datasets import RprInertialSamples


def _parts(dataset: Any) -> list[tuple[RprInertialSamples, np.ndarray]] | None:
    """The rpr_i sample datasets ``dataset`` (one, or a concatenation) is made of, each with
    its indices; None when any part is something else."""
    if isinstance(dataset, RprInertialSamples):
        return [(dataset, np.arange(len(dataset), dtype=np.int64))]
    if isinstance(dataset, ConcatDataset):
        out = []
        for d in dataset.datasets:
            part = _parts(d)
            if part is None:
                return None
            out += part
        return out
    return None


class ResidentSamples:
    """A split's rpr_i samples on ``device``: the IMU streams of its sequences end to end, and
    per sample its window's start, its stream's bounds, its labels and stamps."""

    def __init__(self, parts: list[tuple[RprInertialSamples, np.ndarray]], device: torch.device) -> None:
        gyro, accel, start, lo, hi, fields = [], [], [], [], [], []
        offset = 0
        window = {d.window for d, _ in parts}
        if len(window) != 1:
            raise ValueError(f"one IMU window length per split, got {sorted(window)}")
        for d, idx in parts:
            n = len(d.data.imu_t_ns)
            a = d.frames.start + idx
            gyro.append(d._gyro)
            accel.append(d._accel)
            start.append(offset + d.window_starts(a, a + 1))
            lo.append(np.full(len(idx), offset))
            hi.append(np.full(len(idx), offset + n))
            fields.append(d.batch_of(idx, windows=False))
            offset += n

        def put(array: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(np.ascontiguousarray(array)).to(device)

        self.device = device
        self.gyro = put(np.concatenate(gyro).astype(np.float32, copy=False))
        self.accel = put(np.concatenate(accel).astype(np.float32, copy=False))
        self.start, self.lo, self.hi = (put(np.concatenate(x).astype(np.int64)) for x in (start, lo, hi))
        self.fields = {k: torch.cat([f[k] for f in fields]).to(device) for k in fields[0]}
        self.offsets = torch.arange(window.pop(), dtype=torch.int64, device=device)

    def __len__(self) -> int:
        return len(self.start)

    def select(self, indices: Any) -> ResidentSamples:
        """The samples ``indices`` (a Subset's) as resident samples sharing these streams."""
        out = copy.copy(self)
        sel = torch.as_tensor(np.asarray(indices, dtype=np.int64), device=self.device)
        out.start, out.lo, out.hi = self.start[sel], self.lo[sel], self.hi[sel]
        out.fields = {k: v[sel] for k, v in self.fields.items()}
        return out

    def batch(self, sel: torch.Tensor) -> dict[str, torch.Tensor]:
        """Samples ``sel`` (int64 on the device), collated, windows gathered from the streams."""
        idx = self.start[sel, None] + self.offsets
        lo, hi = self.lo[sel, None], self.hi[sel, None]
        valid = (idx >= lo) & (idx < hi)
        idx = torch.minimum(torch.maximum(idx, lo), hi - 1)
        out = {k: v[sel] for k, v in self.fields.items()}
        out.update(gyro=self.gyro[idx], accel=self.accel[idx], imu_valid=valid)
        return out


def resident(dataset: Any, device: torch.device) -> ResidentSamples | None:
    """``dataset``'s samples resident on ``device`` (built once per dataset and device, kept on
    the dataset), or None when it is not made of rpr_i samples."""
    key = f"_vibench_resident_{device}"
    found = getattr(dataset, key, None)
    if found is not None:
        return found
    if isinstance(dataset, Subset):
        inner = resident(dataset.dataset, device)
        out = None if inner is None else inner.select(dataset.indices)
    else:
        parts = _parts(dataset)
        out = ResidentSamples(parts, device) if parts else None
    if out is None:
        return None
    setattr(dataset, key, out)
    return out


class ResidentLoader:
    """Batches of resident samples in ``order`` (None: in sequence), ``batch_size`` at a time,
    the last short batch dropped when ``drop_last``: the DataLoader's batches."""

    def __init__(
        self,
        samples: ResidentSamples,
        batch_size: int,
        order: list[int] | None = None,
        drop_last: bool = False,
    ) -> None:
        self.samples, self.batch_size, self.drop_last = samples, batch_size, drop_last
        n = len(samples) if order is None else len(order)
        chosen = torch.arange(n) if order is None else torch.as_tensor(order, dtype=torch.int64)
        self.order = chosen.to(samples.device)

    def __len__(self) -> int:
        n = len(self.order)
        return n // self.batch_size if self.drop_last else -(-n // self.batch_size)

    def __iter__(self) -> Iterator[dict[str, torch.Tensor]]:
        # a DataLoader's iterator draws its base seed from the global generator: so does this,
        # so a run's dropout and augmentation draw the same numbers through either loader
        torch.empty((), dtype=torch.int64).random_()
        for b in range(len(self)):
            yield self.samples.batch(self.order[b * self.batch_size : (b + 1) * self.batch_size])
