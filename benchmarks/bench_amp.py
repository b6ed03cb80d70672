"""Does bf16 mixed precision change the baselines' results beyond seed noise? Measured on synthetic data.

    python benchmarks/bench_amp.py [--bench DIR] [--out DIR] [--seeds 3] [--jobs N]
                                   [--methods posenet,imunet,flownet]

``--set amp=true`` runs the training step under bf16 autocast (CUDA, or a CPU with native bf16:
AVX512-BF16 or AMX); ``benchmarks/bench_throughput.py`` measures its speed. Speed is worth having
only if the numbers stay what they were, so this trains each baseline with the quick preset and
``amp=true`` over --seeds through ``vibench bench`` (experiment file written to --out) into --bench
-- point it at the reproduction's folder (``runs/bench/synthetic`` by default) and the float32 runs
of the same seeds are the reproduction's own, reused as they are -- then prints, per method and
quantity (apr: e_med,p and e_med,q; rpr: Δe_med,p and Δe_med,q, medians over each test sequence):

- the float32 and bf16 errors, mean over seeds of the mean over test sequences, ± the sample std
  over seeds (the seed noise the comparison is held to);
- the ratio float32 / bf16 over seeds (a bf16 run and a float32 run of one seed start from the
  same initialisation, so they pair): the geometric mean of the per-seed ratios of the means over
  test sequences with its 95 % paired t-interval (``vibench.results.stats.paired_gain``; > 1:
  bf16 is better) and the seeds where bf16 is better; "within seed noise" when the interval
  includes 1;
- the validation error of the selected epoch, both ways;
- the training samples/s the runs recorded (``metrics.csv``; the machine's load at the time is in
  the runs' logs, so the ratio of a shared machine is rough -- bench_throughput.py measures it
  side by side).

Note: runs trained by this commit use the fused Adam of :func:`vibench.api.adam`; float32 runs
reused from an older reproduction used torch's per-parameter Adam, so their ratio covers both
changes (fused Adam alone differs by float32 rounding per step).

Finished runs are reused, so the script can be stopped and restarted.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
from pathlib import Path

from bench_runs import run_experiment

#: (metric, quantity, label) per task: the error each task's table leads with
QUANTITIES = {
    "apr": (("med", "position", "e_med,p [m]"), ("med", "orientation", "e_med,q [deg]")),
    "rpr": (("rel", "position", "Δe_med,p [m]"), ("rel", "orientation", "Δe_med,q [deg]")),
}
TASKS = {"posenet": "apr", "imunet": "rpr", "flownet": "rpr"}
VAL_KEY = {"apr": "val_p_median", "rpr": "val_dp_median"}


def experiment(name: str, seeds: int, methods: list[str], amp: bool) -> str:
    lines = [
        f"name: {name}",
        "preset: quick",
        f"seeds: {seeds}",
        "datasets:",
        "  synthetic: [default]",
        "methods:",
    ]
    for m in methods:
        extra = ", set: {amp: true}" if amp else ""
        lines.append(f"  {m}: {{tasks: [{TASKS[m]}]{extra}}}")
    return "\n".join(lines) + "\n"


def test_errors(run_dir: Path, metric: str, quantity: str) -> dict[str, float]:
    records = json.loads((run_dir / "results.json").read_text())["records"]
    return {
        r["sequence"]: float(r["median"])
        for r in records
        if r["metric"] == metric and r["quantity"] == quantity and not r.get("corruption")
    }


def run_figures(run_dir: Path, task: str) -> tuple[float, float]:
    """(validation error of the selected epoch, mean training samples/s over the epochs)."""
    rows = list(csv.DictReader(open(run_dir / "metrics.csv")))
    val = [float(r[VAL_KEY[task]]) for r in rows if r.get("best") == "True"][-1]
    rates = [float(r["samples_per_s"]) for r in rows if r.get("samples_per_s") not in ("", "nan")]
    return val, statistics.mean(rates) if rates else float("nan")


def spread(values: list[float], digits: int) -> str:
    mean = statistics.mean(values)
    if len(values) < 2:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {statistics.stdev(values):.{digits}f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--bench",
        type=Path,
        default=Path("runs/bench/synthetic"),
        help="bench folder of the float32 runs and the bf16 ones (the reproduction's)",
    )
    ap.add_argument("--out", type=Path, default=Path("runs/bench-amp"), help="folder of the experiment files")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--methods", default="posenet,imunet,flownet")
    args = ap.parse_args()
    import torch

    from vibench.engine.step import check_amp
    from vibench.results.stats import paired_gain

    check_amp(True, torch.device("cpu"))  # refuses a CPU without native bf16, before any run
    methods = [m for m in args.methods.split(",") if m]
    unknown = [m for m in methods if m not in TASKS]
    if unknown:
        sys.exit(f"error: --methods: {unknown[0]} (known: {', '.join(TASKS)})")
    args.out.mkdir(parents=True, exist_ok=True)
    runs = {}
    for amp in (False, True):
        path = args.out / ("bf16.yaml" if amp else "fp32.yaml")
        path.write_text(experiment("amp" if amp else "fp32", args.seeds, methods, amp))
        runs[amp] = {(r.method, r.seed): r.path for r in run_experiment(path, args.bench, args.jobs)}
    print(
        f"\n### bf16 autocast (`--set amp=true`) against float32, quick preset, seeds "
        f"0-{args.seeds - 1}, test split\n"
    )
    print(
        "| method | quantity | float32 | bf16 | float32 / bf16 (paired) [95% CI] | bf16 better "
        "| verdict | val float32 / bf16 | train samples/s float32 / bf16 |"
    )
    print("|---|---|---:|---:|---:|---:|---|---:|---:|")
    for m in methods:
        task = TASKS[m]
        seeds = range(args.seeds)
        figs = {amp: [run_figures(runs[amp][(m, s)], task) for s in seeds] for amp in runs}
        for metric, quantity, label in QUANTITIES[task]:
            errs = {amp: [test_errors(runs[amp][(m, s)], metric, quantity) for s in seeds] for amp in runs}
            sequences = sorted(errs[False][0])
            per_seed = {amp: [statistics.mean(e[q] for q in sequences) for e in errs[amp]] for amp in errs}
            g = paired_gain(per_seed[True], per_seed[False])
            verdict = (
                "within seed noise"
                if g.low <= 1.0 <= g.high
                else ("bf16 better" if g.gain > 1 else "bf16 WORSE")
            )
            digits = 4 if quantity == "position" else 3
            val = (
                f"{statistics.mean(f[0] for f in figs[False]):.4f} / "
                f"{statistics.mean(f[0] for f in figs[True]):.4f}"
            )
            rate = (
                f"{statistics.mean(f[1] for f in figs[False]):.0f} / "
                f"{statistics.mean(f[1] for f in figs[True]):.0f}"
            )
            print(
                f"| {m} | {label} | {spread(per_seed[False], digits)} | "
                f"{spread(per_seed[True], digits)} | {g.gain:.3f}x [{g.low:.3f}, {g.high:.3f}] | "
                f"{g.wins}/{g.trials} seeds | {verdict} | {val if quantity == 'position' else ''} | "
                f"{rate if quantity == 'position' else ''} |"
            )


if __name__ == "__main__":
    main()
