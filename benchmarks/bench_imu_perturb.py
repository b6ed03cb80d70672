"""How each inertial method degrades as the gyroscope bias drifts from the one it was trained
with (TLIO's robustness sweep): ``vibench predict --perturb gyro_bias=B`` over the trained runs of
``experiments/inertial.yaml``, for each added bias B (rad/s on every axis), Δe_med,q on the test
sequences, mean ± std over seeds, and a figure of it.

    vibench bench experiments/inertial.yaml --out runs/bench/inertial
    python benchmarks/bench_imu_perturb.py runs/bench/inertial [--figure docs/figures/imu_perturb.png]

The clean row (B = 0) is the runs' own test predictions, re-predicted the same way.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from vibench.engine.predict import predict_run, score_run
from vibench.quickstart import probe_gflops

METHODS = ("gyro-integration", "gyro-calibrated", "imunet", "imunet-residual")
BIASES = (0.0, 0.005, 0.01, 0.02, 0.04)


def runs_of(bench: Path) -> dict[str, list[Path]]:
    found: dict[str, list[Path]] = {m: [] for m in METHODS}
    for cfg in sorted(bench.rglob("config.json")):
        method = json.loads(cfg.read_text()).get("method")
        if method in found and (cfg.parent / "checkpoints" / "best.pt").exists():
            found[method].append(cfg.parent)
    return found


def dq_error(run: Path, bias: float) -> float:
    """The mean over test sequences of the median Δq error (degrees) with ``bias`` added."""
    files = predict_run(run, perturb=[f"gyro_bias={bias}"] if bias else None)
    records = score_run(run, folder=files[0].parent)
    vals = [r["median"] for r in records if r["metric"] == "rel" and r["quantity"] == "orientation"]
    return statistics.mean(vals)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bench", type=Path, help="the out folder of `vibench bench experiments/inertial.yaml`")
    ap.add_argument("--figure", type=Path, default=None, help="write the figure here (PNG)")
    args = ap.parse_args()
    gflops, t0 = probe_gflops(2.0), time.perf_counter()
    runs = runs_of(args.bench)
    table: dict[str, list[tuple[float, float, int]]] = {}
    for method, folders in runs.items():
        if not folders:
            continue
        table[method] = []
        for bias in BIASES:
            errs = [dq_error(run, bias) for run in folders]
            sd = statistics.stdev(errs) if len(errs) > 1 else 0.0
            table[method].append((statistics.mean(errs), sd, len(errs)))
    print("Δe_med,q [deg] on the test sequences (mean ± std over seeds) with a gyroscope bias of B rad/s")
    print("added to every axis (|b| = 1.73 B) beside the one each run was trained with\n")
    print("| method | seeds | " + " | ".join(f"B = {b:g}" for b in BIASES) + " |")
    print("|---|---:|" + "---:|" * len(BIASES))
    for method, cells in table.items():
        row = " | ".join(f"{m:.4f} ± {s:.4f}" for m, s, _ in cells)
        print(f"| {method} | {cells[0][2]} | {row} |")
    print(f"\n{time.perf_counter() - t0:.0f} s on this machine (fp32 matmul {gflops:.0f} GFLOP/s)")
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4), dpi=150)
        for method, cells in table.items():
            mean = [m for m, _, _ in cells]
            sd = [s for _, s, _ in cells]
            ax.errorbar(BIASES, mean, yerr=sd, marker="o", capsize=3, label=method)
        ax.set_yscale("log")
        ax.set_xlabel("gyroscope bias added to every axis [rad/s]")
        ax.set_ylabel("Δe_med,q [deg] (test, mean ± std over seeds)")
        ax.set_title("As the gyroscope bias drifts (synthetic, quick, 5 seeds)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        args.figure.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.figure)
        print(f"\nfigure: {args.figure}")


if __name__ == "__main__":
    main()
