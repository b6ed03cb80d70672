"""The validation split: the last part of each training sequence's frames, contiguous in time."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from vibench.errors import VibenchError
from vibench.samples.clock import frame_clock
from vibench.samples.constants import VAL_FRACTION, VIRTUAL_RATE_HZ
from vibench.samples.sequence_data import SequenceData
from vibench.trajectory.sequence import Sequence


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
        raise VibenchError(
            f"cannot carve {fraction:.0%} validation frames out of {n_frames} "
            "frames: nothing left to train on"
        )
    return range(n_frames - n_val), range(n_frames - n_val, n_frames)


def split_validation(
    sequences: Iterable[Sequence | SequenceData],
    fraction: float = VAL_FRACTION,
    *,
    virtual_rate_hz: float = VIRTUAL_RATE_HZ,
) -> list[SplitRanges]:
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
