"""Run an experiment file with ``vibench bench`` from a benchmark script, and list its runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def run_experiment(path: Path, out: Path, jobs: int) -> list:
    """``vibench bench PATH --out OUT --jobs JOBS`` (finished runs are reused), then every run of
    the experiment (:func:`vibench.bench.plan.expand`); exits when a run did not finish."""
    from vibench.bench.experiment import load_experiment
    from vibench.bench.plan import expand

    cmd = [sys.executable, "-m", "vibench", "bench", str(path), "--out", str(out), "--jobs", str(jobs)]
    print("+ " + " ".join(cmd[2:]), file=sys.stderr, flush=True)
    if subprocess.run(cmd).returncode != 0:
        sys.exit(f"error: {path}: the bench did not finish every run")
    return expand(load_experiment(path), out)
