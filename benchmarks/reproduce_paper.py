"""Reproduce the paper's comparison on the synthetic dataset: every method for each task it
supports, with the ``quick`` preset, and the paper-style tables rendered by ``vibench table``.

    python benchmarks/reproduce_paper.py [--out DIR] [--methods a,b,...] [--tasks apr,rpr]
                                         [--first m:task,...] [--tables-only]

Runs go to --out (default runs/reproduce); finished runs are reused, interrupted ones resumed, so
the script can be stopped and restarted. Third-party methods take part when installed (e.g.
``pip install -e plugins/vibench-xattn``). Writes ``DIR/tables/{apr,rpr}-{metric}.md`` with
``vibench table`` and prints them, then a summary of the honesty checks: every method against the
trivial references (mean pose for apr; zero motion, constant velocity and the gyro-integration
physics reference for rpr), and every
fusion method against its single-modality baselines (PoseNet for apr; IMUNet and FlowNet for rpr).
Numbers are means over the two test sequences. The fusion methods start from the trained
baselines of the same reproduction (``--set init_visual=... init_imu=...``), as the paper's start
from pretrained single-modality networks, and fine-tune with their quick preset.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from vibench import registry
from vibench.engine.quickstart import baseline_init_sets, run_quickstart

REFERENCES = {"apr": ("mean-pose",), "rpr": ("zero-motion", "constant-velocity", "gyro-integration")}
SINGLE_MODALITY = {"apr": ("posenet",), "rpr": ("imunet", "flownet")}
#: Runs that go first: the fusion methods start from the baselines.
FIRST = (*REFERENCES["apr"], *REFERENCES["rpr"], "posenet", "imunet", "flownet")
#: (metric, stat, quantity, label) of the paper's tables; the first is the main error.
#: How many of a task's first columns get honesty checks: rpr checks Δq too (gyro-integration's
#: Δq is the physics to beat; its Δp is constant velocity's).
HONESTY_COLUMNS = {"apr": 1, "rpr": 2}
COLUMNS = {
    "apr": (("med", "median", "position", "e_med,p [m]"), ("med", "median", "orientation", "e_med,q [deg]"),
            ("rel", "median", "position", "Δe_med,p [m]"), ("rel", "median", "orientation", "Δe_med,q [deg]")),
    "rpr": (("rel", "median", "position", "Δe_med,p [m]"), ("rel", "median", "orientation", "Δe_med,q [deg]"),
            ("ate", "rmse", "translation", "ATE [m]")),
}


#: The references and baselines a task's table needs (the fusion methods start from the baselines).
NEEDS = {"apr": ("mean-pose", "posenet", "imunet"),
         "rpr": (*REFERENCES["rpr"], "imunet", "flownet")}


def plan(selected: list[str] | None, tasks: tuple[str, ...] = ("apr", "rpr")
         ) -> tuple[tuple[str, str], ...]:
    """References and baselines first, then the fusion methods, then third-party methods; only
    the ``tasks`` given (and the baselines they start from)."""
    needed = {n for t in tasks for n in NEEDS[t]}
    specs = registry.methods().specs()
    names = [*FIRST, *(s.name for s in specs if s.name not in FIRST)]
    by_name = {s.name: s for s in specs}
    out = []
    for name in names:
        if name not in by_name or (selected and name not in selected):
            continue
        for task in by_name[name].extra["tasks"]:
            if task in tasks or (name in FIRST and name in needed):
                out.append((name, task))
    # baselines first (the fusion methods start from them), then the cheaper runs: rpr before apr
    # (an apr tuple is several GoogLeNet passes), one-step tuples before BiLSTM tuples
    def cost(entry: tuple[str, str]) -> tuple[int, int, int]:
        name, task = entry
        if name in FIRST:
            return (0, FIRST.index(name), 0)
        cls = by_name[name].load()
        return (1, task == "apr", bool(getattr(cls, "bilstm", False) or getattr(cls, "steps", 0)))

    return tuple(sorted(out, key=cost))


def value(records, method, task, metric, stat, quantity) -> float:
    vals = [r[stat] for r in records if r["method"] == method and r.get("task") == task
            and r["metric"] == metric and r["quantity"] == quantity and r[stat] is not None]
    return statistics.mean(vals) if vals else float("nan")


def render_tables(out: Path, runs: Path) -> list[Path]:
    """``vibench table`` over the runs of each task: one table per metric of the paper."""
    written = []
    tables = out / "tables"
    tables.mkdir(parents=True, exist_ok=True)
    for task in ("apr", "rpr"):
        folder = runs / "synthetic" / "default" / task
        if not folder.exists():
            continue
        for metric, stat in {(c[0], c[1]) for c in COLUMNS[task]}:
            path = tables / f"{task}-{metric}.md"
            cmd = ["vibench", "table", str(folder), "--metric", metric, "--stat", stat,
                   "--rows", "method", "--cols", "sequence", "--decimals", "4", "--out", str(path),
                   "--caption", f"{task.upper()} on the synthetic test split (quick preset)."]
            subprocess.run(cmd, check=True)
            written.append(path)
    return sorted(written)


def summary(records) -> list[str]:
    lines = []
    for task, cols in COLUMNS.items():
        methods = sorted({r["method"] for r in records if r.get("task") == task})
        if not methods:
            continue
        lines += [f"\n### {task}: all columns (mean of the test sequences)\n",
                  "| method | " + " | ".join(c[3] for c in cols) + " |",
                  "|---|" + "---:|" * len(cols)]
        for m in methods:
            lines.append(f"| {m} | " + " | ".join(f"{value(records, m, task, *c[:3]):.4f}"
                                                 for c in cols) + " |")
        for metric, stat, quantity, label in cols[:HONESTY_COLUMNS[task]]:
            lines += honesty(records, task, methods, metric, stat, quantity, label)
    return lines


def honesty(records, task, methods, metric, stat, quantity, label) -> list[str]:
    """Every method against the references and the single-modality baselines on one column."""
    lines = [f"\n### {task}: honesty checks on {label}\n",
             "| method | value | " + " | ".join(f"{r} / method" for r in REFERENCES[task])
             + " | " + " | ".join(f"vs {b}" for b in SINGLE_MODALITY[task]) + " | verdict |",
             "|---|---:|" + "---:|" * (len(REFERENCES[task]) + len(SINGLE_MODALITY[task])) + "---|"]
    for m in methods:
        if m in REFERENCES[task]:
            continue
        mine = value(records, m, task, metric, stat, quantity)
        refs = [value(records, r, task, metric, stat, quantity) / mine for r in REFERENCES[task]]
        base = [value(records, b, task, metric, stat, quantity) for b in SINGLE_MODALITY[task]]
        beats_refs = all(x >= 2 for x in refs)
        worse_than_all = m not in SINGLE_MODALITY[task] and all(mine > b for b in base)
        verdict = ("beats the references >= 2x" if beats_refs else "below 2x of a reference")
        if worse_than_all:
            verdict += "; worse than every single-modality baseline"
        lines.append(f"| {m} | {mine:.4f} | " + " | ".join(f"{x:.2f}x" for x in refs) + " | "
                     + " | ".join(f"{b / mine:.2f}x" for b in base) + f" | {verdict} |")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/reproduce"))
    ap.add_argument("--methods", help="comma-separated subset (default: every registered method)")
    ap.add_argument("--tables-only", action="store_true", help="only render existing results")
    ap.add_argument("--first", default="", help="comma-separated method:task runs to do first")
    ap.add_argument("--tasks", default="apr,rpr",
                    help="comma-separated tasks to run (with the baselines they need)")
    args = ap.parse_args()
    selected = args.methods.split(",") if args.methods else None
    tasks = tuple(t for t in args.tasks.split(",") if t)
    if not tasks or set(tasks) - set(NEEDS):
        ap.error(f"--tasks: a comma-separated subset of {', '.join(NEEDS)}")
    t0 = time.perf_counter()
    the_plan = plan(selected, tasks)
    first = [tuple(x.split(":", 1)) for x in args.first.split(",") if x]
    the_plan = tuple(sorted(the_plan, key=lambda e: e not in first and e[0] not in FIRST))
    runs = args.out / "runs"
    if args.tables_only:
        records = []
        for f in sorted(runs.rglob("results.json")):
            records += json.loads(f.read_text())["records"]
    else:
        print("plan: " + ", ".join(f"{m} ({t})" for m, t in the_plan), file=sys.stderr)
        records = run_quickstart(runs, plan=the_plan, quiet=True, sets=baseline_init_sets(runs),
                                 log=lambda s: print(s, file=sys.stderr, flush=True))
    for path in render_tables(args.out, runs):
        print(f"\n#### {path.name}\n")
        print(path.read_text())
    print("\n".join(summary(records)))
    import torch

    print(f"\nmachine: {os.cpu_count()} CPUs, torch {torch.__version__} "
          f"({torch.get_num_threads()} threads); {len(the_plan)} runs; "
          f"total {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
