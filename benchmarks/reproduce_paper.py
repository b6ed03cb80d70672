"""Reproduce the paper's comparison on the synthetic dataset: ``vibench bench
experiments/synthetic.yaml`` (every method, each task it supports, ``quick`` preset, 5 seeds),
then the paper's tables by ``vibench table`` with 95% t-intervals and the comparison over seeds
of every method with its single-modality baseline and the trivial and physics references.

    python benchmarks/reproduce_paper.py [--out DIR] [--jobs N] [--only FIELD=VALUE,...]
                                         [--tables-only]
    python benchmarks/reproduce_paper.py --save DIR      # copy a bench's records into the repo
    python benchmarks/reproduce_paper.py --readme        # regenerate benchmarks/README.md's tables
    python benchmarks/reproduce_paper.py --check         # exit 1 if they are stale

The bench reuses finished runs and resumes interrupted ones, so the script can be stopped and
restarted; ``--only`` is the bench's (e.g. ``method=mmtm,task=rpr``, baselines included).
Writes ``DIR/tables/<task>-<metric>-vs-<baseline>.md`` and prints them.

The reproduction's records -- each run's ``results.json`` and ``config.json``, no checkpoints --
are committed under ``benchmarks/results/synthetic/`` (``--save``), with ``provenance.json``
(experiment file, code commit, command, wall time). The tables between the markers in
``benchmarks/README.md`` are generated from them (``--readme``); ``tests/test_benchmark_tables.py``
regenerates them and fails when the README differs.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENT = ROOT / "experiments" / "synthetic.yaml"
RECORDS = ROOT / "benchmarks" / "results" / "synthetic"
README = ROOT / "benchmarks" / "README.md"
BEGIN = (
    "<!-- reproduction tables: generated from benchmarks/results/synthetic by "
    "`python benchmarks/reproduce_paper.py --readme`; do not edit by hand -->"
)
END = "<!-- end of the generated reproduction tables -->"
#: The README's tables: (title, task, metric, statistic, {quantity: baselines compared with}).
README_TABLES = (
    (
        "apr: e_med,p [m] and e_med,q [deg] against PoseNet",
        "apr",
        "med",
        "median",
        {"position": ("posenet",), "orientation": ("posenet",)},
    ),
    (
        "apr: Δe_med,p [m] and Δe_med,q [deg] against PoseNet (the fusion methods' own relative heads)",
        "apr",
        "rel",
        "median",
        {"position": ("posenet",), "orientation": ("posenet",)},
    ),
    (
        "rpr: Δe_med,p [m] and Δe_med,q [deg] against IMUNet",
        "rpr",
        "rel",
        "median",
        {"position": ("imunet",), "orientation": ("imunet",)},
    ),
    (
        "rpr: the same against the references (FlowNet on Δp, gyroscope integration on Δq)",
        "rpr",
        "rel",
        "median",
        {"position": ("flownet",), "orientation": ("gyro-integration",)},
    ),
    (
        "rpr: ATE [m] (RMSE, SE(3)-aligned) against IMUNet and constant velocity",
        "rpr",
        "ate",
        "rmse",
        {"translation": ("imunet", "constant-velocity")},
    ),
)
#: What a row's label must say beside the method's name.
NOTES = {"bnn": "bnn (poses = ssf-bilstm's, by construction)"}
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


class DirtyRecords(Exception):
    """The runs of a bench came from code with uncommitted changes (or from unknown code)."""


def portable(value: Any, roots: dict[str, Path]) -> Any:
    """``value`` (JSON) with every absolute path under one of ``roots`` written relative to it
    (``.`` for the root itself), so that committed records hold no machine's paths."""
    if isinstance(value, dict):
        return {k: portable(v, roots) for k, v in value.items()}
    if isinstance(value, list):
        return [portable(v, roots) for v in value]
    if isinstance(value, str) and value.startswith("/"):
        for root in roots.values():
            try:
                return Path(value).relative_to(root).as_posix() or "."
            except ValueError:
                continue
    return value


def _commit_of(config: dict[str, Any]) -> dict[str, Any]:
    """{commit, dirty} of a run's config.json (``code.vibench``, else its ``git_commit``)."""
    code = (config.get("code") or {}).get("vibench") or {}
    if code.get("commit"):
        return {"commit": code["commit"], "dirty": code.get("dirty")}
    text = str(config.get("git_commit") or "")
    if not text:
        return {"commit": None, "dirty": None}
    return {"commit": text.removesuffix("-dirty"), "dirty": text.endswith("-dirty")}


