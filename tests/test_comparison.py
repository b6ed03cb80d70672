"""vibench.results.comparison and ``vibench table --baseline``: inference over seeds, Holm's
correction, seeds needed, and the level held on null grids end to end."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy import stats as sps

from vibench.errors import UnknownNameError, VibenchError
from vibench.results import calibration, comparison, formats, stats
from vibench.results.records import collect_records
from vibench.results.table import pivot


def record(
    method: str, sequence: str, value: float, seed: int | None = None, quantity: str = "translation"
) -> dict[str, Any]:
    return {
        "method": method,
        "sequence": sequence,
        "metric": "ate",
        "quantity": quantity,
        "unit": "m",
        "primary_stat": "rmse",
        "rmse": value,
        "align": "se3",
        "sync": "nearest",
        "max_diff": 0.01,
        "seed": seed,
    }


def seeded(method: str, values: dict[str, tuple[float, ...]]) -> list[dict[str, Any]]:
    return [record(method, seq, v, seed=i) for seq, vals in values.items() for i, v in enumerate(vals)]


BASE = {"S1": (1.0, 1.2, 0.8), "S2": (2.0, 2.0, 2.2)}


def per_seed_logs(values: dict[str, tuple[float, ...]]) -> np.ndarray:
    return np.log(np.mean([values[s] for s in sorted(values)], axis=0))


def test_independent_runs_are_compared_by_welch_on_per_seed_means() -> None:
    same = {"S1": (1.1, 1.0, 0.9), "S2": (2.1, 1.9, 2.2)}
    recs = (
        seeded("base", BASE)
        + seeded("half", {k: tuple(v / 2 for v in vals) for k, vals in BASE.items()})
        + seeded("same", same)
    )
    comp = comparison.compare(pivot(recs, average=True), "base")
    half, other = comp.results[("half", "translation")], comp.results[("same", "translation")]
    assert half.design == "welch" and (half.seeds, half.baseline_seeds) == (3, 3)
    assert half.gain == pytest.approx(2.0) and half.significant and half.wins == 9
    # the same numbers as scipy's Welch test on the per-seed log means (the average column is
    # not a sequence: each seed's value is the mean over S1 and S2)
    lb, lm = per_seed_logs(BASE), per_seed_logs(same)
    ref = sps.ttest_ind(lb, lm, equal_var=False)
    assert other.p == pytest.approx(ref.pvalue)
    assert other.gain == pytest.approx(math.exp(lb.mean() - lm.mean()))
    assert not other.significant and other.low < 1.0 < other.high
    assert other.needed is not None and other.needed > 3  # more seeds would be needed
    assert half.needed is None  # a significant row needs none


def _run(root: Path, method: str, seed: int, values: dict[str, float], init: str | None = None) -> None:
    run = root / method / f"seed-{seed}"
    run.mkdir(parents=True)
    options = {"init_visual": f"/runs/synthetic/default/apr/{init}/seed-{seed}"} if init else {}
    config = {
        "method": method,
        "dataset": "synthetic",
        "split": "default",
        "task": "apr",
        "seed": seed,
        "engine": {"lr": 1e-4},
        "options": options,
    }
    (run / "config.json").write_text(json.dumps(config))
    recs = [record(method, seq, v, seed=seed) for seq, v in values.items()]
    (run / "results.json").write_text(json.dumps({"records": recs}))


def test_a_method_that_started_from_the_baseline_pairs_with_its_seeds(tmp_path: Path) -> None:
    base = {0: (1.0, 2.0), 1: (1.4, 2.6), 2: (0.7, 1.6), 3: (1.1, 2.1)}
    for seed, (a, b) in base.items():
        _run(tmp_path, "posenet", seed, {"S1": a, "S2": b})
        # the fusion method improves on its own start by 8-12 %: paired, the seed noise cancels
        _run(tmp_path, "fusion", seed, {"S1": a / (1.08 + 0.01 * seed), "S2": b / 1.1}, init="posenet")
        _run(tmp_path, "scratch", seed, {"S1": a / 1.1, "S2": b / (1.08 + 0.01 * (3 - seed))})
    table = pivot(collect_records([tmp_path]))
    assert table.starts["fusion"] == {"posenet"} and table.starts["scratch"] == frozenset()
    comp = comparison.compare(table, "posenet")
    fusion = comp.results[("fusion", "translation")]
    scratch = comp.results[("scratch", "translation")]
    assert fusion.design == "paired" and scratch.design == "welch"
    d = np.array([math.log((a + b) / (a / (1.08 + 0.01 * s) + b / 1.1)) for s, (a, b) in base.items()])
    ref = sps.ttest_1samp(d, 0.0)
    assert fusion.p == pytest.approx(ref.pvalue) and fusion.gain == pytest.approx(math.exp(d.mean()))
    half = 3.1824463 * d.std(ddof=1) / 2.0  # t(0.975, 3)
    assert (fusion.low, fusion.high) == (
        pytest.approx(math.exp(d.mean() - half)),
        pytest.approx(math.exp(d.mean() + half)),
    )
    assert fusion.p_exact == 0.125 and fusion.wins == 4  # 2 of the 16 sign flips are as extreme
    assert fusion.significant and not scratch.significant  # seed noise swamps the unpaired one
    text = comparison.render_comparison(comp)
    assert "| fusion | " in text and "4 paired" in text and "4 vs 4" in text
    assert "paired t-test (n - 1 degrees of freedom)" in text and "Welch's t-test" in text


def test_rows_of_a_column_are_one_family_under_holm() -> None:
    rng = np.random.default_rng(4)
    base = {s: tuple(rng.lognormal(0.0, 0.1, 5) * mu) for s, mu in (("S1", 1.0), ("S2", 2.0))}
    recs = seeded("base", base)
    for name, gain in (("a", 1.12), ("b", 1.10), ("c", 1.0), ("d", 0.97)):
        recs += seeded(
            name, {s: tuple(v / gain * rng.lognormal(0.0, 0.04) for v in vals) for s, vals in base.items()}
        )
    comp = comparison.compare(pivot(recs), "base", p_values=True)
    res = [comp.results[(m, "translation")] for m in comp.methods]
    assert [r.p_adjusted for r in res] == pytest.approx(stats.holm([r.p for r in res]))
    assert all(r.significant == (r.p_adjusted < 0.05) for r in res)
    # Holm is stricter than the rows' own tests
    assert sum(r.significant for r in res) <= sum(r.p < 0.05 for r in res)
    text = comparison.render_comparison(comp)
    assert "p (t) | p (Holm)" in text and "after Holm's correction over the 4 rows" in text
    csv = comparison.render_comparison(comp, "csv").splitlines()
    assert "translation/significant" in csv[0] and "translation/p_holm" in csv[0]
    assert "translation/seeds_needed" in csv[0]


def test_seeds_needed_answers_for_the_gain_asked() -> None:
    recs = seeded("base", BASE) + seeded("same", {"S1": (1.1, 1.0, 0.9), "S2": (2.1, 1.9, 2.2)})
    table = pivot(recs)
    observed = comparison.compare(table, "base").results[("same", "translation")]
    wanted = comparison.compare(table, "base", min_gain=1.5).results[("same", "translation")]
    r = wanted
    n = stats.seeds_needed(math.log(1.5), r.spread, baseline_spread=r.baseline_spread)
    assert wanted.needed == n and n < observed.needed  # a larger gain needs fewer seeds
    with pytest.raises(VibenchError, match="min gain must be a ratio"):
        comparison.compare(table, "base", min_gain=1.0)


def test_a_significant_gain_near_one_prints_an_interval_that_excludes_one() -> None:
    def gain(g: float, lo: float, hi: float, p: float) -> stats.Gain:
        return stats.Gain(g, lo, hi, p, 0.25, "paired", 3, 3, 3, 3, 0.01, 0.01, 95.0)

    # significant, but at 2 decimals "1.00x [1.00, 1.01]" would read as no change
    assert comparison.gain_text(gain(1.0043, 1.0012, 1.0081, 0.01), 2) == "1.004x [1.001, 1.008]"
    assert comparison.gain_text(gain(0.9961, 0.99304, 0.99951, 0.01), 2) == "0.9961x [0.9930, 0.9995]"
    assert comparison.gain_text(gain(1.2, 1.1, 1.3, 0.001), 2) == "1.20x [1.10, 1.30]"
    assert comparison.gain_text(gain(1.004, 0.998, 1.01, 0.2), 2) == "1.00x [1.00, 1.01] n.s."
    # significant by the row's own test but not after Holm: n.s., with its own interval
    adjusted = stats.Gain(1.2, 1.1, 1.3, 0.01, 0.25, "paired", 3, 3, 3, 3, 0.01, 0.01, 95.0, p_adjusted=0.06)
    assert comparison.gain_text(adjusted, 2) == "1.20x [1.10, 1.30] n.s."
    assert comparison.gain_decimals(1.0 + 1e-12, 1.1, 2) == 8  # at most 6 more
    assert comparison.gain_decimals(float("nan"), 1.1, 3) == 3


def test_missing_and_unknown_baselines() -> None:
    recs = seeded("base", BASE) + seeded("few", {"S1": (0.5,), "S2": (1.0,)})
    comp = comparison.compare(pivot(recs), "base")
    few = comp.results[("few", "translation")]
    assert few.seeds == 1 and not few.significant and math.isnan(few.low)
    row = next(r for r in comparison.render_comparison(comp).splitlines() if r.startswith("| few"))
    assert row.endswith("x n.s. | 0.25 | 3/3 | 1 vs 3 | - |")  # one seed: no spread, no answer
    with pytest.raises(UnknownNameError, match=r"no records have method 'bsae'"):
        comparison.compare(pivot(recs), "bsae")
    assert "\\toprule" in comparison.render_comparison(comp, "latex")


# --------------------------------------------------------------------------------------------
# the command line, on simulated grids


@pytest.fixture
def cli() -> Any:
    import typer

    from vibench.cli.table import table_command

    app = typer.Typer()
    app.command("table")(table_command)
    app.command("other")(lambda: None)
    return app


def _invoke(app: Any, *args: str) -> Any:
    from typer.testing import CliRunner

    return CliRunner().invoke(app, ["table", *args])


def grid_records(
    methods: int, seeds: int, sequences: int, rho: float, gain: float, seed: int
) -> list[dict[str, Any]]:
    """A baseline and ``methods`` independent methods, each a grid drawn as
    :func:`vibench.results.calibration.simulate` draws them."""
    recs = []
    g = calibration.simulate(methods, sequences, seeds, rho, gain=gain, seed=seed)
    for j in range(sequences):
        recs += [record("base", f"S{j}", float(v), seed=s) for s, v in enumerate(g.baseline[0, j])]
        for m in range(methods):
            recs += [record(f"m{m:02d}", f"S{j}", float(v), seed=s) for s, v in enumerate(g.method[m, j])]
    return recs


def _significant(out: Path) -> tuple[int, int]:
    import pandas as pd

    frame = pd.read_csv(out, index_col="method")
    return int(frame["translation/significant"].sum()), int((frame["translation/p"] < 0.05).sum())


def test_null_grids_are_rarely_called_significant_and_real_gains_are_found(cli: Any, tmp_path: Path) -> None:
    # 40 methods drawn like the baseline, 3 seeds x 2 sequences, seed effect shared (rho 0.7)
    null = tmp_path / "null.json"
    null.write_text(json.dumps(grid_records(40, 3, 2, 0.7, 1.0, seed=11)))
    result = _invoke(cli, str(null), "--baseline", "base", "-o", str(tmp_path / "null.csv"))
    assert result.exit_code == 0, result.output
    holm_hits, raw_hits = _significant(tmp_path / "null.vs-base.csv")
    assert holm_hits <= 1 and raw_hits <= 4  # at most ~1 in 10 rows, before any correction
    # a real 1.5x gain over 5 seeds is found nearly always, after Holm over the 20 rows
    real = tmp_path / "real.json"
    real.write_text(json.dumps(grid_records(20, 5, 2, 0.7, 1.5, seed=12)))
    assert _invoke(cli, str(real), "--baseline", "base", "-o", str(tmp_path / "r.csv")).exit_code == 0
    assert _significant(tmp_path / "r.vs-base.csv")[0] >= 19


def test_cli_baseline_p_values_min_gain_and_ci(cli: Any, tmp_path: Path) -> None:
    recs = seeded("base", BASE) + seeded("half", {k: tuple(v / 2 for v in vals) for k, vals in BASE.items()})
    path = tmp_path / "r.json"
    path.write_text(json.dumps(recs))
    result = _invoke(cli, str(path), "--baseline", "base", "--ci", "95", "--p-values")
    assert result.exit_code == 0, result.output
    row = next(line for line in result.stdout.splitlines() if line.startswith("| half | 2.00x"))
    assert "| 0.10 | 9/9 | 3 vs 3 |" in row  # exact permutation p: 2 of 20 relabellings
    assert "average over sequences" in result.stdout and "95% t-interval" in result.stdout
    assert "p (Holm)" in result.stdout
    bad = _invoke(cli, str(path), "--min-gain", "1.1")
    assert bad.exit_code == 1 and "--p-values and --min-gain need --baseline" in bad.stderr
    bad = _invoke(cli, str(path), "--baseline", "base", "--min-gain", "-2")
    assert bad.exit_code == 1 and "--min-gain must be a ratio" in bad.stderr
    bad = _invoke(cli, str(path), "--ci", "1000")
    assert bad.exit_code == 1 and "--ci must be a confidence level" in bad.stderr
    text = formats.describe(pivot(recs, ci=95))
    assert "t-interval" in text and "bootstrap" not in text


def test_seeds_needed_are_at_the_level_of_the_verdict_holms() -> None:
    """A row significant on its own (p < 5 %) but n.s. after Holm over its column needs more
    seeds than it has: seeds needed are computed at the level Holm holds that row to, not at
    5 %, and printed as an integer (also in the CSV)."""
    rng = np.random.default_rng(0)
    base = {s: tuple(rng.lognormal(0.0, 0.1, 5) * mu) for s, mu in (("S1", 1.0), ("S2", 2.0))}
    recs = seeded("base", base)
    for name in ("a", "b", "c", "d"):
        noisy = {s: tuple(v / 1.12 * rng.lognormal(0.0, 0.1) for v in vals) for s, vals in base.items()}
        recs += seeded(name, noisy)
    comp = comparison.compare(pivot(recs), "base")
    res = {m: comp.results[(m, "translation")] for m in comp.methods}
    k = sum(math.isfinite(r.p) for r in res.values())
    order = sorted(res, key=lambda m: res[m].p)
    torn = [m for m in res if res[m].p < 0.05 and not res[m].significant]
    assert torn, {m: (r.p, r.p_adjusted) for m, r in res.items()}  # the case of the issue
    old = []
    for m in torn:
        r = res[m]
        assert r.holm_alpha == pytest.approx(0.05 / (k - order.index(m)))
        spreads = {"baseline_spread": r.baseline_spread}
        assert r.needed == stats.seeds_needed(r.log_gain, r.spread, **spreads, alpha=r.holm_alpha)
        assert isinstance(r.needed, int)
        assert r.needed > r.seeds  # n.s. with these seeds: the answer is never "the seeds it has"
        unadjusted = stats.seeds_needed(r.log_gain, r.spread, **spreads)
        assert unadjusted is not None and unadjusted < r.needed
        old.append(unadjusted <= r.seeds)
    assert any(old)  # the old rule: "n.s." with 5 seeds, and "seeds needed 5"
    csv = comparison.render_comparison(comp, "csv").splitlines()
    col = csv[0].split(",").index("translation/seeds_needed")
    printed = [line.split(",")[col] for line in csv[1:]]
    assert all(p == "" or p.isdigit() for p in printed) and any(p.isdigit() for p in printed)
    assert "the level Holm's correction holds the row to" in comparison.render_comparison(comp)
