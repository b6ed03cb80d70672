"""Committed records: a finished bench folder copied into ``benchmarks/results/<experiment>/``
(``python benchmarks/reproduce_paper.py --save EXPERIMENT --from BENCH_DIR``), and read back by
the generator of benchmarks/README.md's tables (:mod:`readme_blocks`).

What is kept of each run folder: ``results.json`` and every ``results.corrupt-*.json`` (the
records ``vibench table`` reads), ``config.json`` (what made them), ``metrics.csv`` (the
validation errors of each epoch, which model selection used) and, where the predictions were
made with the gates recorded, ``gates.summary.json`` (the gate counts of
:mod:`vibench.plot.gate_counts`, per module, of this run): no checkpoints, no predictions.
Every absolute path is written relative to the bench folder or to the dataset's data root, and
``provenance.json`` says which code made the runs: a clean commit, or not (refused unless
``allow_dirty``).
"""

from __future__ import annotations

import csv
import json
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
#: where the committed records live: one folder per experiment name
RESULTS = ROOT / "benchmarks" / "results"
EXPERIMENTS = ROOT / "experiments"
PROVENANCE = "provenance.json"
GATES = "gates.summary.json"
#: the files of a run folder that are kept (besides results.corrupt-*.json)
KEPT = ("results.json", "config.json", "metrics.csv")


class DirtyRecords(Exception):
    """The runs of a bench came from code with uncommitted changes (or from unknown code)."""


class NotABench(Exception):
    """The folder is not a finished bench of the experiment named."""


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


def commit_of(config: dict[str, Any]) -> dict[str, Any]:
    """{commit, dirty} of a run's config.json (``code.vibench``, else its ``git_commit``)."""
    code = (config.get("code") or {}).get("vibench") or {}
    if code.get("commit"):
        return {"commit": code["commit"], "dirty": code.get("dirty")}
    text = str(config.get("git_commit") or "")
    if not text:
        return {"commit": None, "dirty": None}
    return {"commit": text.removesuffix("-dirty"), "dirty": text.endswith("-dirty")}


def code_text(commit: str) -> str:
    """A commit of provenance.json's ``code_commits`` as the README says it."""
    sha = commit.removesuffix("-dirty")
    return sha[:10] + (" with uncommitted changes (dirty)" if commit.endswith("-dirty") else "")


def run_folders(root: Path) -> list[Path]:
    """The finished run folders under ``root`` (results.json beside config.json), sorted;
    hidden folders (a stale run's old files, ``.stale-<n>/``) left out."""
    root = Path(root)
    return sorted(
        p.parent
        for p in root.rglob("results.json")
        if (p.parent / "config.json").exists()
        and not any(part.startswith(".") for part in p.parent.relative_to(root).parts)
    )


def _included(experiment_file: Path) -> dict[str, str]:
    """The text of every file an experiment file includes (and they include), by name."""
    import yaml

    out: dict[str, str] = {}
    if not experiment_file.exists():
        return out
    for name in (yaml.safe_load(experiment_file.read_text()) or {}).get("include") or []:
        path = experiment_file.parent / name
        if path.exists() and name not in out:
            out[name] = path.read_text()
            out.update(_included(path))
    return out


def _gate_summary(run: Path) -> dict[str, list[dict[str, Any]]] | None:
    """Per gated module, this run's gate counts (:func:`vibench.plot.gate_counts.gate_counts`
    of the run alone); None where no gates were recorded."""
    if not any(run.glob("predictions/**/*.gates.npz")):
        return None
    from vibench.plot.gate_counts import gate_counts
    from vibench.plot.inputs import module_of, open_run, run_gates

    opened = open_run(run)
    modules = sorted({module_of(name) for g in run_gates(opened) for name in g.gates})
    return {m: [asdict(c) for c in gate_counts([opened], m)] for m in modules}


