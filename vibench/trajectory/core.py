"""The :class:`Trajectory` type: timestamped poses, as every reader returns and the writer takes."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


class TrajectoryWarning(UserWarning):
    """Something in an input file was repaired (e.g. non-unit quaternions normalised)."""


@dataclass
class Trajectory:
    """Timestamped poses ``T_WB``.

    ``t`` float64 seconds ``(N,)``; ``xyz`` positions ``(N, 3)``; ``q`` unit quaternions xyzw
    ``(N, 4)``; ``t_ns`` int64 nanoseconds when the source had them exactly (written back
    without loss); ``stamped`` is False for KITTI files without a times file (``t`` is then the
    pose index).
    """

    t: np.ndarray
    xyz: np.ndarray
    q: np.ndarray
    t_ns: np.ndarray | None = None
    meta: dict[str, str] = field(default_factory=dict)
    path: str | None = None
    stamped: bool = True

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=np.float64)
        self.xyz = np.asarray(self.xyz, dtype=np.float64).reshape(-1, 3)
        self.q = np.asarray(self.q, dtype=np.float64).reshape(-1, 4)
        if self.t_ns is not None:
            self.t_ns = np.asarray(self.t_ns, dtype=np.int64)
        n = len(self.t)
        if len(self.xyz) != n or len(self.q) != n or (self.t_ns is not None and len(self.t_ns) != n):
            raise ValueError("t, xyz, q (and t_ns) must have the same length")

    def __len__(self) -> int:
        return len(self.t)

    @property
    def name(self) -> str:
        if self.meta.get("sequence"):
            return self.meta["sequence"]
        return Path(self.path).stem if self.path else "trajectory"

    def subset(self, idx: Any) -> Trajectory:
        return Trajectory(
            self.t[idx],
            self.xyz[idx],
            self.q[idx],
            None if self.t_ns is None else self.t_ns[idx],
            dict(self.meta),
            self.path,
            self.stamped,
        )

    def with_poses(self, xyz: np.ndarray, q: np.ndarray) -> Trajectory:
        return Trajectory(self.t, xyz, q, self.t_ns, dict(self.meta), self.path, self.stamped)

    # -- evo interop, exact both ways. evo keeps orientations scalar-first (w x y z) and float
    # seconds; vibench scalar-last (TUM's order) with the int64 nanoseconds where the source
    # had them: from_evo(to_evo(t)) has t's positions, quaternions and float stamps bit for bit,
    # and its nanoseconds where the float stamps round back to them.

    def to_evo(self) -> Any:
        """This trajectory as evo's ``PoseTrajectory3D`` (``PosePath3D`` without stamps)."""
        from evo.core.trajectory import PosePath3D, PoseTrajectory3D

        wxyz = np.ascontiguousarray(self.q[:, [3, 0, 1, 2]])
        xyz = np.ascontiguousarray(self.xyz)
        if not self.stamped:
            return PosePath3D(positions_xyz=xyz, orientations_quat_wxyz=wxyz)
        out = PoseTrajectory3D(positions_xyz=xyz, orientations_quat_wxyz=wxyz, timestamps=self.t.copy())
        out.meta.update(self.meta)
        return out

    @classmethod
    def from_evo(cls, traj: Any, meta: dict[str, str] | None = None) -> Trajectory:
        """A trajectory of evo's ``PoseTrajectory3D`` (its stamps) or ``PosePath3D`` (poses by
        index, ``stamped=False``)."""
        xyz = np.asarray(traj.positions_xyz, dtype=np.float64)
        q = np.asarray(traj.orientations_quat_wxyz, dtype=np.float64)[:, [1, 2, 3, 0]]
        stamps = getattr(traj, "timestamps", None)
        info = {str(k): str(v) for k, v in (getattr(traj, "meta", None) or {}).items()}
        info.update(meta or {})
        if stamps is None:
            return cls(np.arange(len(xyz), dtype=np.float64), xyz, q, meta=info, stamped=False)
        t = np.asarray(stamps, dtype=np.float64)
        ns = np.round(t * 1e9).astype(np.int64)
        t_ns = ns if np.array_equal(ns.astype(np.float64) / 1e9, t) else None
        return cls(t, xyz, q, t_ns, info)

    def __repr__(self) -> str:
        if not len(self):
            return f"Trajectory({self.name!r}, 0 poses)"
        span = f", {self.t[-1] - self.t[0]:.3f} s" if self.stamped else ", no timestamps"
        return f"Trajectory({self.name!r}, {len(self)} poses{span}, path {self.path_length():.3f} m)"

    def path_length(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.xyz, axis=0), axis=1)))

    def distances(self) -> np.ndarray:
        """Travelled distance from the first pose, per pose."""
        steps = np.linalg.norm(np.diff(self.xyz, axis=0), axis=1)
        return np.concatenate(([0.0], np.cumsum(steps)))
