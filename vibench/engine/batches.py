"""Batches on devices and what a dataset's batches hold: the helpers training and prediction share."""

from __future__ import annotations

from typing import Any

import torch


def to_device(batch: dict[str, Any], device: torch.device) -> dict[str, Any]:
    return {
        k: v.to(device, non_blocking=True) if isinstance(v, torch.Tensor) else v for k, v in batch.items()
    }


def image_channels(dataset: Any) -> int:
    """Channels of a dataset's images (0 for inertial-only samples)."""
    item = dataset[0]
    for key in ("image", "images"):
        if key in item:
            return int(item[key].shape[-3])
    return 0
