"""Input preparation for method networks (public plugin API).

- :func:`as_rgb`: gray images (C = 1) repeated to 3 channels, so ImageNet-shaped backbones
  (:class:`vibench.nn.backbones.GoogLeNetTrunk`) take the samples of any dataset.
- :func:`stack_pair`: an image pair ``(B, 2, C, H, W)`` stacked on channels ``(B, 2C, H, W)``
  (C forced to 3), FlowNet's input (:class:`vibench.nn.backbones.FlowNetSEncoder` takes 6 channels).
- :func:`normalize_position` / :func:`denormalize_position`: positions in units of the training
  split's spread (``stats`` is ``ModelContext.stats``), as PoseNet regresses them.
"""

from __future__ import annotations

from typing import Any

import torch


def as_rgb(images: torch.Tensor) -> torch.Tensor:
    """(..., C, H, W) with C = 1 repeated to 3 channels (gray images fed as 3 channels)."""
    if images.shape[-3] == 1:
        return images.expand(*images.shape[:-3], 3, *images.shape[-2:])
    return images


def stack_pair(images: torch.Tensor) -> torch.Tensor:
    """(B, 2, C, H, W) -> (B, 2C, H, W): FlowNet's channel-stacked image pair (C = 3)."""
    images = as_rgb(images)
    return images.flatten(1, 2)


def _position_moments(stats: Any, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    mean = torch.as_tensor(stats.position_mean, dtype=like.dtype, device=like.device)
    std = torch.as_tensor(stats.position_std, dtype=like.dtype, device=like.device)
    return mean, std


def normalize_position(p: torch.Tensor, stats: Any) -> torch.Tensor:
    """Metres -> units of the training positions' spread: ``(p - mean) / std`` per axis."""
    mean, std = _position_moments(stats, p)
    return (p - mean) / std


def denormalize_position(p: torch.Tensor, stats: Any) -> torch.Tensor:
    """Inverse of :func:`normalize_position`: back to metres (what ``predict`` returns)."""
    mean, std = _position_moments(stats, p)
    return p * std + mean


__all__ = ["as_rgb", "denormalize_position", "normalize_position", "stack_pair"]
