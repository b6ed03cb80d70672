"""Honest results of the baselines on the synthetic dataset, and training throughput.

1. Each learned baseline next to its trivial reference on the synthetic test split (quick preset):
   PoseNet's e_med,p (and e_med,q) against predicting the training-mean pose; IMUNet's and
   FlowNet's Δe_med,p and ATE against zero motion and constant velocity. Target: the learned
   baseline at least 2x better on the main error.
2. What FlowNet's images allow: how far the image moves between frames, and ridge regressions
   of Δp and Δq from classical (Farneback) optical flow -- from the flow field's layout and from
   position-invariant summaries, which is what a globally pooled encoder keeps.
3. Training throughput (samples/s) of each baseline at the quick (64x64) and paper (224x224) input
   sizes on this machine, with the share of step time spent waiting for data (target < 10 %).

    python benchmarks/bench_baselines.py [--out DIR] [--batches N] [--skip-throughput]

Runs are kept in --out (default runs/bench-baselines) and reused when they already have results.
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import statistics
import sys
import time
from pathlib import Path

from vibench.engine.session import RunRequest
from vibench.engine.train import train
from vibench.quickstart import run_quickstart

BASELINES = {"posenet": "apr", "imunet": "rpr", "flownet": "rpr"}


def _median(records, method, metric, quantity, stat):
    vals = [
        r[stat]
        for r in records
        if r["method"] == method
        and r["metric"] == metric
        and r["quantity"] == quantity
        and r[stat] is not None
    ]
    return statistics.mean(vals) if vals else float("nan")


def honest(records):
    rows = []
    rpr_refs = ("zero-motion", "constant-velocity", "gyro-integration", "gyro-calibrated")
    refs = {"posenet": ("mean-pose",), "imunet": rpr_refs, "flownet": rpr_refs}
    checks = {
        "apr": (
            ("med", "position", "median", "e_med,p [m]"),
            ("med", "orientation", "median", "e_med,q [deg]"),
        ),
        "rpr": (
            ("rel", "position", "median", "Δe_med,p [m]"),
            ("rel", "orientation", "median", "Δe_med,q [deg]"),
            ("ate", "translation", "rmse", "ATE [m]"),
        ),
    }
    for method, task in BASELINES.items():
        for k, (metric, quantity, stat, label) in enumerate(checks[task]):
            mine = _median(records, method, metric, quantity, stat)
            for ref in refs[method]:
                theirs = _median(records, ref, metric, quantity, stat)
                if theirs != theirs:  # no such score (zero motion has no ATE: nothing to align)
                    continue
                ratio = theirs / mine if mine and mine == mine else float("nan")
                main = k == 0
                rows.append(
                    (
                        method,
                        label + (" (main)" if main else ""),
                        mine,
                        ref,
                        theirs,
                        ratio,
                        ">= 2x" if main else "-",
                        ("yes" if ratio >= 2 else "no") if main else "-",
                    )
                )
    return rows


def _pair_flow(cam, k: int):
    """Dense Farneback optical flow (H, W, 2) from frame ``k`` to frame ``k + 1``."""
    import cv2

    a, b = (cv2.imread(str(cam.paths[i]), cv2.IMREAD_GRAYSCALE) for i in (k, k + 1))
    return cv2.calcOpticalFlowFarneback(a, b, None, 0.5, 3, 9, 3, 5, 1.1, 0)


def image_motion(step: int = 5) -> list[tuple[str, float, float, float]]:
    """How far the image moves between consecutive frames of the synthetic test sequences
    (dense Farneback optical flow, per pair the median over pixels): the visual signal FlowNet
    has to regress Δp from."""
    import numpy as np

    from vibench.data.loaders import open_dataset

    loader = open_dataset("synthetic")
    rows = []
    for name in loader.config.split("rpr", None).test:
        seq = loader.sequence(name)
        cam = seq.camera
        mags = []
        for k in range(0, len(cam.t_ns) - 1, step):
            flow = _pair_flow(cam, k)
            mags.append(float(np.median(np.linalg.norm(flow, axis=2))))
        rows.append((name, *np.percentile(mags, [10, 50, 90])))
    return rows


def _flow_features(seq, step: int):
    """Per frame pair: the Farneback flow field pooled to 8x8 (128 values), its mean (2) and
    mean magnitude per axis (2); and the body-frame relative pose (Δp, rotation vector)."""
    import cv2
    import numpy as np
    from scipy.spatial.transform import Rotation

    cam = seq.camera
    poses = seq.poses_at(cam.t_ns)
    feats, dps, rvs = [], [], []
    for k in range(0, len(cam.t_ns) - 1, step):
        flow = _pair_flow(cam, k)
        pooled = cv2.resize(flow, (8, 8), interpolation=cv2.INTER_AREA).ravel()
        flat = flow.reshape(-1, 2)
        feats.append(np.concatenate([pooled, flat.mean(0), np.abs(flat).mean(0)]))
        ra, rb = Rotation.from_quat(poses.q[k]), Rotation.from_quat(poses.q[k + 1])
        dps.append(ra.inv().apply(poses.xyz[k + 1] - poses.xyz[k]))
        rvs.append((ra.inv() * rb).as_rotvec())
    return np.array(feats), np.array(dps), np.array(rvs)


def flow_readout(lam: float = 1e-3) -> list[tuple[str, float, float]]:
    """What the images allow: ridge regressions of Δp and Δq from classical optical flow, fitted
    on the training sequences (every 3rd pair) and scored on every test pair -- from the flow
    field's 8x8 layout, and from position-invariant summaries (what survives global pooling)."""
    import numpy as np

    from vibench.data.loaders import open_dataset

    loader = open_dataset("synthetic")
    split = loader.config.split("rpr", None)

    def stack(names, step):
        parts = [_flow_features(loader.sequence(n), step) for n in names]
        return [np.vstack([p[i] for p in parts]) for i in range(3)]

    x, dp, rv = stack(split.train, 3)
    xt, dpt, rvt = stack(split.test, 1)

    def fit(cols, y):
        mu, ym = x[:, cols].mean(0), y.mean(0)
        xc = x[:, cols] - mu
        beta = np.linalg.solve(xc.T @ xc + lam * len(xc) * np.eye(xc.shape[1]), xc.T @ (y - ym))
        return (xt[:, cols] - mu) @ beta + ym

    rows = []
    for name, cols in (
        ("8x8 flow field (128)", slice(0, 128)),
        ("mean flow (2)", slice(128, 130)),
        ("mean flow + mean abs. flow (4)", slice(128, 132)),
    ):
        ep = np.median(np.linalg.norm(fit(cols, dp) - dpt, axis=1))
        eq = np.degrees(np.median(np.linalg.norm(fit(cols, rv) - rvt, axis=1)))
        rows.append((name, float(ep), float(eq)))
    rows.append(
        (
            "training mean (constant velocity)",
            float(np.median(np.linalg.norm(dp.mean(0) - dpt, axis=1))),
            float(np.degrees(np.median(np.linalg.norm(rv.mean(0) - rvt, axis=1)))),
        )
    )
    return rows


