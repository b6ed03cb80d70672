"""Inertial data and the IMU window: how hard the synthetic IMU is, and what the window placement does.

1. Biases: the synthetic dataset's IMU bias per sequence (from its ground truth's bias columns)
   beside the real sensor's, measured from EuRoC V1_02_medium's ground truth
   (``../shared/data/euroc``, skipped when absent) -- and the generator before version 3, whose
   biases started from N(0, 0.002^2) rad/s and N(0, 0.02^2) m/s^2 per axis.
2. IMUNet with ``imu_window=centred`` (the paper's, default) and ``imu_window=causal`` (ending at the
   later frame) beside the references zero-motion, constant-velocity and gyro-integration, on
   the synthetic dataset with the quick preset: validation (the best epoch's, the last 10 % of each
   training sequence) and test (mean of the two test sequences) Δe_med,p and Δe_med,q, and the
   ratio of each reference's error to IMUNet's.

    python benchmarks/bench_imu.py [--out DIR] [--seed N]

Runs are kept in --out (default runs/bench-imu) and reused when they already have results. The
synthetic data is read from (or generated into) ``$VIBENCH_DATA/synthetic`` as everywhere.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REFERENCES = ("zero-motion", "constant-velocity", "gyro-integration", "gyro-calibrated")
EUROC_GT = (
    Path(__file__).resolve().parents[2]
    / "shared"
    / "data"
    / "euroc"
    / "V1_02_medium"
    / "V102_groundtruth.csv"
)


def _bias_row(name: str, gt: np.ndarray) -> str:
    """``gt``: (N, 17) EuRoC ground-truth rows (ns, p, q, v, b_g, b_a)."""
    bg, ba = gt[:, 11:14], gt[:, 14:17]
    span = (gt[-1, 0] - gt[0, 0]) / 1e9
    fmt = lambda v: "(" + ", ".join(f"{x:+.4f}" for x in v) + ")"  # noqa: E731
    return (
        f"| {name} | {span:.0f} | {fmt(bg.mean(0))} | {np.linalg.norm(bg.mean(0)):.4f} | "
        f"{np.abs(bg - bg[0]).max():.1e} | {fmt(ba.mean(0))} | {np.linalg.norm(ba.mean(0)):.4f} | "
        f"{np.abs(ba - ba[0]).max():.1e} |"
    )


def biases() -> list[str]:
    from vibench.data.loaders import open_dataset

    lines = [
        "### IMU biases: synthetic (generator v3) against the real EuRoC ADIS16448\n",
        "| sequence | s | gyro bias mean [rad/s] | abs | drift | accel bias mean [m/s²] | abs | drift |",
        "|---|---:|---|---:|---:|---|---:|---:|",
    ]
    if EUROC_GT.exists():
        lines.append(
            _bias_row("EuRoC V1_02_medium (real)", np.loadtxt(EUROC_GT, delimiter=",", comments="#"))
        )
    else:
        lines.append(f"| EuRoC V1_02_medium (real) | not present at {EUROC_GT} | | | | | | |")
    loader = open_dataset("synthetic")
    loader.prepare()
    for name, folder in loader.config.sequences.items():
        path = Path(loader.config.root) / folder / "mav0" / "state_groundtruth_estimate0" / "data.csv"
        lines.append(_bias_row(f"synthetic {name}", np.loadtxt(path, delimiter=",", comments="#")))
    rng = np.random.default_rng(0)
    draws_g = np.linalg.norm(rng.standard_normal((100_000, 3)) * 0.002, axis=1)
    draws_a = np.linalg.norm(rng.standard_normal((100_000, 3)) * 0.02, axis=1)
    lines.append(
        f"| synthetic before v3 (expected) | | N(0, 0.002²) per axis | {draws_g.mean():.4f} | | "
        f"N(0, 0.02²) per axis | {draws_a.mean():.4f} | |"
    )
    return lines


def _best_val(run: Path) -> tuple[float, float, int]:
    with open(run / "metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    best = [r for r in rows if r.get("best") in ("True", "true", "1")]
    row = best[-1] if best else rows[-1]
    return float(row["val_dp_median"]), float(row["val_dq_median_deg"]), int(row["epoch"])


def _test(records, method: str, quantity: str) -> float:
    vals = [
        r["median"]
        for r in records
        if r["method"] == method
        and r["metric"] == "rel"
        and r["quantity"] == quantity
        and r["median"] is not None
    ]
    return statistics.mean(vals) if vals else float("nan")


def windows(out: Path, seed: int) -> list[str]:
    from vibench.quickstart import run_quickstart

    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    rows = []
    plan = tuple((m, "rpr") for m in (*REFERENCES, "imunet"))
    records = run_quickstart(out / "centred", plan=plan, seed=seed, quiet=True, log=log, budget=False)
    causal = run_quickstart(
        out / "causal",
        plan=(("imunet", "rpr"),),
        seed=seed,
        quiet=True,
        log=log,
        sets=lambda m, t: ["imu_window=causal"],
        budget=False,
    )
    runs = {m: out / "centred" / "synthetic" / "default" / "rpr" / m / f"seed-{seed}" for m, _ in plan}
    entries = [(m, "-" if m in REFERENCES else "centred", runs[m], records) for m, _ in plan]
    entries.append(
        (
            "imunet",
            "causal",
            out / "causal" / "synthetic" / "default" / "rpr" / "imunet" / f"seed-{seed}",
            causal,
        )
    )
    values = {}
    for method, window, run, recs in entries:
        vp, vq, epoch = _best_val(run)
        values[(method, window)] = (
            vp,
            vq,
            _test(recs, method, "position"),
            _test(recs, method, "orientation"),
        )
        rows.append((method, window, epoch, *values[(method, window)]))
    lines = [
        "### IMUNet's IMU window against the references (synthetic, quick preset)\n",
        "| method | imu_window | best epoch | val Δe_med,p [m] | val Δe_med,q [deg] | "
        "test Δe_med,p [m] | test Δe_med,q [deg] |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    lines += [
        f"| {m} | {w} | {e} | {vp:.4f} | {vq:.4f} | {tp:.4f} | {tq:.4f} |" for m, w, e, vp, vq, tp, tq in rows
    ]
    lines += [
        "\n### reference / IMUNet (> 1: IMUNet is better)\n",
        "| imu_window | " + " | ".join(f"{r} Δp val / test | {r} Δq val / test" for r in REFERENCES) + " |",
        "|---|" + "---:|" * (2 * len(REFERENCES)),
    ]
    for window in ("centred", "causal"):
        mine = values[("imunet", window)]
        cells = []
        for ref in REFERENCES:
            theirs = values[(ref, "-")]
            cells.append(f"{theirs[0] / mine[0]:.2f}x / {theirs[2] / mine[2]:.2f}x")
            cells.append(f"{theirs[1] / mine[1]:.2f}x / {theirs[3] / mine[3]:.2f}x")
        lines.append(f"| {window} | " + " | ".join(cells) + " |")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/bench-imu"))
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    lines = biases() + [""] + windows(args.out, args.seed)
    print("\n".join(lines))
    import torch

    print(
        f"\nmachine: {os.cpu_count()} CPUs, torch {torch.__version__} "
        f"({torch.get_num_threads()} threads); total {time.perf_counter() - t0:.0f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
