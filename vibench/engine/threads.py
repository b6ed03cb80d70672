"""The cores a job may use: parallel jobs (bench runs, tune trials) share the machine's cores out,
``cores // jobs`` threads each, so that N jobs never oversubscribe it (torch on a CPU slows down
by an order of magnitude when they do)."""

from __future__ import annotations

import os


def cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def threads_per_job(jobs: int, threads: int | None = None) -> int:
    """``max(1, cores // jobs)`` unless ``threads`` is given: N jobs never oversubscribe the cores."""
    return max(1, int(threads)) if threads else max(1, cores() // max(1, jobs))
