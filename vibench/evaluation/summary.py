"""The summary statistics of an error array, as evo computes them (the statistic fields of a
result record, :mod:`vibench.results.records`)."""

from __future__ import annotations

import math
from typing import Any

from vibench.results.records import STAT_KEYS


def statistics(errors: Any) -> dict[str, float]:
    """rmse, mean, median, std, min, max, sse of an error array, as evo computes them."""
    import numpy as np

    e = np.asarray(errors, dtype=float)
    if e.size == 0:
        return {k: math.nan for k in STAT_KEYS}
    sq = e * e
    return {
        "rmse": math.sqrt(float(np.mean(sq))),
        "mean": float(np.mean(e)),
        "median": float(np.median(e)),
        "std": float(np.std(e)),
        "min": float(np.min(e)),
        "max": float(np.max(e)),
        "sse": float(np.sum(sq)),
    }
