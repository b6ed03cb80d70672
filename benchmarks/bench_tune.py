"""Does tuning apr-rpr-pgo's loss weights on validation help on test? Measured on synthetic data.

    python benchmarks/bench_tune.py [--bench DIR] [--out DIR] [--trials 20] [--seeds 3]
                                    [--timeout 2h] [--jobs N] [--set key=value ...]

1. ``vibench bench`` of the reference: PoseNet, IMUNet and ``apr-rpr-pgo`` with its default loss
   weights (1, 1, 1) over --seeds, quick preset, into --bench (point it at the reproduction's
   folder, ``runs/bench/synthetic`` by default, and every one of these runs is reused).
2. ``vibench tune`` of ``gamma``, ``alpha`` and ``beta`` (the weights of the absolute,
   relative-from-absolute and relative losses; log scale in [0.1, 10], as the paper tunes them
   with Optuna) of ``apr-rpr-pgo`` started from seed 0's baselines of step 1: TPE, median
   pruning, the objective the validation e_med,p of each trial's best epoch, the test split never
   opened; within --trials/--timeout, each trial the quick preset's budget.
3. ``vibench bench`` of ``apr-rpr-pgo`` with the best weights over the same seeds (same
   baselines, same budget) into --bench.
4. Prints validation and test e_med,p (median position error, metres; test: the mean of the two
   test sequences) for both weightings -- mean over seeds with a 95 % t-interval -- and the
   paired ratio tuned / default per seed, with its interval.

Finished runs and the study are reused, so the script can be stopped and restarted.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from pathlib import Path

from bench_runs import run_experiment

METHOD = "apr-rpr-pgo"
WEIGHTS = ("gamma", "alpha", "beta")
SPACE = "".join(f"{w}: {{low: 0.1, high: 10.0, log: true}}\n" for w in WEIGHTS)


def experiment(name: str, seeds: int, sets: dict[str, object]) -> str:
    """The bench experiment of one weighting: the two baselines and apr-rpr-pgo from them."""
    extra = "".join(f", {k}: {v!r}" for k, v in sets.items())
    return (
        f"name: {name}\npreset: quick\nseeds: {seeds}\ndatasets:\n  synthetic: [default]\n"
        f"methods:\n  posenet: {{tasks: [apr]}}\n  imunet: {{tasks: [rpr]}}\n"
        f"  {METHOD}: {{tasks: [apr], set: {{{extra.lstrip(', ')}}}}}\n"
    )


def bench(path: Path, out: Path, jobs: int) -> list:
    """Runs the experiment file (reusing finished runs); its apr-rpr-pgo runs, by seed."""
    runs = run_experiment(path, out, jobs)
    return sorted((r for r in runs if r.method == METHOD), key=lambda r: r.seed)


def scores(run_dir: Path) -> tuple[float, float]:
    """(validation e_med,p of the selected epoch, test e_med,p averaged over the test sequences)."""
    from vibench.engine.runs.folder import RunDir

    rows = RunDir(run_dir).read_metrics()
    val = min(float(r["val_p_median"]) for r in rows if r.get("best") == "True")
    records = json.loads((run_dir / "results.json").read_text())["records"]
    test = [r["median"] for r in records if r["metric"] == "med" and r["quantity"] == "position"]
    return val, statistics.mean(test)


def interval(values: list[float]) -> tuple[float, float]:
    """Mean and the half-width of its 95 % t-interval (nan half-width for one value)."""
    from scipy import stats

    mean = statistics.mean(values)
    if len(values) < 2:
        return mean, math.nan
    half = stats.t.ppf(0.975, len(values) - 1) * statistics.stdev(values) / math.sqrt(len(values))
    return mean, half


def fmt(values: list[float], digits: int = 4) -> str:
    mean, half = interval(values)
    return f"{mean:.{digits}f}" if math.isnan(half) else f"{mean:.{digits}f} ± {half:.{digits}f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--bench",
        type=Path,
        default=Path("runs/bench/synthetic"),
        help="bench folder of the baselines and final runs (the reproduction's)",
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=Path("runs/bench-tune"),
        help="folder of the experiment files and the study",
    )
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--timeout", default=None, help="tuning budget, e.g. 2h (vibench tune --timeout)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        help="fixed key=value for every trial, e.g. samples_per_epoch=160",
    )
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    default_file = args.out / "default.yaml"
    default_file.write_text(experiment("tune-default", args.seeds, {}))
    default_runs = bench(default_file, args.bench, args.jobs)

    from vibench.engine.session import RunRequest
    from vibench.tune.study import TuneRequest, parse_duration, tune

    start = default_runs[0].options
    fixed = [f"init_visual={start['init_visual']}", f"init_imu={start['init_imu']}", *args.sets]
    space = args.out / "space.yaml"
    space.write_text(SPACE)
    result = tune(
        TuneRequest(
            run=RunRequest(method=METHOD, dataset="synthetic", sets=fixed),
            trials=args.trials,
            space_file=str(space),
            out=str(args.out / "tune"),
            study="loss-weights",
            jobs=args.jobs,
            timeout=parse_duration(args.timeout),
        )
    )
    if result.best is None:
        sys.exit("no trial completed")
    best = {w: round(float(result.best.params[w]), 4) for w in WEIGHTS}
    import optuna

    trials = optuna.load_study(study_name="loss-weights", storage=result.plan.storage_url).get_trials(
        deepcopy=False
    )
    states = {s: sum(t.state.name.lower() == s for t in trials) for s in ("complete", "pruned", "fail")}
    timed = [t for t in trials if t.datetime_start and t.datetime_complete]
    trial_s = sum((t.datetime_complete - t.datetime_start).total_seconds() for t in timed)

    tuned_file = args.out / "tuned.yaml"
    tuned_file.write_text(experiment("tune-best", args.seeds, best))
    tuned_runs = bench(tuned_file, args.bench, args.jobs)

    rows = []
    for label, weights, runs in (
        ("default", dict.fromkeys(WEIGHTS, 1.0), default_runs),
        ("tuned", best, tuned_runs),
    ):
        vals, tests = zip(*(scores(r.path) for r in runs), strict=False)
        rows.append((label, weights, list(vals), list(tests)))

    print(
        f"\napr-rpr-pgo loss weights on synthetic: {len(trials)} trials "
        f"({states['complete']} complete, {states['pruned']} pruned, {states['fail']} failed), "
        f"{trial_s:.0f} s of trials on seed 0's baselines; final runs over {args.seeds} seeds "
        f"(vibench bench, quick preset); --set {' '.join(args.sets) or '-'}"
    )
    print("\n| weights | gamma | alpha | beta | validation e_med,p [m] | test e_med,p [m] |")
    print("|---|---|---|---|---|---|")
    for label, w, vals, tests in rows:
        ref = " (reference)" if label == "default" else ""
        print(
            f"| {label}{ref} | {w['gamma']:.3g} | {w['alpha']:.3g} | {w['beta']:.3g} | "
            f"{fmt(vals)} | {fmt(tests)} |"
        )
    (_, _, v0, t0s), (_, _, v1, t1s) = rows
    print(
        f"\ntuned / default, paired per seed (mean ± 95 % t-interval; < 1: tuning helps): "
        f"validation {fmt([b / a for a, b in zip(v0, v1, strict=False)], 3)}x, "
        f"test {fmt([b / a for a, b in zip(t0s, t1s, strict=False)], 3)}x"
    )


if __name__ == "__main__":
    main()
