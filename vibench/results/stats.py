"""Inference over seeds: intervals of a mean, a method against a baseline, Holm, seeds needed.

The unit of replication is the **seed**: one training run produces every sequence's number, so
the (sequence, seed) cells of one seed are correlated and are never resampled as if they were
independent. Every comparison first reduces a method to one number per seed, the mean over the
sequences of that seed's values, and then works on those numbers. Conventions:

* The spread over runs is the sample standard deviation (``ddof=1``); one run has none (NaN).
* A *gain* is > 1 when the method is better: ``baseline / method`` for errors, ``method /
  baseline`` when higher is better. It is estimated on the log scale, where a ratio is a
  difference: ``gain = exp(mean of the per-seed log gains)`` (a geometric mean over seeds), and
  its interval is the t-interval of that mean, shown back in the gain scale.
* **Paired** (the method's run of seed *s* started from the baseline's run of seed *s*, as a
  fusion method starts from its baselines): per seed ``d_s = log(baseline_s / method_s)``;
  Student's t with ``n - 1`` degrees of freedom on the ``d_s`` of the seeds both have. Beside it,
  the exact sign-flip permutation p-value over all ``2^n`` flips, which needs no normality but
  cannot go below ``2 / 2^n`` (0.25 at 3 seeds, 0.0625 at 5), so it is shown, never the rule.
* **Unpaired** (independent runs: two methods trained from scratch, a reference): Welch's t on
  the per-seed log values of each (Welch–Satterthwaite degrees of freedom), with the exact
  permutation p-value over all relabellings of the seeds beside it.
* *Significant* means the two-sided t p-value is below ``1 - level/100``, equivalently the
  interval excludes 1; over the rows of one table, after Holm's correction (:func:`holm`).
* *Seeds needed* (:func:`seeds_needed`): the fewest seeds per method at which the t-test detects
  a given log gain with the given power, at the observed per-seed spread (noncentral t), at the
  level the verdict holds the row to (Holm's, :func:`holm_levels`).

:mod:`vibench.results.calibration` simulates null grids and shows these rules hold their level at
3 seeds, where the percentile bootstrap this module replaced did not.

numpy and scipy only (no torch).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from vibench.errors import VibenchError

#: the most seeds :func:`seeds_needed` looks at before it answers "more than this"
MAX_SEEDS = 10_000
#: exact permutation tests enumerate at most this many arrangements; beyond, a fixed random sample
_EXACT_LIMIT = 1 << 16
PAIRED = "paired"
UNPAIRED = "welch"


def check_level(level: float) -> float:
    """``level`` (a confidence level in percent) as a float, or an error naming the setting."""
    if not 0.0 < level < 100.0:
        raise VibenchError(f"ci: a confidence level is in percent, between 0 and 100, not {level:g}")
    return float(level)


def mean_std(values: Sequence[float]) -> tuple[float, float, int]:
    """(mean, sample std, n); std is NaN for fewer than two values, both NaN for none."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return math.nan, math.nan, 0
    std = float(np.std(v, ddof=1)) if v.size > 1 else math.nan
    return float(np.mean(v)), std, int(v.size)


def _t_quantile(level: float, df: Any) -> Any:
    """Student's t quantile of a two-sided ``level`` % interval (elementwise over ``df``)."""
    from scipy import stats

    return stats.t.ppf(0.5 + level / 200.0, df)


def t_half_width(values: np.ndarray, level: float = 95.0) -> np.ndarray:
    """Half the width of Student's t interval (``n - 1`` degrees of freedom) of the mean of
    ``values`` along the last axis: the ``--ci`` of a table's cells, for one cell or many."""
    v = np.asarray(values, dtype=float)
    n = v.shape[-1]
    return np.asarray(_t_quantile(level, n - 1) * np.std(v, axis=-1, ddof=1) / np.sqrt(n))


def t_interval(values: Sequence[float], level: float = 95.0) -> tuple[float, float]:
    """Student's t interval of the mean of ``values`` (independent runs), ``n - 1`` degrees of
    freedom; NaN for fewer than two values, zero width when they are all equal."""
    level = check_level(level)
    mean, _, n = mean_std(values)
    if n < 2:
        return math.nan, math.nan
    half = float(t_half_width(np.asarray(values, dtype=float), level))
    return mean - half, mean + half


def sign_flip_p(d: Sequence[float]) -> float:
    """Two-sided p of the exact sign-flip test of ``mean(d) = 0``: the share of the ``2^n`` sign
    patterns whose |mean| is at least the observed one (a random ``2^16`` of them beyond 16)."""
    x = np.asarray(d, dtype=float)
    if x.size == 0:
        return math.nan
    if x.size <= 16:
        signs = np.array(list(itertools.product((1.0, -1.0), repeat=x.size)))
    else:
        signs = np.random.default_rng(0).choice((1.0, -1.0), size=(_EXACT_LIMIT, x.size))
        signs[0] = 1.0
    stats = np.abs(signs @ x)
    observed = abs(float(x.sum()))
    return float(np.mean(stats >= observed - 1e-12 * max(1.0, observed)))


