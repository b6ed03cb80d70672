"""Executors: where a run's child process runs.

:func:`execute` runs one job: it writes ``bench-job.json``, starts
``python -m vibench.bench.child`` with the job's thread limit in its environment and its output in
``bench.log``, waits, and records a failure (exit status, last log lines) in ``bench-failed.json``
or clears an old one. Both executors call it:

- :class:`LocalExecutor`: up to ``jobs`` children at once on this machine (threads of this process
  wait on them).
- :class:`RayExecutor`: each run is a Ray task that calls :func:`execute` on a worker, with
  ``num_cpus`` = the job's threads (and one GPU with ``--device cuda``), on a local Ray started for
  the call or on the cluster at ``--address``. Dependencies are passed as the tasks' arguments, so
  Ray starts a fusion run only after its baselines finished. Runs read and write ``--out`` on every
  node: it must be a filesystem shared by the driver and all workers (NFS, a cluster volume), at
  the same path, as must the datasets. Ray is imported only here, when ``--executor ray`` is used.

:func:`start_ray` (a local Ray or the cluster at ``--address``) is also the Ray start-up of
``vibench tune --executor ray`` (:mod:`vibench.tune.ray_trials`).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from pathlib import Path
from typing import Any

from vibench.bench import state
from vibench.files.atomic import write_text_atomic

#: Children alive in this process, so that Ctrl-C can be passed on to them.
_LIVE: dict[int, subprocess.Popen] = {}
_LOCK = threading.Lock()


def child_command(job_file: Path) -> list[str]:
    return [sys.executable, "-m", "vibench.bench.child", str(job_file)]


def execute(job: dict[str, Any]) -> dict[str, Any]:
    """Run one job in a child process; returns ``{"key", "status", "exit", "seconds", "tail"}``
    with status ``done``, ``failed`` or ``interrupted``."""
    from vibench.bench.child import thread_env

    path = Path(job["path"])
    path.mkdir(parents=True, exist_ok=True)
    job_file = path / state.JOB
    write_text_atomic(job_file, json.dumps(job, indent=2) + "\n")
    cmd = child_command(job_file)
    env = {**os.environ, **thread_env(int(job["threads"])), "PYTHONUNBUFFERED": "1"}
    t0 = time.time()
    with open(path / state.LOG, "a", encoding="utf-8") as log:
        log.write(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} {' '.join(cmd)}\n")
        log.flush()
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, stdin=subprocess.DEVNULL)
        with _LOCK:
            _LIVE[proc.pid] = proc
        state.mark_running(path, proc.pid)
        try:
            code = _wait(proc)
        finally:
            with _LOCK:
                _LIVE.pop(proc.pid, None)
            state.clear_running(path)
    seconds = time.time() - t0
    out = {"key": job["key"], "exit": code, "seconds": seconds}
    if code == 0:
        state.clear_failed(path)
        return {**out, "status": "done", "tail": []}
    if code in (130, -signal.SIGINT):
        return {**out, "status": "interrupted", "tail": state.log_tail(path, 3)}
    reason = next(
        (ln[len("error: ") :] for ln in reversed(state.log_tail(path)) if ln.startswith("error: ")), None
    )
    if reason is None:
        tail = state.log_tail(path, 1)
        reason = tail[0] if tail else f"exit status {code}"
    info = state.mark_failed(path, code, reason, cmd)
    return {**out, "status": "failed", "tail": info["tail"], "reason": reason}


def _wait(proc: subprocess.Popen) -> int:
    """Wait for the child; on KeyboardInterrupt pass SIGINT on and wait for it to save."""
    try:
        return proc.wait()
    except KeyboardInterrupt:
        interrupt_children()
        return proc.wait()


def interrupt_children() -> None:
    """Send SIGINT to every live child (they stop after saving checkpoints/last.pt)."""
    with _LOCK:
        procs = list(_LIVE.values())
    for proc in procs:
        if proc.poll() is None:
            try:
                proc.send_signal(signal.SIGINT)
            except OSError:
                pass


def skipped(job: dict[str, Any], dep: str) -> dict[str, Any]:
    return {
        "key": job["key"],
        "status": "blocked",
        "exit": None,
        "seconds": 0.0,
        "tail": [],
        "reason": f"its baseline {dep} failed",
    }


class LocalExecutor:
    """At most ``jobs`` runs at once, as child processes of this machine."""

    name = "local"

    def __init__(self, jobs: int) -> None:
        self.jobs = max(1, int(jobs))
        self.pool = ThreadPoolExecutor(self.jobs, thread_name_prefix="vibench-bench")
        self.futures: dict[Future, str] = {}
        self.waiting: list[dict[str, Any]] = []  # jobs whose dependencies are not done yet
        self.finished: dict[str, str] = {}

    def submit_all(self, jobs: list[dict[str, Any]], finished: dict[str, str]) -> None:
        self.finished = dict(finished)
        self.waiting = list(jobs)

    def _ready(self) -> list[dict[str, Any]]:
        """Jobs whose dependencies are done; jobs of a failed baseline come back blocked."""
        out = []
        for job in list(self.waiting):
            deps = [self.finished.get(d, "pending") for d in job["deps"]]
            if all(s == "done" for s in deps):
                out.append(job)
            elif any(s in ("failed", "blocked") for s in deps):
                out.append(
                    {
                        **job,
                        "_blocked": job["deps"][
                            deps.index(next(s for s in deps if s in ("failed", "blocked")))
                        ],
                    }
                )
        return out

    def poll(self, timeout: float) -> tuple[list[dict[str, Any]], list[str]]:
        """Start what can start; return (outcomes finished since the last call, keys started)."""
        outcomes, started = [], []
        for job in self._ready():
            if "_blocked" in job:
                self.waiting.remove(next(j for j in self.waiting if j["key"] == job["key"]))
                outcome = skipped(job, job["_blocked"])
                self.finished[job["key"]] = "blocked"
                outcomes.append(outcome)
                continue
            if len(self.futures) >= self.jobs:
                break
            self.waiting.remove(job)
            self.futures[self.pool.submit(execute, job)] = job["key"]
            started.append(job["key"])
        if outcomes:
            return outcomes, started
        if self.futures:
            done, _ = wait(list(self.futures), timeout=timeout, return_when=FIRST_COMPLETED)
            for fut in done:
                key = self.futures.pop(fut)
                outcome = fut.result()
                self.finished[key] = outcome["status"]
                outcomes.append(outcome)
        elif not started and self.waiting:
            # nothing runs and nothing can start: dependencies outside the plan that never ran
            for job in self.waiting:
                outcomes.append(
                    {**skipped(job, ", ".join(job["deps"])), "reason": "its baselines are not done"}
                )
                self.finished[job["key"]] = "blocked"
            self.waiting = []
        return outcomes, started

    @property
    def busy(self) -> bool:
        return bool(self.futures or self.waiting)

    def interrupt(self) -> None:
        interrupt_children()
        self.waiting = []

    def close(self) -> list[dict[str, Any]]:
        outcomes = [fut.result() for fut in list(self.futures)]
        self.futures = {}
        self.pool.shutdown(wait=True)
        return outcomes


RAY_HINT = "`executor=ray` needs Ray: pip install 'vibench[ray]'"


def require_ray() -> Any:
    """The ``ray`` module, or a one-line error saying how to install it."""
    try:
        import ray
    except ImportError:
        from vibench.errors import VibenchError

        raise VibenchError(RAY_HINT) from None
    return ray


def start_ray(address: str | None, cpus: int | None = None) -> tuple[Any, bool]:
    """Ray, connected to the cluster at ``address`` or to a local Ray of ``cpus`` CPUs started
    now (unless this process is connected already); returns ``(ray, started_here)``: who
    started it shuts it down. Used by ``vibench bench`` and ``vibench tune``."""
    ray = require_ray()
    started_here = not ray.is_initialized()
    if started_here:
        kwargs: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "configure_logging": False,
        }
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=cpus or os.cpu_count() or 1, **kwargs)
    return ray, started_here


def _ray_job(job: dict[str, Any], *deps: dict[str, Any]) -> dict[str, Any]:
    """The body of a Ray task: run the job unless one of its dependencies did not finish."""
    for dep in deps:
        if dep["status"] != "done":
            return skipped(job, dep["key"])
    return execute(job)


class RayExecutor:
    """Each run a Ray task on a local Ray started for the call, or on the cluster at ``address``."""

    name = "ray"

    def __init__(self, address: str | None, threads: int, gpus: float = 0.0, cpus: int | None = None) -> None:
        ray, self.started_here = start_ray(address, cpus)
        self.ray = ray
        self.threads = threads
        self.jobs = max(1, int(ray.cluster_resources().get("CPU", 1)) // max(1, threads))
        self.remote = ray.remote(num_cpus=threads, num_gpus=gpus, max_retries=0)(_ray_job)
        self.refs: dict[Any, str] = {}
        self.started: set[str] = set()

    def submit_all(self, jobs: list[dict[str, Any]], finished: dict[str, str]) -> None:
        by_key: dict[str, Any] = {}
        for job in jobs:
            deps = [by_key[d] for d in job["deps"] if d in by_key]
            ref = self.remote.remote(job, *deps)
            by_key[job["key"]] = ref
            self.refs[ref] = job["key"]

    def poll(self, timeout: float) -> tuple[list[dict[str, Any]], list[str]]:
        if not self.refs:
            return [], []
        done, _ = self.ray.wait(list(self.refs), num_returns=1, timeout=timeout)
        outcomes = []
        for ref in done:
            self.refs.pop(ref)
            outcomes.append(self.ray.get(ref))
        return outcomes, []

    @property
    def busy(self) -> bool:
        return bool(self.refs)

    def interrupt(self) -> None:
        for ref in list(self.refs):
            self.ray.cancel(ref, force=False)

    def close(self) -> list[dict[str, Any]]:
        outcomes = []
        for ref in list(self.refs):
            try:
                outcomes.append(self.ray.get(ref, timeout=60))
            except Exception:  # cancelled tasks raise; their runs resume next time
                pass
        self.refs = {}
        if self.started_here:
            self.ray.shutdown()
        return outcomes
