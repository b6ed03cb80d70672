"""vibench.results.stats: t-intervals, paired and Welch gains, exact permutation p-values, Holm,
seeds needed -- and the calibration test: the level holds on simulated null grids (and fails on
the percentile bootstrap vibench used before)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import stats as sps

from vibench.errors import VibenchError
from vibench.results import calibration, stats


def test_mean_std_is_the_sample_std() -> None:
    mean, std, n = stats.mean_std([0.10, 0.13, 0.19])
    assert (round(mean, 12), n) == (0.14, 3)
    assert std == pytest.approx(math.sqrt(0.0021))  # ddof=1: sum of squares 0.0042 / 2
    assert math.isnan(stats.mean_std([1.0])[1])
    assert all(math.isnan(x) for x in stats.mean_std([])[:2])


def test_t_interval_of_three_runs() -> None:
    low, high = stats.t_interval([1.0, 2.0, 3.0], 95)
    half = 4.302652729749464 / math.sqrt(3)  # t(0.975, 2) * sd 1 / sqrt(3)
    assert (low, high) == (pytest.approx(2 - half), pytest.approx(2 + half))
    assert stats.t_interval([2.0, 2.0], 95) == (2.0, 2.0)
    assert all(math.isnan(x) for x in stats.t_interval([1.0]))
    with pytest.raises(VibenchError, match="ci: a confidence level is in percent"):
        stats.t_interval([1.0, 2.0], 0.0)


def test_paired_gain_is_the_t_test_on_per_seed_log_gains() -> None:
    method = [0.50, 0.61, 0.47, 0.55, 0.52]
    base = [0.60, 0.66, 0.55, 0.58, 0.63]
    g = stats.paired_gain(method, base)
    d = np.log(base) - np.log(method)
    ref = sps.ttest_rel(np.log(base), np.log(method))
    assert g.p == pytest.approx(ref.pvalue) and g.design == "paired"
    assert g.gain == pytest.approx(math.exp(d.mean()))
    ci = ref.confidence_interval(0.95)
    assert (g.low, g.high) == (pytest.approx(math.exp(ci.low)), pytest.approx(math.exp(ci.high)))
    assert g.wins == 5 and g.trials == 5 and g.p_exact == pytest.approx(2 / 32)
    assert g.significant
    # higher is better (e.g. a success rate): the same numbers are a loss
    worse = stats.paired_gain(method, base, higher_is_better=True)
    assert worse.gain == pytest.approx(1 / g.gain) and worse.wins == 0
    # no spread at all: the difference is exact
    exact = stats.paired_gain([0.5, 0.25], [1.0, 0.5])
    assert (exact.gain, exact.low, exact.high, exact.p) == (2.0, 2.0, 2.0, 0.0)
    assert math.isnan(stats.paired_gain([], []).gain)
    assert math.isnan(stats.paired_gain([0.0, 1.0], [1.0, 1.0]).gain)  # a log needs positives


def test_unpaired_gain_is_welchs_test_on_log_values() -> None:
    method, base = [0.5, 0.7, 0.55], [0.62, 0.9, 0.71, 0.8]
    g = stats.unpaired_gain(method, base)
    ref = sps.ttest_ind(np.log(base), np.log(method), equal_var=False)
    assert g.p == pytest.approx(ref.pvalue) and g.design == "welch"
    ci = ref.confidence_interval(0.95)
    assert (g.low, g.high) == (pytest.approx(math.exp(ci.low)), pytest.approx(math.exp(ci.high)))
    assert (g.seeds, g.baseline_seeds, g.trials) == (3, 4, 12)
    assert g.wins == sum(m < b for m in method for b in base)
    assert math.isnan(stats.unpaired_gain([0.5], [0.6]).low)  # one run each: no interval


def test_exact_permutation_p_values() -> None:
    # all 2^n flips: the smallest two-sided p is 2 / 2^n
    assert stats.sign_flip_p([0.1, 0.2, 0.3]) == 0.25
    assert stats.sign_flip_p([0.1, 0.2, 0.3, 0.1, 0.2]) == 0.0625
    d = np.array([0.3, -0.1, 0.2, 0.05])
    brute = np.mean([abs(np.dot(s, d)) >= abs(d.sum()) - 1e-12 for s in itertools.product((1, -1), repeat=4)])
    assert stats.sign_flip_p(d) == brute
    # 3 against 3 fully separated: 2 of the 20 relabellings are as extreme
    assert stats.permutation_p([1, 2, 3], [4, 5, 6]) == pytest.approx(0.1)
    assert stats.permutation_p([1, 2, 3], [1, 2, 3]) == 1.0


def test_holm_step_down() -> None:
    adjusted = stats.holm([0.01, 0.04, 0.03, math.nan])
    assert adjusted[:3] == pytest.approx([0.03, 0.06, 0.06]) and math.isnan(adjusted[3])
    assert stats.holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    assert stats.holm([]) == []


def test_seeds_needed_matches_the_power_of_the_t_test() -> None:
    # Cohen's d = 1 in a paired design: 10 seeds give 80 % power at 5 % (standard tables)
    assert stats.seeds_needed(0.1, 0.1) == 10
    # the answer is the first n that reaches the power
    n = stats.seeds_needed(0.05, 0.08)
    assert stats._power(n, 0.05, 0.08, None, 0.05) >= 0.8 > stats._power(n - 1, 0.05, 0.08, None, 0.05)
    # and it holds in simulation: a paired t-test at that n detects the gain ~80 % of the time
    rng = np.random.default_rng(0)
    d = rng.normal(0.05, 0.08, (4000, n))
    p = sps.ttest_1samp(d, 0.0, axis=1).pvalue
    assert np.mean(p < 0.05) == pytest.approx(0.8, abs=0.03)
    # Welch: two spreads, more seeds than paired at the same total variance
    assert stats.seeds_needed(0.1, 0.1, baseline_spread=0.1) > stats.seeds_needed(0.1, 0.1)
    assert stats.seeds_needed(0.0, 0.1) is None and stats.seeds_needed(0.1, math.nan) is None
    assert stats.seeds_needed(1e-6, 1.0) == stats.MAX_SEEDS + 1


SEEDS, SEQUENCES, RHOS = (3, 5, 10), (1, 2, 5), (0.0, 0.5, 0.9)
CELLS = list(itertools.product(SEEDS, SEQUENCES, RHOS, calibration.NOISES))


@pytest.mark.parametrize("paired", [True, False], ids=["paired-t", "welch"])
def test_calibration_false_positives_and_coverage_in_every_cell(paired: bool) -> None:
    """The issue's grid, 2000 null grids per cell: at most 6.5 % called significant at 95 %, and
    a true 10 % gain inside the interval in at least 93 % of grids."""
    worst_fp, worst_cover = 0.0, 1.0
    for i, (n, k, rho, noise) in enumerate(CELLS):
        null = calibration.simulate(2000, k, n, rho, noise, seed=i)
        fp = calibration.false_positive_rate(*calibration.t_rule(null, paired=paired))
        real = calibration.simulate(2000, k, n, rho, noise, gain=1.1, seed=1000 + i)
        cover = calibration.coverage(*calibration.t_rule(real, paired=paired), 1.1)
        assert fp <= 0.065, (n, k, rho, noise, fp)
        assert cover >= 0.93, (n, k, rho, noise, cover)
        worst_fp, worst_cover = max(worst_fp, fp), min(worst_cover, cover)
    assert worst_fp > 0.03 and worst_cover < 0.97  # the rates are measured, not degenerate


@pytest.mark.parametrize("paired", [True, False], ids=["paired-t", "welch"])
def test_the_calibrated_rule_is_the_one_a_table_runs(paired: bool) -> None:
    """calibration.t_rule gives, grid for grid, the interval ``vibench table --baseline`` prints
    (records -> pivot -> comparison.compare): the calibration above judges the shipped rule, so
    a halved standard error or normal quantiles in stats.py fail it, not a copy of the rule."""
    from vibench.results import comparison
    from vibench.results.table import pivot

    g = calibration.simulate(12, 3, 4, 0.5, "lognormal", gain=1.05, seed=3)
    low, high = calibration.t_rule(g, paired=paired)
    for i in range(g.method.shape[0]):
        recs = []
        for j in range(g.method.shape[1]):
            for s in range(g.method.shape[2]):
                for name, grid in (("base", g.baseline), ("m", g.method)):
                    rec = {"method": name, "sequence": f"S{j}", "metric": "ate", "quantity": "translation"}
                    rec |= {"unit": "m", "primary_stat": "rmse", "rmse": float(grid[i, j, s]), "seed": s}
                    if paired and name == "m":  # started from the baseline's run of its seed
                        rec["config_values"] = {"init_visual": f"/runs/synthetic/default/apr/base/seed-{s}"}
                    recs.append(rec)
        result = comparison.compare(pivot(recs), "base").results[("m", "translation")]
        assert result.design == ("paired" if paired else "welch")
        assert (result.low, result.high) == (pytest.approx(low[i]), pytest.approx(high[i]))


def test_the_calibration_check_fails_on_the_old_percentile_bootstrap() -> None:
    """The check can fail: vibench's former rule calls ~25 % of null grids significant at
    3 seeds x 2 sequences."""
    null = calibration.simulate(400, 2, 3, 0.5, "normal", seed=7)
    fp = calibration.false_positive_rate(*calibration.bootstrap_rule(null, n_boot=500))
    assert fp > 0.15


def test_the_interval_of_a_cells_mean_covers_at_three_runs() -> None:
    # exact under normal noise; a heavy right tail (lognormal, sigma 0.5) costs it ~2.5 points at
    # 3 runs, where the old percentile bootstrap covered ~3 in 4
    assert calibration.mean_interval_coverage(4000, 3, "normal") >= 0.94
    assert calibration.mean_interval_coverage(4000, 3, "lognormal") >= 0.91
    old = calibration.mean_interval_coverage(2000, 3, "normal", rule="bootstrap")
    assert old < 0.85
