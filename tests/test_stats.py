"""vibench.stats: sample std, stratified bootstrap intervals, paired gains against a baseline."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vibench import stats
from vibench.errors import VibenchError


def test_mean_std_is_the_sample_std() -> None:
    mean, std, n = stats.mean_std([0.10, 0.13, 0.19])
    assert (round(mean, 12), n) == (0.14, 3)
    assert std == pytest.approx(math.sqrt(0.0021))  # ddof=1: sum of squares 0.0042 / 2
    assert math.isnan(stats.mean_std([1.0])[1])
    assert all(math.isnan(x) for x in stats.mean_std([])[:2])


def test_bootstrap_interval_of_one_stratum_matches_the_normal_approximation() -> None:
    values = np.random.default_rng(3).normal(10.0, 2.0, 400)
    lo, hi = stats.bootstrap_ci([values], 95)
    half = 1.96 * values.std(ddof=1) / math.sqrt(values.size)
    assert lo < values.mean() < hi
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.1)
    # a fixed seed: the same interval every time; a wider level, a wider interval
    assert stats.bootstrap_ci([values], 95) == (lo, hi)
    lo99, hi99 = stats.bootstrap_ci([values], 99)
    assert lo99 < lo and hi < hi99


def test_bootstrap_is_stratified_by_sequence() -> None:
    # runs agree within each sequence; sequences differ a lot: the average over sequences is
    # certain (0.5 * (1 + 9) = 5), which a bootstrap pooling all runs would not see
    easy, hard = [1.0, 1.0, 1.0], [9.0, 9.0, 9.0]
    assert stats.stratified_mean([easy, hard]) == 5.0
    assert stats.bootstrap_ci([easy, hard]) == (5.0, 5.0)
    lo, hi = stats.bootstrap_ci([easy + hard])
    assert hi - lo > 3.0
    assert all(math.isnan(x) for x in stats.bootstrap_ci([easy, []]))


def test_paired_gain_of_a_clear_improvement() -> None:
    # the method halves the baseline's error on every (sequence, seed) cell
    base = [[0.2, 0.3, 0.25], [1.0, 1.2, 0.8]]
    pairs = [[(b / 2, b) for b in seq] for seq in base]
    p = stats.paired_gain(pairs)
    assert p.gain == pytest.approx(2.0)
    assert (p.low, p.high) == (pytest.approx(2.0), pytest.approx(2.0))
    assert p.p_better == 1.0 and p.pairs == 6 and p.significant
    # higher is better (e.g. a success rate): the same numbers are now a loss
    worse = stats.paired_gain(pairs, higher_is_better=True)
    assert worse.gain == pytest.approx(0.5) and worse.p_better == 0.0 and worse.significant


def test_paired_gain_of_noise_is_not_significant() -> None:
    rng = np.random.default_rng(0)
    base = rng.uniform(0.5, 1.5, (2, 5))
    noise = rng.normal(0.0, 0.2, (2, 5))
    noise -= noise.mean(axis=1, keepdims=True)  # no change on average, only noise
    pairs = [list(zip(b + n, b)) for b, n in zip(base, noise)]
    p = stats.paired_gain(pairs)
    assert p.low < 1.0 < p.high and not p.significant
    assert 0.0 < p.p_better < 1.0
    method = np.mean([np.mean(b + n) for b, n in zip(base, noise)])
    assert p.gain == pytest.approx(np.mean([b.mean() for b in base]) / method)


def test_paired_gain_ties_count_half_and_no_pairs_is_nan() -> None:
    p = stats.paired_gain([[(1.0, 1.0), (0.5, 1.0)]])
    assert p.p_better == 0.75
    empty = stats.paired_gain([])
    assert empty.pairs == 0 and math.isnan(empty.gain) and not empty.significant


def test_levels_are_checked() -> None:
    with pytest.raises(VibenchError, match="--ci must be a confidence level in percent"):
        stats.bootstrap_ci([[1.0]], 0.95 * 0)
    with pytest.raises(VibenchError, match="between 0 and 100, not 100"):
        stats.paired_gain([[(1.0, 2.0)]], level=100)
