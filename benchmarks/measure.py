"""Run one command in a fresh child process and measure its wall time and peak memory.

Peak memory is the child's own peak resident set size (``ru_maxrss``), read from the rusage that
``os.wait4`` returns for exactly that child -- the per-child equivalent of
``resource.getrusage(RUSAGE_CHILDREN)`` taken around a fresh child, and what ``/usr/bin/time -v``
reports as "Maximum resident set size". Measurements never share a process, so they are isolated.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass


class CommandError(RuntimeError):
    pass


@dataclass
class Measurement:
    wall_s: float
    peak_rss_mb: float
    stdout: str


def _tail(text: str, lines: int = 15) -> str:
    return "\n".join(text.splitlines()[-lines:])


def run(cmd: Sequence[str], *, keep_stdout: bool = True, cwd: str | None = None) -> Measurement:
    """Run ``cmd`` to completion; stdout is kept (in a temporary file) or sent to /dev/null."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        start = time.perf_counter()
        proc = subprocess.Popen(
            list(cmd), stdout=out if keep_stdout else subprocess.DEVNULL, stderr=err, cwd=cwd
        )
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - start
        proc.returncode = os.waitstatus_to_exitcode(status)  # reaped here, not by Popen
        out.seek(0)
        err.seek(0)
        stdout = out.read().decode(errors="replace")
        if proc.returncode != 0:
            stderr = err.read().decode(errors="replace")
            raise CommandError(f"exit status {proc.returncode}: {' '.join(cmd)}\n{_tail(stderr or stdout)}")
    return Measurement(wall, usage.ru_maxrss / 1024.0, stdout)  # Linux: ru_maxrss in KiB


def median_wall(cmd: Sequence[str], repeats: int, **kwargs) -> tuple[float, Measurement]:
    """Median wall time of ``repeats`` fresh runs (after one untimed warm-up run)."""
    run(cmd, **kwargs)
    runs = [run(cmd, **kwargs) for _ in range(repeats)]
    return statistics.median(m.wall_s for m in runs), runs[-1]
