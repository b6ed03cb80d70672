"""Sampling constants shared by the sample modules."""

from __future__ import annotations

import torch

IMU_WINDOW = 200
#: Where an interval's IMU window lies: around the interval (the paper's) or ending at its end.
IMU_WINDOWS = ("centred", "causal")
DEFAULT_IMU_WINDOW = "centred"
VIRTUAL_RATE_HZ = 20.0
VAL_FRACTION = 0.1
STD_FLOOR = 1e-8  # a constant channel gets std 1 instead of dividing by ~0

Sample = dict[str, torch.Tensor]
