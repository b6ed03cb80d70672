"""Reproduce the paper's comparison on the synthetic dataset: ``vibench bench
experiments/synthetic.yaml`` (every method, each task it supports, ``quick`` preset, 5 seeds),
then the paper's tables by ``vibench table`` with 95% t-intervals and the comparison over seeds
of every method with its single-modality baseline and the trivial and physics references; and
the commands that keep benchmarks/README.md's accuracy tables the committed records' own.

    python benchmarks/reproduce_paper.py [--out DIR] [--jobs N] [--only FIELD=VALUE,...]
                                         [--tables-only]
    python benchmarks/reproduce_paper.py --save EXPERIMENT --from BENCH_DIR [--wall S] [--allow-dirty]
    python benchmarks/reproduce_paper.py --readme        # regenerate every generated block
    python benchmarks/reproduce_paper.py --check         # exit 1 if one is stale or prose differs

The bench reuses finished runs and resumes interrupted ones, so the script can be stopped and
restarted; ``--only`` is the bench's (e.g. ``method=mmtm,task=rpr``, baselines included).
Writes ``DIR/tables/<task>-<metric>-vs-<baseline>.md`` and prints them.

``--save`` copies a finished bench folder of any experiment (``experiments/EXPERIMENT.yaml``)
into ``benchmarks/results/EXPERIMENT/`` -- each run's ``results*.json``, ``config.json``,
``metrics.csv`` and gate counts, no checkpoints, paths relative, with ``provenance.json``; it
refuses runs of code with uncommitted changes unless ``--allow-dirty`` (:mod:`readme_records`).
``--readme`` regenerates every block of benchmarks/README.md that :mod:`readme_specs` lists
from those records (a block whose records are absent stays pending, its hand-copied text
kept); ``tests/test_benchmark_tables.py`` regenerates them and fails when the README differs
or when a number in a generated section's prose is none of the generated ones.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import readme_blocks as blocks
import readme_prose as prose_check
import readme_records as records
import readme_specs as specs

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENT = ROOT / "experiments" / "synthetic.yaml"
#: (metric, stat) of the paper's tables per task, and the methods each table compares with
TABLES = {"apr": (("med", "median"), ("rel", "median")), "rpr": (("rel", "median"), ("ate", "rmse"))}
BASELINES = {
    "apr": ("posenet", "mean-pose"),
    "rpr": ("imunet", "flownet", "constant-velocity", "gyro-integration", "gyro-calibrated"),
}


def vibench(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vibench", *args])


def render_tables(out: Path) -> list[Path]:
    written = []
    tables = out / "tables"
    for task, metrics in TABLES.items():
        for metric, stat in metrics:
            for baseline in BASELINES[task]:
                path = tables / f"{task}-{metric}-vs-{baseline}.md"
                done = vibench(
                    "table",
                    str(out),
                    "--only",
                    f"task={task}",
                    "--metric",
                    metric,
                    "--stat",
                    stat,
                    "--ci",
                    "95",
                    "--baseline",
                    baseline,
                    "--p-values",
                    "--decimals",
                    "4",
                    "--out",
                    str(path),
                    "--caption",
                    f"{task.upper()} on the synthetic test split (quick preset).",
                )
                if done.returncode == 0:
                    written.append(path)
    return written


def problems(readme: Path = blocks.README, results_root: Path = records.RESULTS) -> list[str]:
    """Why benchmarks/README.md is not what the committed records give: stale blocks, and
    numbers of a generated section's prose that are not the generated ones (none: it is)."""
    text = readme.read_text(encoding="utf-8")
    out = [
        f"block '{name}' is not what benchmarks/results/{specs.block(name).records} gives"
        for name in blocks.stale_blocks(text, specs.BLOCKS, results_root)
    ]
    for prose in specs.PROSE:
        mine = [specs.block(n) for n in prose.blocks]
        if not all(b.present(results_root) for b in mine):
            continue  # pending: the prose is checked once the records are committed
        contexts = {b.records: blocks.Context(b.records, results_root) for b in mine}
        generated = "".join(blocks.generate(b, results_root, contexts[b.records]) for b in mine)
        names = set().union(*(c.names for c in contexts.values()))
        out += prose_check.prose_problems(text, prose, specs.BLOCKS, generated, names)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/bench/synthetic"))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--only", action="append", default=[])
    ap.add_argument("--tables-only", action="store_true", help="only render existing results")
    ap.add_argument(
        "--save",
        metavar="EXPERIMENT",
        help="copy the records of a finished bench of experiments/EXPERIMENT.yaml (--from) into "
        "benchmarks/results/EXPERIMENT and stop",
    )
    ap.add_argument(
        "--from", dest="bench", type=Path, metavar="BENCH_DIR", help="with --save: the bench folder"
    )
    ap.add_argument("--wall", type=float, help="with --save: the grid's wall time in seconds")
    ap.add_argument(
        "--allow-dirty",
        action="store_true",
        help="with --save: copy records of code with uncommitted changes (provenance says so)",
    )
    ap.add_argument(
        "--readme",
        action="store_true",
        help="regenerate benchmarks/README.md's generated blocks from the committed records",
    )
    ap.add_argument(
        "--check",
        action="store_true",
        help="exit 1 when a generated block is stale or a generated section's prose quotes other numbers",
    )
    args = ap.parse_args()
    if args.save:
        if args.bench is None:
            ap.error("--save EXPERIMENT needs --from BENCH_DIR (the bench folder of that experiment)")
        try:
            saved = records.save_records(
                args.save, args.bench, seconds=args.wall, allow_dirty=args.allow_dirty
            )
        except (records.DirtyRecords, records.NotABench) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
        print(f"saved {saved} runs' records to {records.RESULTS / args.save}")
        return 0
    if args.check:
        found = problems()
        for line in found:
            print(f"benchmarks/README.md: {line}", file=sys.stderr)
        if found:
            print("run python benchmarks/reproduce_paper.py --readme, then fix the prose", file=sys.stderr)
        return 1 if found else 0
    if args.readme:
        text = blocks.README.read_text(encoding="utf-8")
        blocks.README.write_text(blocks.regenerated(text, specs.BLOCKS), encoding="utf-8")
        pending = [b.name for b in specs.BLOCKS if not b.present()]
        print(
            f"wrote {blocks.README}"
            + (f" (pending, records absent: {', '.join(pending)})" if pending else "")
        )
        return 0
    t0 = time.perf_counter()
    if not args.tables_only:
        only = [x for item in args.only for x in ("--only", item)]
        run = vibench("bench", str(EXPERIMENT), "--out", str(args.out), "--jobs", str(args.jobs), *only)
        if run.returncode not in (0, 1):  # 1: some runs failed, the others are still tabulated
            return run.returncode
    for path in render_tables(args.out):
        print(f"\n#### {path.name}\n")
        print(path.read_text())
    print(f"total {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
