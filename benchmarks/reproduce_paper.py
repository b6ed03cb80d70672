"""Reproduce the paper's comparison on the synthetic dataset: ``vibench bench
experiments/synthetic.yaml`` (every method, each task it supports, ``quick`` preset, 3 seeds),
then the paper's tables by ``vibench table`` with 95% bootstrap intervals and the paired
comparison of every method with its single-modality baseline and the trivial references.

    python benchmarks/reproduce_paper.py [--out DIR] [--jobs N] [--only FIELD=VALUE,...]
                                         [--tables-only]

The bench reuses finished runs and resumes interrupted ones, so the script can be stopped and
restarted; ``--only`` is the bench's (e.g. ``method=mmtm,task=rpr``, baselines included).
Writes ``DIR/tables/<task>-<metric>.md`` and prints them.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

EXPERIMENT = Path(__file__).resolve().parents[1] / "experiments" / "synthetic.yaml"
#: (metric, stat) of the paper's tables per task, and the methods each table compares with
TABLES = {"apr": (("med", "median"), ("rel", "median")),
          "rpr": (("rel", "median"), ("ate", "rmse"))}
BASELINES = {"apr": ("posenet", "mean-pose"),
             "rpr": ("imunet", "flownet", "constant-velocity", "gyro-integration")}


def vibench(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vibench", *args])


def render_tables(out: Path) -> list[Path]:
    written = []
    tables = out / "tables"
    for task, metrics in TABLES.items():
        for metric, stat in metrics:
            for baseline in BASELINES[task]:
                path = tables / f"{task}-{metric}-vs-{baseline}.md"
                done = vibench("table", str(out), "--only", f"task={task}", "--metric", metric,
                               "--stat", stat, "--ci", "95", "--baseline", baseline,
                               "--decimals", "4", "--out", str(path), "--caption",
                               f"{task.upper()} on the synthetic test split (quick preset).")
                if done.returncode == 0:
                    written.append(path)
    return written


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/bench/synthetic"))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--only", action="append", default=[])
    ap.add_argument("--tables-only", action="store_true", help="only render existing results")
    args = ap.parse_args()
    t0 = time.perf_counter()
    if not args.tables_only:
        only = [x for item in args.only for x in ("--only", item)]
        run = vibench("bench", str(EXPERIMENT), "--out", str(args.out), "--jobs", str(args.jobs),
                      *only)
        if run.returncode not in (0, 1):  # 1: some runs failed, the others are still tabulated
            return run.returncode
    for path in render_tables(args.out):
        print(f"\n#### {path.name}\n")
        print(path.read_text())
    print(f"total {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
