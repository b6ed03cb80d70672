"""``vibench quickstart``: the synthetic dataset, the baselines and trivial references trained with
the ``quick`` preset, and paper-style tables of their test results."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from vibench.engine.session import RunRequest

#: (method, task) in the order they run; trivial references first (seconds each).
PLAN: tuple[tuple[str, str], ...] = (
    ("mean-pose", "apr"),
    ("zero-motion", "rpr"),
    ("constant-velocity", "rpr"),
    ("gyro-integration", "rpr"),
    ("posenet", "apr"),
    ("imunet", "rpr"),
    ("flownet", "rpr"),
)

#: ``vibench quickstart --fusion`` adds these (about 2 more minutes), fine-tuned from the baselines.
FUSION_PLAN: tuple[tuple[str, str], ...] = (("ssf", "apr"), ("concat", "rpr"))


def baseline_init_sets(out: Path, seed: int = 0) -> Callable[[str, str], list[str]]:
    """``--set`` values that start a fusion method from the trained baselines under ``out`` (the
    paper starts from pretrained single-modality networks): the visual encoder from PoseNet (apr)
    or FlowNet (rpr), the IMU encoder from IMUNet. Methods without ``init_visual``/``init_imu``
    options get none."""
    from vibench import registry

    base = Path(out) / "synthetic" / "default"

    def sets(method: str, task: str) -> list[str]:
        options = getattr(registry.methods().get(method).load(), "options", {})
        found = []
        if "init_visual" in options:
            visual = "posenet" if task == "apr" else "flownet"
            found.append(f"init_visual={base / task / visual / f'seed-{seed}'}")
        if "init_imu" in options:
            found.append(f"init_imu={base / 'rpr' / 'imunet' / f'seed-{seed}'}")
        return found

    return sets


#: The paper's tables: APR reports e_med,p/q and Δe_med,p/q; RPR Δe_med,p/q and the ATE.
TABLES = {"apr": (("med", "median"), ("rel", "median")),
          "rpr": (("rel", "median"), ("ate", "rmse"), ("atle", "rmse"))}


def run_quickstart(out: Path, *, methods: list[str] | None = None, seed: int = 0,
                   device: str = "auto", quiet: bool = False,
                   progress_factory: Callable[[str], Any] | None = None,
                   log: Callable[[str], None] = print,
                   plan: tuple[tuple[str, str], ...] = PLAN,
                   sets: Callable[[str, str], list[str]] | None = None) -> list[dict[str, Any]]:
    """Train and score every (method, task) of ``plan`` on the synthetic dataset with the quick
    preset (``sets(method, task)``: extra ``--set`` values of a run); runs that already have
    results are reused, interrupted ones resumed."""
    from vibench.data.loaders import open_dataset
    from vibench.engine.train import train

    names = [m for m, _ in plan]
    for name in methods or ():
        if name not in names:
            from vibench.errors import UnknownNameError

            raise UnknownNameError("quickstart method", name, names)
    plan = tuple((m, t) for m, t in plan if methods is None or m in methods)
    loader = open_dataset("synthetic")
    loader.prepare()
    records: list[dict[str, Any]] = []
    for method, task in plan:
        req = RunRequest(method=method, dataset="synthetic", task=task, preset="quick", seed=seed,
                         device=device, out=out, quiet=quiet,
                         sets=sets(method, task) if sets else None)
        from vibench.engine.session import open_session

        run = open_session(req).run
        if run.results_file.exists():
            log(f"{method}: reusing {run.results_file}")
            records += json.loads(run.results_file.read_text())["records"]
            continue
        req.resume = run.checkpoint("last").exists()
        t0 = time.perf_counter()
        progress = progress_factory(method) if progress_factory else None
        result = train(req, progress=progress)
        if result.interrupted:
            raise KeyboardInterrupt
        log(f"{method} ({task}): {time.perf_counter() - t0:.0f} s, best epoch {result.best_epoch}")
        records += result.records
    return records


def tables(records: list[dict[str, Any]], fmt: str = "markdown") -> str:
    """Paper-style tables of quickstart records, one per task and metric."""
    from vibench import results as tab

    parts = []
    for task, metrics in TABLES.items():
        recs = [r for r in records if r.get("task") == task]
        if not recs:
            continue
        for metric, stat in metrics:
            if not any(r["metric"] == metric for r in recs):
                continue
            table = tab.pivot(recs, rows="method", cols="sequence", metric=metric, stat=stat)
            parts.append(f"**{task.upper()}: {metric}**\n\n" + tab.render(table, fmt=fmt))
    return "\n".join(parts)
