"""What a trajectory file holds, before anyone scores it (evo_traj's ``--full_check`` and more):
format, poses, time span and rate, path length and extent, duplicate stamps and gaps, the
conventions it was read with, and for two files their overlap in time.

numpy only; :func:`describe` and :func:`overlap` take :class:`~vibench.trajectory.Trajectory`
objects, :func:`inspect_files` reads the files (format detected) and collects the warnings the
readers raise, so that a check never stops at the first oddity.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vibench.trajectory.core import Trajectory
from vibench.trajectory.readers import detect_format, read_trajectory
from vibench.trajectory.sync import associate

#: A step longer than this many times the median step is a gap.
GAP_FACTOR = 5.0

#: How each format stores orientation, and what vibench makes of it (scalar-last quaternions).
CONVENTIONS = {
    "tum": "quaternion xyzw (scalar last)",
    "euroc": "quaternion wxyz in file, read as xyzw",
    "kitti": "3x4 [R|t] row-major, as quaternions",
    "penncosyvio": "R and t per row, as quaternions",
}


@dataclass
class TrajectoryInfo:
    """The facts :func:`describe` finds; ``None`` where a fact needs timestamps the file lacks."""

    path: str
    format: str
    poses: int
    stamped: bool
    start: float | None
    end: float | None
    duration: float | None
    rate_hz: float | None
    path_length: float
    extent: tuple[float, float, float]
    duplicate_stamps: int
    gaps: int
    largest_gap: float | None
    convention: str
    frame: str = "T_WB: the body's pose in the world frame"
    meta: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class Overlap:
    """How two trajectories share time: the common span and the pairs that associate."""

    first: str
    second: str
    start: float | None
    end: float | None
    duration: float
    share_of_first: float
    share_of_second: float
    pairs: int
    max_diff: float
    max_time_difference: float | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def describe(traj: Trajectory, fmt: str) -> TrajectoryInfo:
    """The facts of one trajectory read in format ``fmt``."""
    n = len(traj)
    extent = tuple(float(v) for v in np.ptp(traj.xyz, axis=0)) if n else (0.0, 0.0, 0.0)
    start = end = duration = rate = largest = None
    duplicates = gaps = 0
    if traj.stamped and n:
        start, end = float(traj.t[0]), float(traj.t[-1])
        duration = end - start
        steps = np.diff(traj.t_ns).astype(np.float64) * 1e-9 if traj.t_ns is not None else np.diff(traj.t)
        duplicates = int(np.sum(steps == 0))
        positive = steps[steps > 0]
        if positive.size:
            median = float(np.median(positive))
            rate = 1.0 / median
            long = positive[positive > GAP_FACTOR * median]
            gaps = int(long.size)
            largest = float(long.max()) if long.size else None
    return TrajectoryInfo(
        path=str(traj.path),
        format=fmt,
        poses=n,
        stamped=traj.stamped,
        start=start,
        end=end,
        duration=duration,
        rate_hz=rate,
        path_length=traj.path_length() if n > 1 else 0.0,
        extent=(extent[0], extent[1], extent[2]),
        duplicate_stamps=duplicates,
        gaps=gaps,
        largest_gap=largest,
        convention=CONVENTIONS.get(fmt, fmt),
        meta=dict(traj.meta),
    )


def overlap(first: Trajectory, second: Trajectory, max_diff: float = 0.01) -> Overlap:
    """The time both cover and the pose pairs evo's association finds within ``max_diff``."""
    from vibench.errors import VibenchError

    start = max(float(first.t[0]), float(second.t[0]))
    end = min(float(first.t[-1]), float(second.t[-1]))
    span = max(0.0, end - start)

    def share(t: Trajectory) -> float:
        whole = float(t.t[-1] - t.t[0])
        return span / whole if whole > 0 else 0.0

    pairs, worst = 0, None
    try:
        assoc = associate(first, second, max_diff=max_diff)
        pairs = int(assoc.pairs)
        if first.stamped and second.stamped and pairs:
            worst = float(np.max(np.abs(assoc.ref.t - assoc.est.t)))
    except VibenchError:
        pass  # no pairs: reported as 0
    return Overlap(
        first=str(first.path),
        second=str(second.path),
        start=start if span > 0 else None,
        end=end if span > 0 else None,
        duration=span,
        share_of_first=share(first),
        share_of_second=share(second),
        pairs=pairs,
        max_diff=max_diff,
        max_time_difference=worst,
    )


def inspect_files(
    paths: Sequence[str | Path], fmt: str = "auto", max_diff: float = 0.01
) -> tuple[list[TrajectoryInfo], Overlap | None]:
    """Read each file (every pose kept, as evo reads it) and describe it; for two files also
    their overlap. The readers' warnings (duplicate stamps, w-first quaternions, non-unit
    quaternions) are collected into each file's ``warnings`` instead of being shown."""
    infos: list[TrajectoryInfo] = []
    trajs: list[Trajectory] = []
    for raw in paths:
        path = Path(raw)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            found = detect_format(path) if fmt == "auto" else fmt
            traj = read_trajectory(path, found)
        info = describe(traj, found)
        info.warnings = [str(w.message).removeprefix(f"{path}: ") for w in caught]
        infos.append(info)
        trajs.append(traj)
    pair = overlap(trajs[0], trajs[1], max_diff) if len(trajs) == 2 else None
    return infos, pair
