"""Statistics over runs: seed aggregation, bootstrap intervals, paired comparison with a baseline.

numpy only (no torch, no scipy needed). Conventions:

* The spread over runs is the **sample** standard deviation (``ddof=1``); one run has none (NaN).
* Intervals are percentile bootstrap intervals (``n_boot`` resamples, a fixed ``seed`` so a table
  is reproducible). They are **stratified**: each stratum (a sequence) keeps its own runs and only
  its seeds are resampled, so a sequence with an easy trajectory never stands in for a hard one.
  The statistic is the mean over strata of each stratum's mean -- the "average over sequences".
* A **paired** comparison uses only the (sequence, seed) cells that both the method and the
  baseline have. Its ratio is a *gain*: ``baseline / method`` for errors (lower is better),
  ``method / baseline`` when higher is better, so a gain above 1 is always an improvement. Its
  interval resamples the pairs (together) within each sequence. It is *significant* when the
  interval excludes 1. The probability of improvement is the share of paired cells where the
  method is better (ties count one half).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

N_BOOT = 4000


def mean_std(values: Sequence[float]) -> tuple[float, float, int]:
    """(mean, sample std, n); std is NaN for fewer than two values, both NaN for none."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return math.nan, math.nan, 0
    std = float(np.std(v, ddof=1)) if v.size > 1 else math.nan
    return float(np.mean(v)), std, int(v.size)


def _check_level(level: float) -> float:
    if not 0.0 < level < 100.0:
        from vibench.errors import VibenchError

        raise VibenchError(f"--ci must be a confidence level in percent, between 0 and 100, not "
                           f"{level:g}")
    return float(level)


def _resampled_means(strata: Sequence[np.ndarray], n_boot: int, rng: np.random.Generator
                     ) -> np.ndarray:
    """(n_boot, n_strata) means of each stratum resampled with replacement."""
    out = np.empty((n_boot, len(strata)))
    for j, values in enumerate(strata):
        idx = rng.integers(0, len(values), size=(n_boot, len(values)))
        out[:, j] = values[idx].mean(axis=1)
    return out


def stratified_mean(strata: Sequence[Sequence[float]]) -> float:
    """The mean over strata of each stratum's mean (NaN if any stratum is empty)."""
    if not strata or any(len(s) == 0 for s in strata):
        return math.nan
    return float(np.mean([np.mean(np.asarray(s, dtype=float)) for s in strata]))


def bootstrap_ci(strata: Sequence[Sequence[float]], level: float = 95.0, *, n_boot: int = N_BOOT,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile interval of :func:`stratified_mean`, resampling the values of each stratum.

    One stratum of one value gives a zero-width interval at that value; an empty stratum NaNs.
    """
    level = _check_level(level)
    arrays = [np.asarray(s, dtype=float) for s in strata]
    if not arrays or any(a.size == 0 for a in arrays):
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    stats = _resampled_means(arrays, n_boot, rng).mean(axis=1)
    tail = (100.0 - level) / 2.0
    lo, hi = np.percentile(stats, [tail, 100.0 - tail])
    return float(lo), float(hi)


@dataclass(frozen=True)
class Paired:
    """A method against a baseline on their common (stratum, seed) cells."""

    gain: float  # > 1: the method is better
    low: float
    high: float
    p_better: float  # share of paired cells where the method is better
    pairs: int
    level: float

    @property
    def significant(self) -> bool:
        """Whether the interval excludes 1 (no change)."""
        return math.isfinite(self.low) and math.isfinite(self.high) and not (
            self.low <= 1.0 <= self.high)


def paired_gain(pairs: Sequence[Sequence[tuple[float, float]]], *, higher_is_better: bool = False,
                level: float = 95.0, n_boot: int = N_BOOT, seed: int = 0) -> Paired:
    """``pairs[s]`` = the (method, baseline) values of stratum ``s``, one pair per seed.

    gain = (mean over strata of the baseline's stratum means) / (same for the method) for errors,
    the inverse when higher is better; its interval resamples pairs within each stratum.
    """
    level = _check_level(level)
    strata = [np.asarray(p, dtype=float).reshape(-1, 2) for p in pairs if len(p)]
    if not strata:
        return Paired(math.nan, math.nan, math.nan, math.nan, 0, level)
    method = np.mean([s[:, 0].mean() for s in strata])
    base = np.mean([s[:, 1].mean() for s in strata])

    def ratio(m: np.ndarray | float, b: np.ndarray | float) -> np.ndarray | float:
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.divide(m, b) if higher_is_better else np.divide(b, m)

    rng = np.random.default_rng(seed)
    m_boot = np.zeros(n_boot)
    b_boot = np.zeros(n_boot)
    for s in strata:
        idx = rng.integers(0, len(s), size=(n_boot, len(s)))
        m_boot += s[idx, 0].mean(axis=1)
        b_boot += s[idx, 1].mean(axis=1)
    boot = np.asarray(ratio(m_boot, b_boot), dtype=float)
    boot = boot[np.isfinite(boot)]
    tail = (100.0 - level) / 2.0
    lo, hi = (np.percentile(boot, [tail, 100.0 - tail]) if boot.size else (math.nan, math.nan))
    allp = np.concatenate(strata)
    better = allp[:, 0] > allp[:, 1] if higher_is_better else allp[:, 0] < allp[:, 1]
    ties = allp[:, 0] == allp[:, 1]
    p_better = float((better.sum() + 0.5 * ties.sum()) / len(allp))
    return Paired(float(ratio(method, base)), float(lo), float(hi), p_better, int(len(allp)), level)