def permutation_p(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> float:
    """Two-sided p of the exact permutation test of equal means of two independent samples: the
    share of relabellings whose |difference of means| is at least the observed one."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.size == 0 or y.size == 0:
        return math.nan
    pooled = np.concatenate([x, y])
    n, total = x.size, pooled.size
    if math.comb(total, n) <= _EXACT_LIMIT:
        groups = np.zeros((math.comb(total, n), total), dtype=bool)
        for row, idx in enumerate(itertools.combinations(range(total), n)):
            groups[row, list(idx)] = True
    else:
        rng = np.random.default_rng(0)
        order = np.argsort(rng.random((_EXACT_LIMIT, total)), axis=1)
        groups = np.zeros((_EXACT_LIMIT, total), dtype=bool)
        np.put_along_axis(groups, order[:, :n], True, axis=1)
        groups[0] = np.arange(total) < n
    sums = groups @ pooled
    diffs = np.abs(sums / n - (pooled.sum() - sums) / (total - n))
    observed = abs(float(x.mean() - y.mean()))
    return float(np.mean(diffs >= observed - 1e-12 * max(1.0, observed)))


@dataclass(frozen=True)
class Gain:
    """A method against a baseline over seeds (:func:`paired_gain`, :func:`unpaired_gain`)."""

    gain: float  # > 1: the method is better
    low: float
    high: float
    #: two-sided p of the t-test (paired t, or Welch's t)
    p: float
    #: two-sided p of the exact sign-flip (paired) or permutation (unpaired) test
    p_exact: float
    design: str  # PAIRED or UNPAIRED
    #: seeds the method and the baseline contribute (equal when paired)
    seeds: int
    baseline_seeds: int
    #: seeds (paired) or (method seed, baseline seed) pairs (unpaired) where the method is better
    wins: int
    trials: int
    #: per-seed spread of the log values: of the differences (paired); of the method, and of the
    #: baseline (unpaired)
    spread: float
    baseline_spread: float
    level: float
    #: p after Holm's correction over the rows of a table (:func:`holm`); NaN: not corrected
    p_adjusted: float = math.nan
    #: seeds per method that would detect the gain asked about with 80 % power (None: unknown)
    needed: int | None = None
    #: the level Holm's step-down holds this row's own p to (``alpha / (k - rank)`` among the
    #: ``k`` rows with a p, :func:`adjust`); NaN: not corrected
    holm_alpha: float = math.nan

    @property
    def alpha(self) -> float:
        return 1.0 - self.level / 100.0

    @property
    def verdict_alpha(self) -> float:
        """The level the verdict holds the row's own t p-value to: Holm's for the row where the
        p-values were corrected, else ``1 - level/100``."""
        return self.holm_alpha if math.isfinite(self.holm_alpha) else self.alpha

    @property
    def log_gain(self) -> float:
        return math.log(self.gain) if self.gain > 0 else math.nan

    @property
    def significant(self) -> bool:
        """Whether the (Holm-adjusted, where adjusted) t p-value is below ``1 - level/100``."""
        p = self.p if math.isnan(self.p_adjusted) else self.p_adjusted
        return math.isfinite(p) and p < self.alpha


def _empty(design: str, level: float, seeds: int = 0, baseline_seeds: int = 0) -> Gain:
    nan = math.nan
    return Gain(nan, nan, nan, nan, nan, design, seeds, baseline_seeds, 0, 0, nan, nan, level)


def _logs(values: Sequence[float]) -> np.ndarray | None:
    v = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        return None
    return np.log(v)


def paired_t(d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean, standard error, degrees of freedom) of the paired t-test of ``mean(d) = 0`` along
    the last axis of the per-seed log gains ``d`` (any leading axes: many grids at once)."""
    d = np.asarray(d, dtype=float)
    n = d.shape[-1]
    se = np.std(d, axis=-1, ddof=1) / np.sqrt(n)
    return d.mean(axis=-1), se, np.full(se.shape, n - 1.0)


def welch_t(better: np.ndarray, worse: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean, standard error, Welch–Satterthwaite degrees of freedom) of ``mean(better) -
    mean(worse)``, two independent samples along the last axis (any leading axes)."""
    a, b = np.asarray(better, dtype=float), np.asarray(worse, dtype=float)
    na, nb = a.shape[-1], b.shape[-1]
    va, vb = np.var(a, axis=-1, ddof=1), np.var(b, axis=-1, ddof=1)
    return a.mean(axis=-1) - b.mean(axis=-1), np.sqrt(va / na + vb / nb), welch_df(va, na, vb, nb)


def t_bounds(
    mean: np.ndarray, se: np.ndarray, df: np.ndarray, level: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(low, high) in the gain scale and the two-sided p of the t statistics ``mean / se`` with
    ``df`` degrees of freedom, elementwise. No spread at all (``se == 0``): the difference is
    exact, a zero-width interval, p 0 (or 1 for no difference). The one rule of every interval and
    p-value of a comparison: :func:`paired_gain`, :func:`unpaired_gain` and
    :func:`vibench.results.calibration.t_rule` all end here."""
    from scipy import stats

    mean, se, df = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (mean, se, df)))
    exact = se == 0.0
    safe = np.where(exact, 1.0, se)
    half = np.where(exact, 0.0, _t_quantile(level, df) * safe)
    p = np.where(exact, np.where(mean == 0.0, 1.0, 0.0), 2.0 * stats.t.sf(np.abs(mean / safe), df))
    return np.exp(mean - half), np.exp(mean + half), p