def throughput(out: Path, batches: int):
    rows = []
    for method in BASELINES:
        for preset, size, bs in (("quick", 64, 32), ("paper", 224, 50)):
            req = RunRequest(
                method=method,
                dataset="synthetic",
                preset=preset,
                epochs=1,
                out=out / f"throughput-{preset}",
                evaluate=False,
                quiet=True,
                sets=[
                    f"max_batches={batches}",
                    f"image_size={size}",
                    f"batch_size={bs}",
                    "eval_batch_size=64",
                ],
            )
            run = train(req).run_dir
            with open(run / "metrics.csv") as fh:
                row = list(csv.DictReader(fh))[-1]
            rows.append(
                (
                    method,
                    preset,
                    f"{size}x{size}",
                    bs,
                    float(row["samples_per_s"]),
                    100 * float(row["data_wait_share"]),
                )
            )
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/bench-baselines"))
    ap.add_argument("--batches", type=int, default=6, help="batches per throughput measurement")
    ap.add_argument("--skip-throughput", action="store_true")
    args = ap.parse_args()
    t0 = time.perf_counter()
    records = run_quickstart(args.out / "quick", log=lambda s: print(s, file=sys.stderr), budget=False)
    print(
        "## Baselines vs trivial references (synthetic test split, quick preset, mean of 2 test sequences)\n"
    )
    print(
        "| method | error | method value | reference | reference value | reference / method | target | met? |"
    )
    print("|---|---|---:|---|---:|---:|---|---|")
    for m, label, mine, ref, theirs, ratio, target, met in honest(records):
        print(f"| {m} | {label} | {mine:.4f} | {ref} | {theirs:.4f} | {ratio:.2f}x | {target} | {met} |")
    print("\n## Image motion between consecutive frames (what FlowNet sees)\n")
    print("| sequence | p10 [px] | median [px] | p90 [px] |")
    print("|---|---:|---:|---:|")
    for name, p10, p50, p90 in image_motion():
        print(f"| {name} | {p10:.2f} | {p50:.2f} | {p90:.2f} |")
    print("\n## What the images allow: ridge regression from Farneback flow (test pairs)\n")
    print("| features | Δe_med,p [m] | Δe_med,q [deg] |")
    print("|---|---:|---:|")
    for name, ep, eq in flow_readout():
        print(f"| {name} | {ep:.4f} | {eq:.3f} |")
    if not args.skip_throughput:
        print("\n## Training throughput on this CPU\n")
        print("| method | preset | input | batch | samples/s | data wait |")
        print("|---|---|---|---:|---:|---:|")
        for m, preset, size, bs, rate, wait in throughput(args.out, args.batches):
            print(f"| {m} | {preset} | {size} | {bs} | {rate:.1f} | {wait:.1f} % |")
    import torch

    print(
        f"\nmachine: {os.cpu_count()} CPUs, Python {platform.python_version()}, torch "
        f"{torch.__version__} ({torch.get_num_threads()} threads); total {time.perf_counter() - t0:.0f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
