"""Writing trajectories: TUM text, exact from nanosecond stamps, written atomically."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from vibench.trajectory.core import Trajectory


def format_tum(traj: Trajectory, meta: dict[str, Any] | None = None) -> str:
    """TUM text with ``# key: value`` header lines; timestamps exact from ns when known."""
    header = dict(traj.meta)
    header.update({k: str(v) for k, v in (meta or {}).items()})
    lines = [f"# {k}: {v}" for k, v in header.items() if k and "\n" not in str(v)]
    lines.append("# timestamp tx ty tz qx qy qz qw")
    if traj.t_ns is not None:
        ns = traj.t_ns
        stamps = [f"{s // 1_000_000_000}.{s % 1_000_000_000:09d}" for s in ns.tolist()]
    else:
        stamps = [f"{s:.9f}" for s in traj.t.tolist()]
    body = np.column_stack((traj.xyz, traj.q))
    # repr() is the shortest text that reads back to the same float: no precision is lost.
    rows = [" ".join([st, *map(repr, row)]) for st, row in zip(stamps, body.tolist(), strict=False)]
    return "\n".join(lines + rows) + "\n"


def write_tum(path: str | Path, traj: Trajectory, meta: dict[str, Any] | None = None) -> None:
    """Write a TUM file atomically (temporary file + rename)."""
    from vibench.files.atomic import write_text_atomic

    write_text_atomic(path, format_tum(traj, meta))