def save_records(
    name: str,
    bench: Path,
    dest: Path | None = None,
    *,
    experiment_file: Path | None = None,
    seconds: float | None = None,
    allow_dirty: bool = False,
    planned_only: bool = True,
) -> int:
    """Copy the kept files of each finished run of ``bench`` (a folder of ``vibench bench``
    of experiment ``name``) into ``dest`` (default ``benchmarks/results/<name>``; same relative
    paths, the old copy replaced), with provenance.json; returns the runs copied.

    Paths are written relative to the bench folder (``run``, ``estimate``, the run folders a
    fusion run started from) and to the dataset's data root (``reference``, ``data_root``), as
    provenance.json says. The runs must come from a clean commit (a worktree of it): code with
    uncommitted changes, or unknown code, raises :class:`DirtyRecords` unless ``allow_dirty``;
    provenance.json says which (``clean``, and ``code``: each commit with its dirty flag).

    Only the runs the experiment file plans now are kept (``planned_only``): a bench folder
    keeps the finished runs of every configuration it ever ran (a folder per configuration
    hash), and a run of an older setting is not one of this experiment's; provenance.json
    lists those left out."""
    bench = Path(bench).resolve()
    dest = RESULTS / name if dest is None else Path(dest)
    experiment_file = EXPERIMENTS / f"{name}.yaml" if experiment_file is None else Path(experiment_file)
    if not bench.is_dir():
        raise NotABench(f"{bench}: no such folder")
    plan_file = bench / "bench.json"
    plan = json.loads(plan_file.read_text()) if plan_file.exists() else {}
    if plan.get("name", name) != name:
        raise NotABench(f"{bench}: a bench of experiment '{plan['name']}', not '{name}'")
    runs = run_folders(bench)
    left_out: list[Path] = []
    planned: set[Path] | None = None
    if planned_only and runs:
        from vibench.bench.experiment import load_experiment
        from vibench.bench.plan import expand

        planned = {Path(r.path).resolve() for r in expand(load_experiment(experiment_file), bench)}
        left_out = [r for r in runs if r not in planned]
        runs = [r for r in runs if r in planned]
    if not runs:
        raise NotABench(
            f"{bench}: no finished run (results.json beside config.json) of {experiment_file.name}"
        )
    configs = {run: json.loads((run / "config.json").read_text()) for run in runs}
    code = sorted({json.dumps(commit_of(c), sort_keys=True) for c in configs.values()}, key=str)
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
        if cfg.get("datasets_file"):  # a datasets file of one's own (VIBENCH_DATASETS): its name
            roots["datasets"] = Path(str(cfg["datasets_file"])).parent
        for path in sorted(run.glob("results.corrupt-*.json")) + [run / "results.json"]:
            data = json.loads(path.read_text())
            (target / path.name).write_text(json.dumps(portable(data, roots), indent=2) + "\n")
        (target / "config.json").write_text(json.dumps(portable(cfg, roots), indent=2) + "\n")
        if (run / "metrics.csv").exists():
            shutil.copyfile(run / "metrics.csv", target / "metrics.csv")
        gates = _gate_summary(run)
        if gates is not None:
            (target / GATES).write_text(json.dumps(gates, indent=2) + "\n")
    try:
        shown_file = experiment_file.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        shown_file = experiment_file.name
    provenance = {
        "experiment": shown_file,
        "experiment_text": experiment_file.read_text() if experiment_file.exists() else None,
        "included": _included(experiment_file),
        "code_commits": [f"{c['commit'] or '?'}{'-dirty' if c['dirty'] else ''}" for c in commits],
        "code": commits,
        "clean": clean,
        "paths": {
            "run, estimate, init_visual, init_imu": "relative to the bench folder (this folder)",
            "reference, data_root": "relative to the dataset's data root",
            "datasets_file": "its file name (a datasets file given by VIBENCH_DATASETS)",
        },
        "kept": "results*.json, config.json, metrics.csv and gates.summary.json of each run",
        "command": f"vibench bench {shown_file} --jobs {plan.get('jobs', 1)}",
        "runs": len(runs),
        "planned_runs": len(planned) if planned is not None else len(plan.get("runs", [])),
        "left_out": [r.relative_to(bench).as_posix() for r in left_out],
        "wall_seconds": seconds,
    }
    (dest / PROVENANCE).write_text(json.dumps(provenance, indent=2) + "\n")
    return len(runs)


# ----------------------------------------------------------------------------- reading back


@dataclass(frozen=True)
class SavedRun:
    """One run folder of committed records, as the generator reads it."""

    path: Path
    config: dict[str, Any]
    results: dict[str, Any]  # results.json: the run's selection and its clean test records
    metrics: list[dict[str, str]]  # metrics.csv's rows (none where it was not kept)
    gates: dict[str, list[dict[str, Any]]] | None

    @property
    def method(self) -> str:
        return str(self.config.get("method"))

    @property
    def variant(self) -> str:
        return str(self.config.get("variant") or "")

    @property
    def seed(self) -> int | None:
        seed = self.config.get("seed")
        return None if seed is None else int(seed)

    @property
    def selected_row(self) -> dict[str, str] | None:
        """The metrics.csv row of the epoch model selection kept (``best_epoch``)."""
        best = self.results.get("best_epoch")
        rows = [r for r in self.metrics if best is not None and r.get("epoch") == str(best)]
        return rows[0] if rows else None

    def test_value(self, metric: str, quantity: str, stat: str = "median") -> float:
        """The mean over the test sequences of one clean test statistic."""
        values = [
            float(r[stat])
            for r in self.results.get("records", [])
            if r.get("metric") == metric and r.get("quantity") == quantity and not r.get("corruption")
        ]
        return sum(values) / len(values) if values else float("nan")


def saved_runs(records_dir: Path) -> list[SavedRun]:
    """Every run of a committed records folder, sorted by path."""
    out = []
    for run in run_folders(records_dir):
        metrics_file = run / "metrics.csv"
        metrics = list(csv.DictReader(metrics_file.open())) if metrics_file.exists() else []
        gates_file = run / GATES
        out.append(
            SavedRun(
                run,
                json.loads((run / "config.json").read_text()),
                json.loads((run / "results.json").read_text()),
                metrics,
                json.loads(gates_file.read_text()) if gates_file.exists() else None,
            )
        )
    return out
