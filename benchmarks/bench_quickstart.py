"""The quickstart's time and its budget's choice on validation.

1. ``vibench quickstart``'s parts (the dataset's generation when absent, then each run) timed on
   this machine beside the estimate its first line gives (``vibench.quickstart.REFERENCE_SECONDS``
   scaled by how much slower the encoders' timed steps are here than
   ``REFERENCE_STEP_S``: ``probe_speed``), the steps' seconds (what ``REFERENCE_STEP_S`` records,
   with ``REFERENCE_SECONDS``, from one run of this script), and the fp32 matmul rate; target:
   the estimate within 1.5x of the measured time.
2. ``--choice``: the budget's choice, on validation only. FlowNet and PoseNet trained with the
   ``quick`` preset and with the quickstart's budget, seeds 0 and 1: the best epoch's validation
   errors (what model selection sees) and each run's wall time, beside the validation errors of
   the trivial references (constant velocity, mean pose).

    python benchmarks/bench_quickstart.py [--out DIR] [--choice]

The synthetic dataset is generated where ``vibench`` keeps it (``VIBENCH_DATA``) unless present;
``--out`` (default runs/bench-quickstart) is emptied first, so every run trains.
"""

from __future__ import annotations

import argparse
import csv
import os
import shutil
import sys
import time
from pathlib import Path

from vibench.quickstart import (
    BUDGET,
    PLAN,
    REFERENCE_SECONDS,
    REFERENCE_STEP_S,
    budget_sets,
    dataset_present,
    estimate_seconds,
    probe_gflops,
    probe_speed,
    run_quickstart,
)

VAL_KEYS = {"apr": ("val_p_median", "val_q_median_deg"), "rpr": ("val_dp_median", "val_dq_median_deg")}


def timed_quickstart(out: Path, gflops: float) -> None:
    generate = not dataset_present()
    parts = ([("data", "")] if generate else []) + list(PLAN)
    slowdown = probe_speed()
    estimates = estimate_seconds(PLAN, slowdown, with_data=generate)
    times: list[float] = []
    t0 = time.perf_counter()

    class Overall:  # the quickstart's overall bar, used here as a stopwatch per part
        def advance(self, part: int, fraction: float) -> None:
            pass

        def part_done(self, part: int) -> None:
            nonlocal t0
            times.append(time.perf_counter() - t0)
            t0 = time.perf_counter()

    run_quickstart(out, quiet=True, overall=Overall(), log=lambda s: None)
    print(f"## The quickstart on this machine (fp32 matmul {gflops:.0f} GFLOP/s)\n")
    print("| part | seconds | estimate here | reference |")
    print("|---|---:|---:|---:|")
    for (method, task), took, est in zip(parts, times, estimates, strict=True):
        name = "generate the dataset" if method == "data" else f"{method} ({task})"
        print(f"| {name} | {took:.1f} | {est:.1f} | {REFERENCE_SECONDS[(method, task)]:.0f} |")
    total = sum(times)
    print(f"| **total** | **{total:.0f}** | {sum(estimates):.0f} | |")
    steps = {k: f * REFERENCE_STEP_S[k] for k, f in slowdown.items()}
    print(
        f"\nestimate / measured: {sum(estimates) / total:.2f} (target within 1.5x); timed steps here "
        + ", ".join(
            f"{k} {1e3 * v:.2f} ms/sample ({slowdown[k]:.2f}x the reference)" for k, v in steps.items()
        )
        + f"; load average {os.getloadavg()[0]:.2f}"
    )


def best_row(run: Path) -> dict[str, str]:
    rows = list(csv.DictReader((run / "metrics.csv").open()))
    return [r for r in rows if r["best"] == "True"][-1]


def choice(out: Path) -> None:
    from vibench.engine.session import RunRequest
    from vibench.engine.train import train

    print("\n## The budget's choice, on validation (best epoch; synthetic dataset)\n")
    print("| method | budget | seed | epochs | val position | val orientation [deg] | wall [s] |")
    print("|---|---|---:|---:|---:|---:|---:|")
    refs = {"flownet": ("constant-velocity", "rpr"), "posenet": ("mean-pose", "apr")}
    for method, (ref, task) in refs.items():
        budgets = {"quick": [], "quickstart": budget_sets(method)}
        for seed in (0, 1):
            for label, sets in budgets.items():
                req = RunRequest(
                    method=method, dataset="synthetic", task=task, preset="quick", seed=seed,
                    out=out / "choice" / label, sets=sets, quiet=True, evaluate=False,
                )  # fmt: skip
                t0 = time.perf_counter()
                run = train(req).run_dir
                wall = time.perf_counter() - t0
                row = best_row(run)
                p, q = (float(row[k]) for k in VAL_KEYS[task])
                print(f"| {method} | {label} | {seed} | {row['epoch']} | {p:.4f} | {q:.3f} | {wall:.0f} |")
        ref_run = train(
            RunRequest(method=ref, dataset="synthetic", task=task, preset="quick", out=out / "choice" / "ref",
                       quiet=True, evaluate=False)
        ).run_dir  # fmt: skip
        row = best_row(ref_run)
        p, q = (float(row[k]) for k in VAL_KEYS[task])
        print(f"| {ref} | - | - | - | {p:.4f} | {q:.3f} | - |")
    print(f"\nBudget (`vibench.quickstart.BUDGET`, on top of `quick`): {BUDGET}, 48 px camera images.")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/bench-quickstart"))
    ap.add_argument("--choice", action="store_true", help="also rerun the budget's choice on validation")
    args = ap.parse_args()
    shutil.rmtree(args.out, ignore_errors=True)
    gflops = probe_gflops(2.0)
    timed_quickstart(args.out / "quickstart", gflops)
    if args.choice:
        choice(args.out)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