def save_records(
    bench: Path, dest: Path = RECORDS, seconds: float | None = None, *, allow_dirty: bool = False
) -> int:
    """Copy each finished run's results.json and config.json of ``bench`` into ``dest`` (same
    relative paths; the old copy replaced), with provenance.json; returns the runs copied.

    Paths are written relative to the bench folder (``run``, ``estimate``, the run folders a
    fusion run started from) and to the dataset's data root (``reference``, ``data_root``), as
    provenance.json says. The runs must come from a clean commit (a worktree of it): code with
    uncommitted changes, or unknown code, raises :class:`DirtyRecords` unless ``allow_dirty``;
    provenance.json says which (``clean``, and ``code``: each commit with its dirty flag)."""
    bench = Path(bench).resolve()
    runs = sorted(p.parent for p in bench.rglob("results.json") if (p.parent / "config.json").exists())
    configs = {run: json.loads((run / "config.json").read_text()) for run in runs}
    code = sorted({json.dumps(_commit_of(c), sort_keys=True) for c in configs.values()}, key=str)
    commits = [json.loads(c) for c in code]
    clean = bool(commits) and all(c["commit"] and c["dirty"] is False for c in commits)
    if not clean and not allow_dirty:
        shown = ", ".join(f"{c['commit'] or 'unknown'}{'-dirty' if c['dirty'] else ''}" for c in commits)
        raise DirtyRecords(
            f"{bench}: the runs come from code with uncommitted changes or unknown code ({shown}); "
            "run the bench from a clean worktree (git worktree add ../wt HEAD; PYTHONPATH=../wt "
            "vibench bench ...), or pass --allow-dirty to commit them marked as such"
        )
    if dest.exists():
        shutil.rmtree(dest)
    for run in runs:
        target = dest / run.relative_to(bench)
        target.mkdir(parents=True)
        cfg = configs[run]
        roots = {"bench": bench}
        if cfg.get("data_root"):
            roots["data"] = Path(str(cfg["data_root"]))
        for name in ("results.json", "config.json"):
            data = json.loads((run / name).read_text()) if name == "results.json" else cfg
            (target / name).write_text(json.dumps(portable(data, roots), indent=2) + "\n")
    plan = json.loads((bench / "bench.json").read_text()) if (bench / "bench.json").exists() else {}
    provenance = {
        "experiment": str(EXPERIMENT.relative_to(ROOT)),
        "experiment_text": EXPERIMENT.read_text(),
        "code_commits": [f"{c['commit'] or '?'}{'-dirty' if c['dirty'] else ''}" for c in commits],
        "code": commits,
        "clean": clean,
        "paths": {
            "run, estimate, init_visual, init_imu": "relative to the bench folder (this folder)",
            "reference, data_root": "relative to the dataset's data root",
        },
        "command": "vibench bench experiments/synthetic.yaml --jobs 2",
        "runs": len(runs),
        "planned_runs": len(plan.get("runs", [])),
        "wall_seconds": seconds,
    }
    (dest / "provenance.json").write_text(json.dumps(provenance, indent=2) + "\n")
    return len(runs)


def _code_text(commit: str) -> str:
    """A commit of provenance.json's ``code_commits`` as the README says it."""
    sha = commit.removesuffix("-dirty")
    return sha[:10] + (" with uncommitted changes (dirty)" if commit.endswith("-dirty") else "")


def _label(table: Any, method: str) -> str:
    """The row's label as ``vibench table`` marks it (†, ‡), with the note it must carry."""
    from vibench.results.comparison import method_name
    from vibench.results.formats import method_label

    label, name = method_label(table, method), method_name(method)
    return label.replace(name, NOTES[name], 1) if name in NOTES else label