def _t_result(mean: float, se: float, df: float, level: float) -> tuple[float, float, float]:
    low, high, p = t_bounds(np.float64(mean), np.float64(se), np.float64(df), level)
    return float(low), float(high), float(p)


def paired_gain(
    method: Sequence[float], baseline: Sequence[float], *, higher_is_better: bool = False, level: float = 95.0
) -> Gain:
    """``method[i]`` and ``baseline[i]`` are the per-seed values (means over sequences) of the
    same seed *i*. Paired t on the per-seed log gains, with the exact sign-flip p beside it.

    Values must be positive (errors, or scores above 0); otherwise the result is NaN."""
    level = check_level(level)
    if len(method) != len(baseline):
        raise ValueError("paired_gain: method and baseline need one value per seed each")
    n = len(method)
    lm, lb = _logs(method), _logs(baseline)
    if n == 0 or lm is None or lb is None:
        return _empty(PAIRED, level, n, n)
    d = lm - lb if higher_is_better else lb - lm
    mean = float(d.mean())
    wins = int(np.sum(d > 0))
    sd = float(np.std(d, ddof=1)) if n > 1 else math.nan
    p_exact = sign_flip_p(d)
    if n < 2:
        return Gain(
            math.exp(mean), math.nan, math.nan, math.nan, p_exact, PAIRED, n, n, wins, n, sd, sd, level
        )
    t_mean, se, df = paired_t(d)
    low, high, p = _t_result(float(t_mean), float(se), float(df), level)
    return Gain(math.exp(mean), low, high, p, p_exact, PAIRED, n, n, wins, n, sd, sd, level)


def welch_df(var_a: Any, n_a: int, var_b: Any, n_b: int) -> Any:
    """Welch–Satterthwaite degrees of freedom of the difference of two means (elementwise over
    arrays of variances; ``n_a + n_b - 2`` where neither side varies)."""
    va, vb = np.asarray(var_a, dtype=float) / n_a, np.asarray(var_b, dtype=float) / n_b
    denom = (va * va / (n_a - 1) if n_a > 1 else 0.0) + (vb * vb / (n_b - 1) if n_b > 1 else 0.0)
    denom = np.asarray(denom, dtype=float)
    fallback = float(n_a + n_b - 2)
    ok = (va + vb > 0.0) & (denom > 0.0)
    df = np.where(ok, (va + vb) ** 2 / np.where(ok, denom, 1.0), fallback)
    return float(df) if df.ndim == 0 else df


