"""The bench's time estimates against what its runs took, per run and per method.

    python benchmarks/bench_estimate.py [--bench runs/bench/synthetic] [--runs]
    python benchmarks/bench_estimate.py --cold-check [--out runs/bench-estimate-check] [--jobs 1]

``--cold-check`` is the check of ``vibench bench FILE --dry-run``'s CPU estimate from nothing
(issue #37): a measured subset (:data:`CHECK`, the synthetic dataset: a reference, PoseNet,
IMUNet, FlowNet and a fusion run started from two of them, ``quick`` preset, sized for about 8
minutes on 2 cores) predicted cold -- no finished run used, the encoders timed here as the
dry run times them (``vibench.bench.costs.Calibration``), with the fp32 matmul rate of the same
call -- then run by ``vibench bench`` into an emptied ``--out``; per run and in all, predicted
against the measured wall time (``bench.log``), the target within 1.5x either way.

Without it:

For every run folder of a bench folder (``bench-job.json`` + ``config.json``) it prints:

- ``recorded``: the estimate the bench showed when it planned the run (``estimate_s`` of
  ``bench-job.json``: the code of that day, cold or from the folder's runs of that time);
- ``cold``: the estimate of this code WITHOUT the measured runs of the folder -- what
  ``vibench bench FILE --dry-run --jobs N`` shows before anything ran, at the run's own threads;
- ``warm``: this code's estimate from the folder's OTHER runs of the same shape (the other
  seeds: leave one out), the estimate once some runs of a method finished;
- ``measured``: the run's wall time (``bench.log``: the start line of the attempt that trained it
  to the log's last write; resumed or unfinished runs are left out),

and the ratios estimate / measured; then per (method, task) the median ratios. The reference
is the measured wall time. The datasets are read for their frame counts (``VIBENCH_DATA``; by
default the folder above the runs' recorded ``data_root``). Nothing is written.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from pathlib import Path
from typing import Any


def _read(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def run_folders(bench: Path) -> list[tuple[Path, dict[str, Any], dict[str, Any]]]:
    out = []
    for job_path in sorted(bench.glob("*/*/*/*/*/seed-*/bench-job.json")):
        job, cfg = _read(job_path), _read(job_path.parent / "config.json")
        if job is not None and cfg is not None:
            out.append((job_path.parent, job, cfg))
    return out


def make_run(folder: Path, job: dict[str, Any], cfg: dict[str, Any]) -> Any:
    from vibench.bench.plan import Run

    return Run(
        method=job["method"],
        task=job["task"],
        dataset=job["dataset"],
        split=job["split"],
        seed=int(job["seed"]),
        preset=str(job.get("preset")),
        sets=tuple(job.get("sets") or ()),
        corruptions=tuple(job.get("corruptions") or ()),
        device=str(job.get("device")),
        config_hash=str(job.get("config_hash")),
        out=Path(job.get("out", folder)),
        path=folder,
        engine=dict(cfg["engine"]),
        options=dict(cfg.get("options") or {}),
        samples=dict(cfg.get("samples") or {}),
    )


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or not b else a / b


def _fmt(x: float | None, spec: str = ".0f") -> str:
    return "-" if x is None else format(x, spec)


#: The measured subset of ``--cold-check``: every layer family the paper's grid trains (GoogLeNet,
#: FlowNetS, IMUNet's convolutions and LSTMs) and a fusion run, at the quick preset's 64 px.
CHECK = """
name: estimate-check
preset: quick
seeds: [0]
datasets:
  synthetic: [default]
set: {epochs: 2, samples_per_epoch: 320}
methods:
  mean-pose: {}
  posenet: {}
  imunet: {}
  flownet: {set: {pretrain_epochs: 1}}
  concat: {tasks: [apr]}
