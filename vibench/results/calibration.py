"""Does "significant" keep its promise? Simulated grids of runs, and the rules judged on them.

A *grid* is what a bench folder holds for one method and one baseline: a value per (sequence,
seed) for each. :func:`simulate` draws many grids at once (vectorised): sequence *j* has its own
level ``mu_j`` (an easy and a hard trajectory differ by 4x), and each run's values over the
sequences share a seed effect with correlation ``rho`` (one training run produces all of them),

    value[j, s] = mu_j * noise(sqrt(rho) * u[s] + sqrt(1 - rho) * w[j, s]),   u, w ~ N(0, 1),

with ``noise`` either ``normal`` (``1 + 0.1 z``: 10 % noise) or ``lognormal`` (``exp(0.5 z)``: a
heavy right tail). The method's values are an independent draw of the same kind divided by the
true gain (1: the null, where any "significant" call is a false positive).

The rules, each on arrays of grids:

* :func:`t_rule` -- the functions of :mod:`vibench.results.stats` that a table's comparison
  runs: per-seed means over sequences, log gains, a paired t or Welch t-interval;
* :func:`bootstrap_rule` -- the percentile bootstrap vibench used before (seeds resampled
  independently within each sequence, ``n_boot`` resamples), kept so that the calibration test
  is seen to fail on it.

:func:`false_positive_rate` and :func:`coverage` turn a rule's intervals into the two numbers a
reader needs. ``benchmarks/bench_stats.py`` prints them over seeds {3, 5, 10} x sequences
{1, 2, 5} x rho {0, 0.5, 0.9} x both noises.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NOISES = ("normal", "lognormal")
NOISE_SCALE = {"normal": 0.1, "lognormal": 0.5}


@dataclass(frozen=True)
class Grids:
    """``method`` and ``baseline`` values, each of shape (grids, sequences, seeds)."""

    method: np.ndarray
    baseline: np.ndarray
    gain: float


def _draw(
    rng: np.random.Generator, grids: int, sequences: int, seeds: int, rho: float, noise: str
) -> np.ndarray:
    mu = 2.0 ** np.linspace(-1.0, 1.0, sequences) if sequences > 1 else np.ones(1)
    u = rng.standard_normal((grids, 1, seeds))
    w = rng.standard_normal((grids, sequences, seeds))
    z = np.sqrt(rho) * u + np.sqrt(1.0 - rho) * w
    scale = NOISE_SCALE[noise]
    if noise == "normal":
        factor = 1.0 + scale * z
    elif noise == "lognormal":
        factor = np.exp(scale * z)
    else:
        raise ValueError(f"noise must be one of {NOISES}, not {noise!r}")
    return mu[None, :, None] * factor


def simulate(
    grids: int,
    sequences: int,
    seeds: int,
    rho: float,
    noise: str = "normal",
    *,
    gain: float = 1.0,
    seed: int = 0,
) -> Grids:
    """``grids`` grids of one method and one baseline (see the module text); errors, lower is
    better, so the method's values are the baseline's kind divided by ``gain``."""
    rng = np.random.default_rng(seed)
    baseline = _draw(rng, grids, sequences, seeds, rho, noise)
    method = _draw(rng, grids, sequences, seeds, rho, noise) / gain
    return Grids(method, baseline, gain)


def t_rule(g: Grids, level: float = 95.0, paired: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) gain intervals of every grid by the functions a table's comparison runs
    (:func:`vibench.results.stats.paired_t` / :func:`~vibench.results.stats.welch_t`, then
    :func:`~vibench.results.stats.t_bounds`), on each seed's mean over the sequences, as
    :func:`vibench.results.comparison.per_seed` reduces a table's cells: the calibration is of
    the shipped rule, not of a copy of it."""
    from vibench.results import stats

    lm = np.log(g.method.mean(axis=1))  # (grids, seeds): per-seed means over sequences
    lb = np.log(g.baseline.mean(axis=1))
    t = stats.paired_t(lb - lm) if paired else stats.welch_t(lb, lm)
    low, high, _ = stats.t_bounds(*t, level)
    return low, high


def bootstrap_rule(
    g: Grids, level: float = 95.0, n_boot: int = 1000, seed: int = 0, chunk: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) by the old percentile bootstrap: the ratio of the mean over sequences of the
    baseline's and the method's means over seeds, seeds resampled (pairs kept together)
    independently within each sequence."""
    rng = np.random.default_rng(seed)
    n_grids, k, n = g.method.shape
    tail = (100.0 - level) / 2.0
    lows, highs = [], []
    for start in range(0, n_grids, chunk):
        m, b = g.method[start : start + chunk], g.baseline[start : start + chunk]
        idx = rng.integers(0, n, size=(m.shape[0], n_boot, k, n))
        gi = np.arange(m.shape[0])[:, None, None, None]
        ki = np.arange(k)[None, None, :, None]
        m_boot = m[gi, ki, idx].mean(axis=3).mean(axis=2)
        b_boot = b[gi, ki, idx].mean(axis=3).mean(axis=2)
        ratio = b_boot / m_boot
        lo, hi = np.percentile(ratio, [tail, 100.0 - tail], axis=1)
        lows.append(lo)
        highs.append(hi)
    return np.concatenate(lows), np.concatenate(highs)


def false_positive_rate(low: np.ndarray, high: np.ndarray) -> float:
    """Share of null grids whose interval excludes 1 (called significant)."""
    return float(np.mean((low > 1.0) | (high < 1.0)))


def coverage(low: np.ndarray, high: np.ndarray, gain: float) -> float:
    """Share of grids whose interval holds the true gain."""
    return float(np.mean((low <= gain) & (gain <= high)))


def mean_interval_coverage(
    grids: int,
    seeds: int,
    noise: str,
    level: float = 95.0,
    seed: int = 0,
    rule: str = "t",
    n_boot: int = 1000,
) -> float:
    """Coverage of the interval of a cell's mean over ``seeds`` runs of one sequence (the
    ``--ci`` of a table's cells): the share of cells whose interval holds the true mean. ``rule``:
    ``t`` (Student's t, n - 1 degrees of freedom, as tables compute it) or ``bootstrap`` (the
    percentile bootstrap they used before)."""
    from vibench.results import stats

    values = _draw(np.random.default_rng(seed), grids, 1, seeds, 0.0, noise)[:, 0, :]
    truth = 1.0 if noise == "normal" else float(np.exp(NOISE_SCALE[noise] ** 2 / 2.0))
    if rule == "bootstrap":
        idx = np.random.default_rng(seed + 1).integers(0, seeds, size=(grids, n_boot, seeds))
        means = values[np.arange(grids)[:, None, None], idx].mean(axis=2)
        tail = (100.0 - level) / 2.0
        low, high = np.percentile(means, [tail, 100.0 - tail], axis=1)
        return coverage(low, high, truth)
    mean = values.mean(axis=1)
    half = stats.t_half_width(values, level)
    return coverage(mean - half, mean + half, truth)
