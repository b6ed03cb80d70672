"""Run a planned bench: skip what is done, isolate failures, run the rest in dependency order.

- A run that is done (:func:`vibench.bench.state.is_done`) is not run again: re-running a
  finished bench does no training.
- A failed run is recorded in its folder and the grid goes on; runs that start from it are
  skipped ("blocked"). Without ``retry_failed`` a run that failed before is left as it is.
- Ctrl-C is passed on to the children, which save ``checkpoints/last.pt`` and stop; the next bench
  resumes them.
- A finished run made by other code than the code importable now is *stale*
  (:func:`vibench.bench.state.code_differences`): ``stale="refuse"`` (the default) raises
  :class:`StaleRunsError` naming each difference before anything runs; ``"accept"`` reuses it
  and records that in its folder; ``"rerun"`` moves its files aside and trains it again. A run
  this call trained whose code changed while the bench ran is listed in
  :attr:`Summary.changed_during`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vibench.bench import state
from vibench.bench.plan import Run
from vibench.engine.threads import cores
from vibench.errors import VibenchError

STALE_POLICIES = ("refuse", "accept", "rerun")


class StaleRunsError(VibenchError):
    """Finished runs made by other code; the message names each run and difference."""

    def __init__(self, stale: dict[str, list[str]]) -> None:
        self.stale = stale
        shown = list(stale.items())[:3]
        more = f"; and {len(stale) - 3} more" if len(stale) > 3 else ""
        super().__init__(
            f"{len(stale)} finished run(s) were made by other code than now: "
            + "; ".join(f"{k} ({', '.join(d)})" for k, d in shown)
            + more
            + "; `accept_stale` reuses them (said in the output, bench status and tables), "
            "`rerun_stale` trains them again (their old files kept in .stale-<n>/ of each folder)"
        )


class BenchInterrupted(Exception):
    """Ctrl-C: the children stopped after saving their last epoch."""


@dataclass
class Summary:
    done: list[str] = field(default_factory=list)  # keys done by this call
    reused: list[str] = field(default_factory=list)  # keys done before
    failed: list[dict[str, Any]] = field(default_factory=list)  # outcomes (this call or before)
    blocked: list[dict[str, Any]] = field(default_factory=list)
    seconds: float = 0.0
    #: stale runs reused (``stale="accept"``) or trained again (``"rerun"``): key -> differences
    stale_accepted: dict[str, list[str]] = field(default_factory=dict)
    stale_rerun: dict[str, list[str]] = field(default_factory=dict)
    #: runs this call trained whose code changed before the bench ended: key -> differences
    changed_during: dict[str, list[str]] = field(default_factory=dict)


def plan_payload(experiment: Any, runs: list[Run], **extra: Any) -> dict[str, Any]:
    return {
        "experiment": str(experiment.path),
        "name": experiment.name,
        "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        **extra,
        "runs": [r.as_dict() for r in runs],
    }


def stale_runs(runs: list[Run], *, accepted_too: bool = False) -> dict[str, list[str]]:
    """Finished runs made by other code than now and not accepted as they are: key ->
    differences. A run accepted earlier stays accepted while its differences are the same
    (``accepted_too``: listed all the same)."""
    from vibench.engine.runs.code import forget

    forget()
    out = {}
    for run in runs:
        if not state.is_done(run.path, run.config_hash, run.seed, run.corruptions, run.record_gates):
            continue
        diffs = state.code_differences(run.path)
        accepted = state.stale_accepted(run.path)
        if not diffs and accepted is not None:
            (run.path / state.STALE_ACCEPTED).unlink(missing_ok=True)  # the same code again
        elif diffs and (accepted_too or accepted is None or accepted.get("differences") != diffs):
            out[run.key] = diffs
    return out


def initial_states(
    runs: list[Run], retry_failed: bool, stale: dict[str, list[str]] | None = None
) -> dict[str, str]:
    """done | stale | failed | blocked | queued of every run before the bench starts (``stale``:
    :func:`stale_runs`, computed when not given)."""
    stale = stale_runs(runs) if stale is None else stale
    out: dict[str, str] = {}
    for run in runs:
        if run.key in stale:
            out[run.key] = "stale"
        elif state.is_done(run.path, run.config_hash, run.seed, run.corruptions, run.record_gates):
            out[run.key] = "done"
        elif state.failure(run.path) is not None and not retry_failed:
            out[run.key] = "failed"
        elif any(out.get(d) in ("failed", "blocked") for d in run.deps):
            out[run.key] = "blocked"
        else:
            out[run.key] = "queued"
    return out


def settle_stale(runs: list[Run], policy: str) -> tuple[dict[str, list[str]], Summary]:
    """Apply ``policy`` to the stale runs: refuse (:class:`StaleRunsError`), accept (recorded
    in each folder) or rerun (files set aside). Returns the runs still stale (none) and a
    summary holding what was accepted or set aside."""
    if policy not in STALE_POLICIES:
        from vibench.errors import UnknownNameError

        raise UnknownNameError("stale policy", policy, STALE_POLICIES)
    found = stale_runs(runs, accepted_too=policy == "rerun")
    summary = Summary()
    if found and policy == "refuse":
        raise StaleRunsError(found)
    by_key = {r.key: r for r in runs}
    for key, diffs in found.items():
        if policy == "accept":
            state.accept_stale(by_key[key].path, diffs)
            summary.stale_accepted[key] = diffs
        else:
            state.set_aside(by_key[key].path)
            summary.stale_rerun[key] = diffs
    return {}, summary


def run_bench(
    runs: list[Run],
    executor: Any,
    *,
    threads: int,
    retry_failed: bool = False,
    progress: Any = None,
    stale: str = "refuse",
) -> Summary:
    from vibench.bench.progress import BenchProgress

    t0 = time.time()
    left, summary = settle_stale(runs, stale)
    statuses = initial_states(runs, retry_failed, left)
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
    from vibench.engine.runs.code import forget

    forget()  # code edited while the bench ran: its runs say so
    by_key = {r.key: r for r in runs}
    for key in summary.done:
        diffs = state.code_differences(by_key[key].path)
        if diffs:
            summary.changed_during[key] = diffs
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
