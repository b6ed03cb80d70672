"""Building the datasets of a split: by kind, with the training statistics, per sequence or
concatenated."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from torch.utils.data import ConcatDataset

from vibench.errors import UnknownNameError, VibenchError
from vibench.samples.constants import (
    DEFAULT_IMU_WINDOW,
    IMU_WINDOW,
    VAL_FRACTION,
    VIRTUAL_RATE_HZ,
    Sample,
)
from vibench.samples.datasets import (
    AprSamples,
    FusionSamples,
    RprInertialSamples,
    RprVisualSamples,
    SampleDataset,
)
from vibench.samples.normalization import NormStats, compute_stats
from vibench.samples.sequence_data import ImageOptions, SequenceData
from vibench.samples.validation import SplitRanges, split_validation
from vibench.trajectory.sequence import Sequence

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


def make_dataset(
    kind: str, data: SequenceData, frames: range | None = None, *, stats: NormStats, **options: Any
) -> SampleDataset:
    """A dataset of ``kind`` over ``frames`` of ``data``; ``options`` go to its constructor
    (``steps``, ``gap``, ``with_imu``, ``imu_per_frame``, ``gyro_rotation``, ``corruption``,
    ``corrupt``, ``window``, ``imu_window``)."""
    return sample_type(kind)(data, frames, stats=stats, **options)


def load_data(
    kind: str,
    sequences: Iterable[Sequence],
    *,
    image: ImageOptions = ImageOptions(),
    virtual_rate_hz: float = VIRTUAL_RATE_HZ,
) -> list[SequenceData]:
    """:class:`SequenceData` per sequence, with images only when ``kind`` uses them."""
    uses_images = sample_type(kind).needs_images
    return [
        SequenceData(s, images=image if uses_images else None, virtual_rate_hz=virtual_rate_hz)
        for s in sequences
    ]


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


def training_datasets(
    kind: str,
    sequences: Iterable[Sequence],
    *,
    val_fraction: float = VAL_FRACTION,
    image: ImageOptions = ImageOptions(),
    virtual_rate_hz: float = VIRTUAL_RATE_HZ,
    stats: NormStats | None = None,
    **options: Any,
) -> TrainingSamples:
    """Train/val datasets over the training sequences: the last ``val_fraction`` of each is val.

    ``stats`` None: computed from the training split (:func:`compute_stats`). ``options`` as in
    :func:`make_dataset` (a ``corruption`` applies to both splits).
    """
    data = load_data(kind, sequences, image=image, virtual_rate_hz=virtual_rate_hz)
    splits = split_validation(data, val_fraction)
    if stats is None:
        stats = compute_stats(
            data,
            [s.train for s in splits],
            options.get("window", IMU_WINDOW),
            options.get("imu_window", DEFAULT_IMU_WINDOW),
        )
    train = [
        make_dataset(kind, d, s.train, stats=stats, **options) for d, s in zip(data, splits, strict=False)
    ]
    val = [make_dataset(kind, d, s.val, stats=stats, **options) for d, s in zip(data, splits, strict=False)]
    return TrainingSamples(concat(train), concat(val), stats, splits, data)


def sequence_datasets(
    kind: str,
    sequences: Iterable[Sequence],
    *,
    stats: NormStats,
    image: ImageOptions = ImageOptions(),
    virtual_rate_hz: float = VIRTUAL_RATE_HZ,
    **options: Any,
) -> list[SampleDataset]:
    """One dataset per (test) sequence over all its frames, e.g. for ``vibench predict``
    (``corruption="blur:3"`` for a robustness run); ``stats`` are the run's training stats."""
    data = load_data(kind, sequences, image=image, virtual_rate_hz=virtual_rate_hz)
    return [make_dataset(kind, d, None, stats=stats, **options) for d in data]