def readme_table(
    records: list[dict[str, Any]], task: str, metric: str, stat: str, baselines: dict[str, tuple[str, ...]]
) -> str:
    """One README table: per method, the average over test sequences (mean ± std over seeds
    [95% t-interval]) of each quantity, its gain over each baseline (Holm over the rows) and
    the seeds a gain that is not significant would need."""
    from vibench.results import comparison, formats
    from vibench.results.table import pivot

    recs = [r for r in records if r.get("task") == task and r.get("quantity") in baselines]
    table = pivot(recs, metric=metric, stat=stat, ci=95.0, average=True)
    avg = table.average
    comps = {
        (q, b): comparison.compare(table, b, level=95.0) for q, bases in baselines.items() for b in bases
    }
    best, worst = formats.table_marks(table, 4)
    header = ["method", "seeds"]
    for q, bases in baselines.items():
        header.append(f"{q}: mean ± std [95% CI]")
        for b in bases:
            header += [f"vs {b}", "seeds needed"]
    lines = ["| " + " | ".join(header) + " |", "|:---|" + "|".join(["---:"] * (len(header) - 1)) + "|"]
    for m in sorted(table.method_labels):
        seeds = max((table.cell(m, avg, q).n for q in baselines), default=0)
        cells = [formats.md_escape(_label(table, m)), str(seeds)]
        for q, bases in baselines.items():
            text = formats.cell_text(table.cell(m, avg, q), table.aggregate, 4, table.ci)
            key = (m, avg, q)
            cells.append(f"**{text}**" if key in best else f"_{text}_" if key in worst else text)
            for b in bases:
                comp = comps[(q, b)]
                if m == comp.baseline:
                    cells += ["1 (baseline)", ""]
                    continue
                r = comp.results[(m, q)]
                cells += [comparison.gain_text(r, 2), comparison.needed_text(r)]
        lines.append("| " + " | ".join(cells) + " |")
    note = formats.undefined_note(table)  # why a row has no number (e.g. zero motion's ATE)
    return "\n".join(lines) + "\n" + (f"\n{formats.md_escape(note)}\n" if note else "")


def readme_tables(records_dir: Path = RECORDS) -> str:
    """Every README table, with its heading and the line that says where it comes from."""
    from vibench.results import collect_records

    records = collect_records([records_dir])
    prov = json.loads((records_dir / "provenance.json").read_text())
    parts = [
        BEGIN,
        "",
        f"From {prov['runs']} runs' records in `benchmarks/results/synthetic/` (experiment "
        f"`{prov['experiment']}`, code {', '.join(map(_code_text, prov['code_commits']))}). "
        "Every number is on the test split; each row's mean ± std is over its seeds of the "
        'mean over the two test sequences, with its 95 % t-interval; "vs B" is the gain '
        "over B (> 1: better) with its 95 % t-interval, paired where the method started from "
        "B's runs of the same seeds, else Welch; n.s.: not significant after Holm's "
        "correction over the rows of that column; seeds needed: per method, to detect the "
        "observed gain with 80 % power at its per-seed spread.",
        "",
    ]
    for title, task, metric, stat, baselines in README_TABLES:
        parts += [f"### {title}", "", readme_table(records, task, metric, stat, baselines)]
    return "\n".join(parts).rstrip() + "\n" + END + "\n"


def readme_with_tables(text: str, tables: str) -> str:
    """``text`` (the README) with the block between the markers replaced by ``tables``."""
    start, end = text.index(BEGIN), text.index(END) + len(END) + 1
    return text[:start] + tables + text[end:]


def stale(readme: Path = README, records_dir: Path = RECORDS) -> bool:
    """Whether ``readme``'s generated block differs from what the records give."""
    text = readme.read_text(encoding="utf-8")
    return readme_with_tables(text, readme_tables(records_dir)) != text


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/bench/synthetic"))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--only", action="append", default=[])
    ap.add_argument("--tables-only", action="store_true", help="only render existing results")
    ap.add_argument(
        "--save",
        type=Path,
        metavar="BENCH",
        help="copy BENCH's records into benchmarks/results/synthetic and stop",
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
        help="regenerate benchmarks/README.md's tables from the committed records",
    )
    ap.add_argument(
        "--check",
        action="store_true",
        help="exit 1 when benchmarks/README.md's tables are not the generated ones",
    )
    args = ap.parse_args()
    if args.save:
        try:
            saved = save_records(args.save, seconds=args.wall, allow_dirty=args.allow_dirty)
        except DirtyRecords as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
        print(f"saved {saved} runs' records to {RECORDS}")
        return 0
    if args.readme or args.check:
        if args.check:
            if stale():
                print(
                    "benchmarks/README.md: the reproduction tables are stale; run "
                    "python benchmarks/reproduce_paper.py --readme",
                    file=sys.stderr,
                )
                return 1
            return 0
        text = README.read_text(encoding="utf-8")
        README.write_text(readme_with_tables(text, readme_tables()), encoding="utf-8")
        print(f"wrote {README}")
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
