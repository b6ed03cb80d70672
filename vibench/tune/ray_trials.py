"""``vibench tune --executor ray``: each missing trial a Ray task.

The Ray start-up is the bench's (:func:`vibench.bench.executors.start_ray`): a local Ray of this
machine's cores started for the call, or the cluster at ``--address``. Each task asks for
``num_cpus`` = the trial's threads (``cores // --jobs``, and one GPU with ``--device cuda``) and
runs one trial through :func:`vibench.tune.study.ray_trial`, an Optuna worker on the study's
storage (Optuna's own distributed model): it samples, trains, reports epochs for pruning, keeps
its heartbeat and records the result there. Ray decides where and how many run at once.

What every node must see at the same path (the assumption of ``vibench bench --executor ray``):
the study folder (trials write their run folders into it; a filesystem shared by the driver and
all workers, NFS or a cluster volume) and the datasets. The storage must be an RDB URL every
worker can reach: the default sqlite file in the study folder works on one machine (a local Ray);
several machines need a database server (``--storage postgresql://...``), as sqlite's file
locks are not safe over network filesystems. Ray is imported only here (and by the bench).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vibench.errors import VibenchError

if TYPE_CHECKING:
    from vibench.tune.study import Plan


def _absolute_sqlite(url: str) -> str:
    """``sqlite:///rel/path.db`` (relative to this process's folder) made absolute: a Ray
    worker's current folder is not the driver's."""
    prefix = "sqlite:///"
    rest = url[len(prefix) :] if url.startswith(prefix) else ""
    if rest and not rest.startswith(("/", ":memory:")):
        return prefix + str(Path(rest).resolve())
    return url


def absolute_plan(p: Plan) -> Plan:
    """The plan as a worker gets it: every path absolute (study folder, data root, datasets
    file, sqlite storage; ``--space`` was read already), no per-trial lines (the driver prints
    them)."""
    run = p.request.run
    run = replace(
        run,
        data_root=str(Path(run.data_root).resolve()) if run.data_root else None,
        datasets_file=str(Path(run.datasets_file).resolve()) if run.datasets_file else None,
    )
    return replace(
        p,
        request=replace(p.request, run=run, quiet=True),
        folder=p.folder.resolve(),
        storage_url=_absolute_sqlite(p.storage_url),
    )


def _say(p: Plan, text: str) -> None:
    if not p.request.quiet:
        print(text, file=sys.stderr, flush=True)


def run_on_ray(
    p: Plan,
    missing: int,
    threads: int,
    cores: int,
    task: Callable[[Plan, int, int, float | None], dict[str, Any]],
    report: Callable[[list[int]], None],
) -> None:
    """Submit ``missing`` tasks ``task(plan, index, threads, deadline)`` of ``threads`` CPUs
    each; ``report`` gets the trial numbers of each task that ends. A local Ray gets ``cores``
    CPUs. Ctrl-C cancels the tasks (their trials are recorded failed, as with local workers)."""
    from vibench.bench.executors import start_ray

    req = p.request
    if req.address and p.storage_url.startswith("sqlite"):
        _say(
            p,
            f"note: sqlite storage on a Ray cluster: every node must reach {p.storage_url}; "
            "across machines use a database server (`storage=postgresql://...`)",
        )
    ray, started_here = start_ray(req.address, None if req.address else cores)
    try:
        nodes = [n.get("Resources", {}).get("CPU", 0) for n in ray.nodes() if n.get("Alive")]
        if nodes and threads > max(nodes):
            raise VibenchError(
                f"`jobs={req.jobs}`: a trial asks for {threads} CPUs (cores // "
                f"jobs on this machine) but the largest Ray node has "
                f"{max(nodes):g}; raise `jobs`"
            )
        gpus = 1.0 if str(req.run.device).startswith("cuda") else 0.0
        remote = ray.remote(num_cpus=threads, num_gpus=gpus, max_retries=0)(task)
        at_once = max(1, int(ray.cluster_resources().get("CPU", 1)) // threads)
        _say(p, f"ray: {missing} trial task(s), {threads} CPU(s) each, up to {at_once} at once")
        work = absolute_plan(p)
        deadline = None if req.timeout is None else time.time() + req.timeout
        refs = {remote.remote(work, i, threads, deadline): i for i in range(missing)}
        errors: list[str] = []
        try:
            while refs:
                # a timeout, so that Ctrl-C reaches this process between waits
                done, _ = ray.wait(list(refs), num_returns=1, timeout=1.0)
                for ref in done:
                    index = refs.pop(ref)
                    try:
                        outcome = ray.get(ref)
                    except ray.exceptions.RayError as exc:  # a worker that died
                        outcome = {"error": f"{type(exc).__name__}: {str(exc).splitlines()[0]}"}
                    if "error" in outcome:
                        errors.append(f"task {index}: {outcome['error']}")
                    else:
                        report(outcome["trials"])
        except KeyboardInterrupt:
            for ref in refs:  # a running trial is failed, or goes stale and is retried next time
                ray.cancel(ref, force=False)
            raise
    finally:
        if started_here:
            ray.shutdown()
    if errors:
        raise VibenchError(f"{len(errors)} Ray trial task(s) failed: {errors[0]}")
