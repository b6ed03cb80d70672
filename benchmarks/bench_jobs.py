"""Wall time of a bench grid with ``--jobs 1`` against ``--jobs 2``, side by side in one run.

    python benchmarks/bench_jobs.py [--experiment experiments/smoke.yaml] [--only FIELD=VALUE,...]
                                    [--jobs 1,2] [--keep DIR]

Each setting runs ``vibench bench`` in a fresh child on a fresh bench folder (the dataset is
generated first, outside the timing), so every run trains from scratch; ``--jobs N`` gives each
run ``max(1, cores // N)`` threads, in the order given (``--jobs 2,1`` checks that the order does
not decide the result). The reference is ``--jobs 1``. The last row re-runs the
finished grid of the last setting: no training, only planning and the done checks. The load
average of the machine before and after is printed, since other processes skew the figures.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The smoke grid without its fusion run (which waits for its baselines and so serialises).
DEFAULT_ONLY = "method=mean-pose,zero-motion,constant-velocity,posenet,imunet"


def bench(experiment: Path, out: Path, jobs: int, only: str) -> float:
    cmd = [
        sys.executable,
        "-m",
        "vibench",
        "bench",
        str(experiment),
        "--out",
        str(out),
        "--jobs",
        str(jobs),
        "--plain",
    ]
    if only:
        cmd += ["--only", only]
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if done.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{done.stderr[-2000:]}")
    return seconds


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiment", type=Path, default=ROOT / "experiments" / "smoke.yaml")
    ap.add_argument("--only", default=DEFAULT_ONLY, help="the bench's --only ('' for all runs)")
    ap.add_argument("--jobs", default="1,2")
    ap.add_argument("--keep", type=Path, help="bench folders go here (default: a temp folder)")
    args = ap.parse_args()
    from vibench.bench.experiment import load_experiment
    from vibench.bench.plan import expand, parse_only
    from vibench.bench.runner import cores
    from vibench.data.loaders import open_dataset

    exp = load_experiment(args.experiment)
    for name in exp.datasets:
        open_dataset(name).prepare()
    base = args.keep or Path(tempfile.mkdtemp(prefix="vibench-bench-jobs-"))
    n_runs = len(expand(exp, base / "plan", only=parse_only([args.only] if args.only else [])))
    load0 = os.getloadavg()
    rows = []
    settings = [int(j) for j in args.jobs.split(",")]
    for jobs in settings:
        out = base / f"jobs-{jobs}"
        rows.append(
            (
                f"--jobs {jobs} ({max(1, cores() // jobs)} thread(s) per run)",
                bench(args.experiment, out, jobs, args.only),
            )
        )
    again = bench(args.experiment, base / f"jobs-{settings[-1]}", settings[-1], args.only)
    load1 = os.getloadavg()
    ref = rows[settings.index(1)][1] if 1 in settings else rows[0][1]
    print(
        f"grid: {args.experiment.name}"
        + (f" --only {args.only}" if args.only else "")
        + f", {n_runs} runs; {cores()} cores; load average {load0[0]:.1f} before, "
        f"{load1[0]:.1f} after\n"
    )
    print(f"| setting | wall time | vs --jobs {1 if 1 in settings else settings[0]} |")
    print("|---|---:|---:|")
    for name, seconds in rows:
        print(f"| {name} | {seconds:.1f} s | {ref / seconds:.2f}x faster |")
    print(f"| re-run of the finished grid (no training) | {again:.1f} s | - |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