def unpaired_gain(
    method: Sequence[float], baseline: Sequence[float], *, higher_is_better: bool = False, level: float = 95.0
) -> Gain:
    """Per-seed values of independent runs (any seeds): Welch's t on the log values, with the
    exact permutation p beside it. Each side needs two seeds for an interval."""
    level = check_level(level)
    nm, nb = len(method), len(baseline)
    lm, lb = _logs(method), _logs(baseline)
    if nm == 0 or nb == 0 or lm is None or lb is None:
        return _empty(UNPAIRED, level, nm, nb)
    mean = float(lm.mean() - lb.mean()) if higher_is_better else float(lb.mean() - lm.mean())
    better = (lm[:, None] > lb[None, :]) if higher_is_better else (lm[:, None] < lb[None, :])
    wins = int(better.sum())
    sm = float(np.std(lm, ddof=1)) if nm > 1 else math.nan
    sb = float(np.std(lb, ddof=1)) if nb > 1 else math.nan
    p_exact = permutation_p(lm, lb)
    if nm < 2 or nb < 2:
        return Gain(
            math.exp(mean),
            math.nan,
            math.nan,
            math.nan,
            p_exact,
            UNPAIRED,
            nm,
            nb,
            wins,
            nm * nb,
            sm,
            sb,
            level,
        )
    t_mean, se, df = welch_t(lm, lb) if higher_is_better else welch_t(lb, lm)
    low, high, p = _t_result(float(t_mean), float(se), float(df), level)
    return Gain(math.exp(mean), low, high, p, p_exact, UNPAIRED, nm, nb, wins, nm * nb, sm, sb, level)


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values (family-wise error over the finite ones; NaN stays)."""
    return holm_levels(p_values)[0]


def holm_levels(p_values: Sequence[float], alpha: float = 0.05) -> tuple[list[float], list[float]]:
    """Holm's adjusted p-values, and the level Holm holds each row's own p to: ``alpha / (k -
    r)`` for the row of rank ``r`` (0: the smallest p) among the ``k`` finite ones (NaN stays)."""
    p = np.asarray(p_values, dtype=float)
    out, levels = np.full(p.shape, math.nan), np.full(p.shape, math.nan)
    idx = np.flatnonzero(np.isfinite(p))
    k = idx.size
    if k == 0:
        return out.tolist(), levels.tolist()
    order = idx[np.argsort(p[idx], kind="stable")]
    adjusted = np.minimum(1.0, np.maximum.accumulate((k - np.arange(k)) * p[order]))
    out[order] = adjusted
    levels[order] = alpha / (k - np.arange(k))
    return out.tolist(), levels.tolist()


def _power(n: int, log_gain: float, spread: float, baseline_spread: float | None, alpha: float) -> float:
    """Power of the two-sided t-test at ``n`` seeds (per method): paired when
    ``baseline_spread`` is None, else Welch with ``n`` seeds on each side."""
    from scipy import stats

    if baseline_spread is None:
        df, se = n - 1.0, spread / math.sqrt(n)
    else:
        var = spread * spread + baseline_spread * baseline_spread
        df, se = welch_df(spread * spread, n, baseline_spread**2, n), math.sqrt(var / n)
    nc = abs(log_gain) / se
    crit = float(stats.t.ppf(1.0 - alpha / 2.0, df))
    return float(stats.nct.sf(crit, df, nc) + stats.nct.cdf(-crit, df, nc))


def seeds_needed(
    log_gain: float,
    spread: float,
    *,
    baseline_spread: float | None = None,
    alpha: float = 0.05,
    power: float = 0.8,
) -> int | None:
    """The fewest seeds (per method) at which the two-sided t-test at ``alpha`` detects a true
    log gain ``log_gain`` with probability ``power``, when the per-seed log values spread by
    ``spread`` (paired: of the differences; unpaired: of the method, ``baseline_spread`` of the
    baseline). None when it cannot be said (no spread known, or no gain to detect); ``MAX_SEEDS
    + 1`` when more than :data:`MAX_SEEDS` would be needed."""
    spreads = [spread] + ([] if baseline_spread is None else [baseline_spread])
    if not all(math.isfinite(s) for s in spreads) or not math.isfinite(log_gain) or log_gain == 0:
        return None
    if all(s == 0 for s in spreads):
        return 2
    low, high = 2, 2
    while _power(high, log_gain, spread, baseline_spread, alpha) < power:
        if high > MAX_SEEDS:
            return MAX_SEEDS + 1
        low, high = high, high * 2
    while low < high:  # power rises with n: the first n that reaches it
        mid = (low + high) // 2
        if _power(mid, log_gain, spread, baseline_spread, alpha) >= power:
            high = mid
        else:
            low = mid + 1
    return high


def with_seeds_needed(result: Gain, min_gain: float | None = None, power: float = 0.8) -> Gain:
    """``result`` with :attr:`Gain.needed`: for a gain that is not significant, the seeds that
    would detect its observed gain (or ``min_gain``) at its observed spread, at the level its
    verdict uses (:attr:`Gain.verdict_alpha`: Holm's for the row, where corrected); None
    otherwise."""
    if result.significant or not math.isfinite(result.gain):
        return result
    target = math.log(min_gain) if min_gain is not None else result.log_gain
    paired = result.design == PAIRED
    needed = seeds_needed(
        target,
        result.spread,
        baseline_spread=None if paired else result.baseline_spread,
        alpha=result.verdict_alpha,
        power=power,
    )
    return replace(result, needed=needed)


def adjust(results: Mapping[Any, Gain]) -> dict[Any, Gain]:
    """The results with Holm-adjusted p-values over all of them (one family)."""
    keys = list(results)
    alpha = results[keys[0]].alpha if keys else 0.05
    adjusted, levels = holm_levels([results[k].p for k in keys], alpha)
    return {
        k: replace(results[k], p_adjusted=a, holm_alpha=lv)
        for k, a, lv in zip(keys, adjusted, levels, strict=True)
    }