"""


def cold_check(out: Path, jobs: int) -> int:
    import shutil
    import subprocess
    import time

    from vibench.bench import estimate as est
    from vibench.bench import plan
    from vibench.bench.costs import Calibration
    from vibench.bench.experiment import load_experiment
    from vibench.data.loaders import open_dataset
    from vibench.engine.threads import threads_per_job

    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    path = out.parent / f"{out.name}.yaml"
    path.write_text(CHECK)
    open_dataset("synthetic").prepare()  # its generation is not part of the runs
    threads = threads_per_job(jobs, None)
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    runs = plan.expand(load_experiment(path), out)
    cal = Calibration(threads=threads)
    estimator = est.Estimator(threads=threads, calibration=cal)  # no measured runs: cold
    predicted = {r.key: estimator.seconds(r) for r in runs}
    dry_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    cmd = [
        sys.executable,
        "-m",
        "vibench",
        "bench",
        str(path),
        "--out",
        str(out),
        "--jobs",
        str(jobs),
        "--plain",
    ]
    res = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t1
    load1 = os.getloadavg()
    if res.returncode:
        print(res.stderr[-3000:], file=sys.stderr)
        return res.returncode
    print(
        f"## Cold CPU estimate against a measured subset ({len(runs)} runs, --jobs {jobs}, "
        f"{threads} thread(s) per run; fp32 matmul {cal.matmul:.0f} GFLOP/s in this call)\n"
    )
    print("| run | epochs | predicted [s] | measured [s] | predicted / measured |")
    print("|---|---:|---:|---:|---:|")
    tp = tm = 0.0
    for run in runs:
        p, m = predicted[run.key], est.wall_seconds(run.path)
        tp += p or 0.0
        tm += m or 0.0
        print(f"| {run.key} | {run.epochs} | {_fmt(p)} | {_fmt(m)} | {_fmt(_ratio(p, m), '.2f')} |")
    print(f"| **all runs** | | **{tp:.0f}** | **{tm:.0f}** | **{tp / tm:.2f}** |")
    rates = ", ".join(
        f"{n}{f' {z} px' if z else ''} {g:.0f} GFLOP/s ({sh:.0%})" for n, z, g, sh in cal.rates()
    )
    print(
        f"\ntimed steps (training GFLOP/s, share of the fp32 matmul rate): {rates}; the dry "
        f"run's estimate took {dry_s:.1f} s ({cal.timed_s:.1f} s timing steps); the bench "
        f"{wall:.0f} s in all; load average {load0[0]:.2f} before, {load1[0]:.2f} after "
        f"({os.cpu_count()} CPUs)"
    )
    worst = max(
        max(r, 1 / r) for r in (_ratio(predicted[k.key], est.wall_seconds(k.path)) for k in runs) if r
    )
    print(f"worst run off by {worst:.2f}x; all runs {max(tp / tm, tm / tp):.2f}x (target: within 1.5x)")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", type=Path, default=Path("runs/bench/synthetic"))
    ap.add_argument("--runs", action="store_true", help="print every run, not only the summary")
    ap.add_argument("--cold-check", action="store_true", help="predict a measured subset cold, run it")
    ap.add_argument("--out", type=Path, default=Path("runs/bench-estimate-check"))
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args()
    if args.cold_check:
        return cold_check(args.out, args.jobs)
    folders = run_folders(args.bench)
    if not folders:
        sys.exit(f"error: {args.bench}: no run folders with bench-job.json and config.json")
    if not os.environ.get("VIBENCH_DATA"):
        roots = {Path(c["data_root"]).parent for _, _, c in folders if c.get("data_root")}
        if len(roots) == 1:
            os.environ["VIBENCH_DATA"] = str(roots.pop())
    from vibench.bench import estimate as est

    measured = est.measured_runs(args.bench)
    plan = _read(args.bench / "bench.json") or {}
    print(
        f"bench folder {args.bench.resolve()}: {len(folders)} runs; its bench.json: jobs "
        f"{plan.get('jobs', '?')}, threads {plan.get('threads', '?')} (experiment "
        f"{plan.get('experiment', '?')}; the last bench call into this folder)"
    )
    threads_seen: dict[int, int] = {}
    rows = []
    frames: dict[Any, Any] = {}
    for folder, job, cfg in folders:
        run = make_run(folder, job, cfg)
        threads = int(job.get("threads") or 1)
        threads_seen[threads] = threads_seen.get(threads, 0) + 1
        cold = est.Estimator(threads=threads, frames=frames).seconds(run)
        others = {k: [m for m in v if m.path.resolve() != folder.resolve()] for k, v in measured.items()}
        warm = est.Estimator(
            threads=threads, measured={k: v for k, v in others.items() if v}, frames=frames
        ).seconds(run)
        wall = est.wall_seconds(folder) if (folder / "results.json").exists() else None
        rows.append(
            {
                "method": run.method,
                "task": run.task,
                "seed": run.seed,
                "threads": threads,
                "epochs": run.epochs,
                "recorded": job.get("estimate_s"),
                "cold": cold,
                "warm": warm,
                "measured": wall,
            }
        )
    print(
        "threads per run (bench-job.json): "
        + ", ".join(f"{t}: {n} runs" for t, n in sorted(threads_seen.items()))
    )
    if args.runs:
        print(
            "\n| method | task | seed | threads | epochs | recorded [s] | cold [s] | warm [s] | "
            "measured [s] | recorded / measured | cold / measured | warm / measured |"
        )
        print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r in rows:
            print(
                f"| {r['method']} | {r['task']} | {r['seed']} | {r['threads']} | {r['epochs']} | "
                f"{_fmt(r['recorded'])} | {_fmt(r['cold'])} | {_fmt(r['warm'])} | "
                f"{_fmt(r['measured'])} | {_fmt(_ratio(r['recorded'], r['measured']), '.2f')} | "
                f"{_fmt(_ratio(r['cold'], r['measured']), '.2f')} | "
                f"{_fmt(_ratio(r['warm'], r['measured']), '.2f')} |"
            )
    groups: dict[tuple[str, str, int], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["method"], r["task"], r["threads"]), []).append(r)
    print("\nper method (medians over its finished runs; ratio = estimate / measured, 1 is right)")
    print(
        "\n| method | task | threads | runs | measured [s] | recorded / measured | "
        "cold [s] | cold / measured | warm / measured |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for (method, task, threads), rs in groups.items():
        done = [r for r in rs if r["measured"]]

        def med(key: str, rs: list[dict[str, Any]] = done) -> float | None:
            vals = [_ratio(r[key], r["measured"]) for r in rs]
            vals = [v for v in vals if v is not None]
            return statistics.median(vals) if vals else None

        meas = statistics.median(r["measured"] for r in done) if done else None
        colds = [r["cold"] for r in rs if r["cold"] is not None]
        print(
            f"| {method} | {task} | {threads} | {len(done)} of {len(rs)} | {_fmt(meas)} | "
            f"{_fmt(med('recorded'), '.2f')} | "
            f"{_fmt(statistics.median(colds) if colds else None)} | "
            f"{_fmt(med('cold'), '.2f')} | {_fmt(med('warm'), '.2f')} |"
        )
    load = os.getloadavg()
    print(f"\nload average now {load[0]:.2f} (the runs' own contention is in their files, not here)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
