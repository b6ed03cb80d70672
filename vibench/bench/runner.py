"""Run a planned bench: skip what is done, isolate failures, run the rest in dependency order.

- A run that is done (:func:`vibench.bench.state.is_done`) is not run again: re-running a
  finished bench does no training.
- A failed run is recorded in its folder and the grid goes on; runs that start from it are
  skipped ("blocked"). Without ``retry_failed`` a run that failed before is left as it is.
- Ctrl-C is passed on to the children, which save ``checkpoints/last.pt`` and stop; the next bench
  resumes them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vibench.bench import state
from vibench.bench.plan import Run
from vibench.engine.threads import cores


class BenchInterrupted(Exception):
    """Ctrl-C: the children stopped after saving their last epoch."""


@dataclass
class Summary:
    done: list[str] = field(default_factory=list)  # keys done by this call
    reused: list[str] = field(default_factory=list)  # keys done before
    failed: list[dict[str, Any]] = field(default_factory=list)  # outcomes (this call or before)
    blocked: list[dict[str, Any]] = field(default_factory=list)
    seconds: float = 0.0


def plan_payload(experiment: Any, runs: list[Run], **extra: Any) -> dict[str, Any]:
    return {
        "experiment": str(experiment.path),
        "name": experiment.name,
        "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        **extra,
        "runs": [r.as_dict() for r in runs],
    }


def initial_states(runs: list[Run], retry_failed: bool) -> dict[str, str]:
    """done | failed | blocked | queued of every run before the bench starts."""
    out: dict[str, str] = {}
    for run in runs:
        if state.is_done(run.path, run.config_hash, run.seed, run.corruptions, run.record_gates):
            out[run.key] = "done"
        elif state.failure(run.path) is not None and not retry_failed:
            out[run.key] = "failed"
        elif any(out.get(d) in ("failed", "blocked") for d in run.deps):
            out[run.key] = "blocked"
        else:
            out[run.key] = "queued"
    return out


def run_bench(
    runs: list[Run], executor: Any, *, threads: int, retry_failed: bool = False, progress: Any = None
) -> Summary:
    from vibench.bench.progress import BenchProgress

    t0 = time.time()
    statuses = initial_states(runs, retry_failed)
    summary = Summary()
    for run in runs:
        s = statuses[run.key]
        if s == "done":
            summary.reused.append(run.key)
        elif s == "failed":
            summary.failed.append(
                {"key": run.key, "status": "failed", **(state.failure(run.path) or {}), "before": True}
            )
        elif s == "blocked":
            summary.blocked.append(
                {
                    "key": run.key,
                    "status": "blocked",
                    "reason": "a baseline failed before (`retry_failed` retries it)",
                }
            )
    jobs = [{**run.as_dict(), "threads": threads} for run in runs if statuses[run.key] == "queued"]
    progress = progress or BenchProgress([r.as_dict() for r in runs], statuses, executor_slots(executor))
    if not jobs:
        summary.seconds = time.time() - t0
        return summary
    executor.submit_all(jobs, {k: s for k, s in statuses.items() if s != "queued"})
    progress.start()
    interrupted = False
    try:
        while executor.busy:
            outcomes, started = executor.poll(0.5)
            for key in started:
                progress.began(key)
            for outcome in outcomes:
                _record(summary, outcome)
                progress.finished(outcome)
            progress.refresh()
    except KeyboardInterrupt:
        interrupted = True
        executor.interrupt()
    finally:
        try:
            for outcome in executor.close():
                _record(summary, outcome)
                progress.finished(outcome)
        except KeyboardInterrupt:
            interrupted = True
        progress.stop()
    summary.seconds = time.time() - t0
    if interrupted:
        raise BenchInterrupted()
    return summary


def executor_slots(executor: Any) -> int:
    return int(getattr(executor, "jobs", 0) or max(1, cores() // max(1, getattr(executor, "threads", 1))))


def _record(summary: Summary, outcome: dict[str, Any]) -> None:
    status = outcome["status"]
    if status == "done":
        summary.done.append(outcome["key"])
    elif status == "failed":
        summary.failed.append(outcome)
    elif status == "blocked":
        summary.blocked.append(outcome)


def folder_status(out: Path) -> tuple[dict[str, Any], list[tuple[dict[str, Any], str]]]:
    """The plan of a bench folder and the state of each of its runs (for ``bench status``)."""
    plan = state.read_plan(out)
    failed: set[str] = set()
    rows = []
    for run in plan["runs"]:
        s = state.state_of(run, failed)
        if s in ("failed", "blocked"):
            failed.add(run["key"])
        rows.append((run, s))
    return plan, rows
