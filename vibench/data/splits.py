"""A dataset's split for one task: its training, validation and test sequences."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Split:
    name: str
    task: str
    train: tuple[str, ...]
    test: tuple[str, ...]
    val: tuple[str, ...] = ()  # empty: carve val_fraction out of every training sequence
    val_fraction: float = 0.1
