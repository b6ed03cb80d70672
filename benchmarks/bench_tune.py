"""Does tuning apr-rpr-pgo's loss weights on validation help on test? Measured on synthetic data.

    python benchmarks/bench_tune.py [--out DIR] [--trials 20] [--epochs 3] [--seeds 0,1,2]
                                    [--timeout 2h] [--jobs N] [--scratch] [--set key=value ...]

1. Tunes ``gamma``, ``alpha`` and ``beta`` (the weights of the absolute, relative-from-absolute
   and relative losses; log scale in [0.1, 10], as the paper tunes them with Optuna) of
   ``apr-rpr-pgo`` with ``vibench tune`` (TPE, median pruning, validation error of the best epoch,
   the test split never opened), within --trials/--timeout, every trial --epochs epochs.
2. Trains with the default weights (1, 1, 1: the reference) and with the best weights, each over
   --seeds, with the same budget, and scores the test split.
3. Prints validation and test e_med,p (median position error, metres; test: the mean of the two
   test sequences) per weighting: mean over seeds with a 95 % t-interval, and the tuning cost.

As the reproduction, apr-rpr-pgo starts from trained baselines (PoseNet, IMUNet with the quick
preset under DIR/baselines, trained first when missing); --scratch starts from random weights
(``freeze_visual=false``), which is cheaper but not the set-up the quick preset is made for.
Finished runs under --out are reused, so the script can be stopped and restarted.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from pathlib import Path

METHOD = "apr-rpr-pgo"
WEIGHTS = ("gamma", "alpha", "beta")
SPACE = "".join(f"{w}: {{low: 0.1, high: 10.0, log: true}}\n" for w in WEIGHTS)


def interval(values: list[float]) -> tuple[float, float]:
    """Mean and the half-width of its 95 % t-interval (nan half-width for one value)."""
    from scipy import stats

    mean = statistics.mean(values)
    if len(values) < 2:
        return mean, math.nan
    half = stats.t.ppf(0.975, len(values) - 1) * statistics.stdev(values) / math.sqrt(len(values))
    return mean, half


def fmt(values: list[float]) -> str:
    mean, half = interval(values)
    return f"{mean:.4f}" if math.isnan(half) else f"{mean:.4f} ± {half:.4f}"


def init_sets(out: Path, scratch: bool) -> list[str]:
    if scratch:
        return ["freeze_visual=false"]
    from vibench.engine.quickstart import baseline_init_sets, run_quickstart

    base = out / "baselines"
    run_quickstart(base, methods=["posenet", "imunet"], quiet=True,
                   log=lambda line: print(line, file=sys.stderr))
    return baseline_init_sets(base)(METHOD, "apr")


def final_run(out: Path, label: str, seed: int, sets: list[str]) -> tuple[float, float]:
    """(validation, test) e_med,p of one training run (reused when finished)."""
    import json

    from vibench.engine.session import RunRequest
    from vibench.engine.train import train

    run_dir = out / "final" / label / "synthetic" / "default" / "apr" / METHOD / f"seed-{seed}"
    req = RunRequest(method=METHOD, dataset="synthetic", seed=seed, out=out / "final" / label,
                     sets=sets, quiet=True, resume=(run_dir / "checkpoints" / "last.pt").exists())
    if (run_dir / "results.json").exists():
        records = json.loads((run_dir / "results.json").read_text())["records"]
        from vibench.engine.rundir import RunDir

        rows = RunDir(run_dir).read_metrics()
        val = min(float(r["val_p_median"]) for r in rows if r.get("best") == "True")
    else:
        result = train(req)
        records, val = result.records, float(result.best_error)
    test = [r["median"] for r in records if r["metric"] == "med" and r["quantity"] == "position"]
    return val, statistics.mean(test)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/bench-tune"))
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--epochs", type=int, default=3, help="epochs of every trial and final run")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--timeout", default=None, help="tuning budget, e.g. 2h (vibench tune --timeout)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--scratch", action="store_true", help="no trained baselines (cheaper)")
    ap.add_argument("--set", dest="sets", action="append", default=[],
                    help="fixed key=value for every run, e.g. samples_per_epoch=160")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    args.out.mkdir(parents=True, exist_ok=True)

    from vibench.engine.session import RunRequest
    from vibench.tune.study import TuneRequest, parse_duration, tune

    fixed = [*init_sets(args.out, args.scratch), f"epochs={args.epochs}", *args.sets]
    space = args.out / "space.yaml"
    space.write_text(SPACE)
    result = tune(TuneRequest(run=RunRequest(method=METHOD, dataset="synthetic", sets=fixed),
                              trials=args.trials, space_file=str(space), out=str(args.out / "tune"),
                              study="loss-weights", jobs=args.jobs,
                              timeout=parse_duration(args.timeout)))
    if result.best is None:
        sys.exit("no trial completed")
    best = {w: float(result.best.params[w]) for w in WEIGHTS}
    import optuna

    trials = optuna.load_study(study_name="loss-weights",
                               storage=result.plan.storage_url).get_trials(deepcopy=False)
    states = {s: sum(t.state.name.lower() == s for t in trials) for s in ("complete", "pruned", "fail")}
    timed = [t for t in trials if t.datetime_start and t.datetime_complete]
    trial_s = sum((t.datetime_complete - t.datetime_start).total_seconds() for t in timed)

    rows = []
    for label, weights in (("default", dict.fromkeys(WEIGHTS, 1.0)), ("tuned", best)):
        sets = [*fixed, *(f"{k}={v!r}" for k, v in weights.items())]
        vals, tests = zip(*(final_run(args.out, label, seed, sets) for seed in seeds))
        rows.append((label, weights, list(vals), list(tests)))

    print(f"\napr-rpr-pgo loss weights on synthetic: {len(trials)} trials "
          f"({states['complete']} complete, {states['pruned']} pruned, {states['fail']} failed), "
          f"{trial_s:.0f} s of trials, {args.epochs} epoch(s) each; seeds {args.seeds}; "
          f"{'from scratch' if args.scratch else 'from trained baselines'}; --set {' '.join(args.sets) or '-'}")
    print("\n| weights | gamma | alpha | beta | validation e_med,p [m] | test e_med,p [m] |")
    print("|---|---|---|---|---|---|")
    for label, w, vals, tests in rows:
        ref = " (reference)" if label == "default" else ""
        print(f"| {label}{ref} | {w['gamma']:.3g} | {w['alpha']:.3g} | {w['beta']:.3g} | "
              f"{fmt(vals)} | {fmt(tests)} |")
    (_, _, v0, t0s), (_, _, v1, t1s) = rows
    print(f"\ntuned / default: validation {statistics.mean(v1) / statistics.mean(v0):.3f}x, "
          f"test {statistics.mean(t1s) / statistics.mean(t0s):.3f}x (mean over seeds; lower is "
          "better; 95 % t-intervals over seeds above)")


if __name__ == "__main__":
    main()
