"""MMTM's initialisation and the length of its fine-tune: how far the gates leave 0.5, and the
validation error, for the authors' init (``mmtm_init=authors``) against the identity start.

    python benchmarks/bench_mmtm_init.py [--out DIR] [--seeds 3] [--epochs 0,3,10] [--width 0.25]

On a small synthetic dataset of its own (two 30 s training passes, one 15 s test pass, 64 px),
for each seed: PoseNet (apr) and IMUNet (rpr), ``quick`` preset; then MMTM apr fine-tuned from
them (``quick`` preset, ``--epochs`` each) with either initialisation, predicted on the test pass
with the gates recorded (``vibench predict --record-gates``). 0 epochs is the start
(``selected: epoch 0 = start``). Encoders at ``--width`` (a quarter of the channels by default,
so the grid takes minutes on one core); one job at a time, one thread.

It prints per (init, epochs): the validation e_med,p of the selected epoch (the criterion the
default was chosen by), the test e_med,p, and the third module's gates as the paper's gate
analysis reads them (vibench.plot.gate_counts): mean |sigmoid - 0.5| over frames and channels,
and the channels above 0.5 per frame, visual and inertial, mean over seeds. Finished runs are
reused.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

DATASET = """datasets:
  gsyn:
    loader: synthetic
    root: {root}
    rates: {{camera: 20, imu: 200, groundtruth: 200}}
    sequences: {{train_0: train_0, train_1: train_1, test_0: test_0}}
    splits:
      apr:
        default: {{train: [train_0, train_1], test: [test_0]}}
      rpr:
        default: {{train: [train_0, train_1], test: [test_0]}}
    validation: {{fraction: 0.1}}
    recipe:
      sequences: {{train_0: {{seed: 11, duration_s: 30.0}}, train_1: {{seed: 12, duration_s: 30.0}},
                  test_0: {{seed: 13, duration_s: 15.0}}}}
"""
INITS = ("authors", "identity")
TRAJ = "trajectory"  # the absolute trajectory's records (not the relative head's)


def _vibench(env: dict[str, str], *args: str) -> None:
    subprocess.run(["vibench", *args], env=env, check=True, stdout=subprocess.DEVNULL)


def _run(folder: Path) -> Path:
    return folder / "gsyn" / "default"


def _val(run: Path) -> float:
    rows = [r for r in csv.DictReader(open(run / "metrics.csv")) if r.get("best") == "True"]
    return float(rows[-1]["val_p_median"]) if rows else float("nan")


def _test(run: Path) -> float:
    data = json.loads((run / "results.json").read_text())
    recs = data["records"] if isinstance(data, dict) else data
    return float(
        next(
            r["median"]
            for r in recs
            if (r["metric"], r["quantity"], r.get("scored") or "trajectory") == ("med", "position", TRAJ)
        )
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/bench-mmtm-init"))
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--epochs", default="0,3,10")
    parser.add_argument("--width", type=float, default=0.25)
    args = parser.parse_args()
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    (out / "datasets.yaml").write_text(DATASET.format(root=out / "data" / "gsyn"))
    env = {
        **os.environ,
        "VIBENCH_DATASETS": str(out / "datasets.yaml"),
        "VIBENCH_CACHE": str(out / "cache"),
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
    }
    if not (out / "data" / "gsyn").exists():
        _vibench(env, "data", "synth", "gsyn", "-q")
    common = ["--device", "cpu", "-q", "--preset", "quick", "--set", f"width={args.width:g}"]
    base = out / "base"
    from vibench.plot.gate_counts import gate_counts
    from vibench.plot.inputs import find_runs

    for seed in range(args.seeds):
        for method, task in (("posenet", "apr"), ("imunet", "rpr")):
            if not (_run(base) / task / method / f"seed-{seed}" / "results.json").exists():
                _vibench(env, "train", "-m", method, "-d", "gsyn", "--task", task, "--out", str(base),
                         "--seed", str(seed), *common)  # fmt: skip
    print("| init | epochs | val e_med,p [m] | test e_med,p [m] | visual mean abs(sigmoid - 0.5) "
          "| inertial mean abs(sigmoid - 0.5) | visual > 0.5 | inertial > 0.5 | seeds |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for epochs in (int(e) for e in args.epochs.split(",")):
        for init in INITS:
            folder = out / f"mmtm-{init}-{epochs}"
            runs = []
            for seed in range(args.seeds):
                run = _run(folder) / "apr" / "mmtm" / f"seed-{seed}"
                init_from = [
                    f"init_visual={_run(base) / 'apr' / 'posenet' / f'seed-{seed}'}",
                    f"init_imu={_run(base) / 'rpr' / 'imunet' / f'seed-{seed}'}",
                    f"mmtm_init={init}",
                ]
                if not (run / "results.json").exists():
                    sets = [x for s in init_from for x in ("--set", s)]
                    _vibench(env, "train", "-m", "mmtm", "-d", "gsyn", "--task", "apr", "--out", str(folder),
                             "--seed", str(seed), "--epochs", str(epochs), *common, *sets)  # fmt: skip
                if not (run / "predictions" / "test_0.gates.npz").exists():
                    _vibench(env, "predict", str(run), "--record-gates", "--device", "cpu", "--no-score")
                runs.append(run)
            counts = {c.modality: c for c in gate_counts(find_runs(folder)) if c.condition == "clean"}
            v, i = counts["visual"], counts["inertial"]
            print(
                f"| {init} | {epochs} | {np.mean([_val(r) for r in runs]):.3f} | "
                f"{np.mean([_test(r) for r in runs]):.3f} | {v.margin:.3f} | {i.margin:.3f} | "
                f"{v.mean:.1f} / {v.channels} | {i.mean:.1f} / {i.channels} | {len(runs)} |"
            )
            sys.stdout.flush()


if __name__ == "__main__":
    main()
