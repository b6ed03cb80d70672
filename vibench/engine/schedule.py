"""Learning-rate schedules, computed from the step alone so that ``--resume`` is exact."""

from __future__ import annotations

import math
from typing import Any

#: Where each parameter group keeps its un-scheduled rate (saved with the optimizer state).
BASE_KEY = "vibench_base_lr"


def lr_factor(step: int, total: int, schedule: str, *, warmup: float = 0.0, final: float = 0.05) -> float:
    """The rate of step ``step`` (0-based) of ``total`` as a fraction of the base rate: a linear
    warm-up over the first ``warmup`` share of the steps, then constant or a cosine from 1 down to
    ``final`` at the last step."""
    if total <= 0:
        return 1.0
    n_warm = int(round(warmup * total))
    if step < n_warm:
        return (step + 1) / (n_warm + 1)
    if schedule == "constant":
        return 1.0
    span = max(total - 1 - n_warm, 1)
    t = min(max(step - n_warm, 0) / span, 1.0)
    return final + (1.0 - final) * 0.5 * (1.0 + math.cos(math.pi * t))


def apply_lr(optimizer: Any, factor: float) -> None:
    """Set every parameter group's rate to its base rate times ``factor``."""
    for group in optimizer.param_groups:
        group.setdefault(BASE_KEY, group["lr"])
        group["lr"] = group[BASE_KEY] * factor
