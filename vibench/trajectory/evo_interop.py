"""Trajectories to and from evo (``evo.core.trajectory``), exactly.

evo stores orientations scalar-first (``w x y z``) and timestamps as float seconds; vibench stores
them scalar-last (``x y z w``, TUM's order) and keeps int64 nanoseconds where the source had them.
:func:`to_evo` gives evo the same poses and the same float stamps; :func:`from_evo` reads them
back, so ``from_evo(to_evo(t))`` has ``t``'s positions, quaternions and float stamps bit for bit
(nanoseconds are recovered when the float stamps round back to them).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vibench.trajectory.core import Trajectory


def to_evo(traj: Trajectory) -> Any:
    """``PoseTrajectory3D`` of a stamped trajectory, ``PosePath3D`` of one without stamps."""
    from evo.core.trajectory import PosePath3D, PoseTrajectory3D

    wxyz = np.ascontiguousarray(traj.q[:, [3, 0, 1, 2]])
    xyz = np.ascontiguousarray(traj.xyz)
    if not traj.stamped:
        return PosePath3D(positions_xyz=xyz, orientations_quat_wxyz=wxyz)
    out = PoseTrajectory3D(positions_xyz=xyz, orientations_quat_wxyz=wxyz, timestamps=traj.t.copy())
    if traj.meta:
        out.meta.update(traj.meta)
    return out


def from_evo(traj: Any, meta: dict[str, str] | None = None) -> Trajectory:
    """A :class:`Trajectory` of evo's ``PoseTrajectory3D`` (its stamps) or ``PosePath3D``
    (poses by index, ``stamped=False``)."""
    xyz = np.asarray(traj.positions_xyz, dtype=np.float64)
    q = np.asarray(traj.orientations_quat_wxyz, dtype=np.float64)[:, [1, 2, 3, 0]]
    stamps = getattr(traj, "timestamps", None)
    info = {str(k): str(v) for k, v in (getattr(traj, "meta", None) or {}).items()}
    info.update(meta or {})
    if stamps is None:
        return Trajectory(np.arange(len(xyz), dtype=np.float64), xyz, q, meta=info, stamped=False)
    t = np.asarray(stamps, dtype=np.float64)
    ns = np.round(t * 1e9).astype(np.int64)
    t_ns = ns if np.array_equal(ns.astype(np.float64) / 1e9, t) else None
    return Trajectory(t, xyz, q, t_ns, info)
