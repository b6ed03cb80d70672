"""Association of two trajectories (evo's nearest-stamp matching, made one to one) and
interpolation of a trajectory at given stamps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vibench import geometry
from vibench.errors import InputFileError, UnknownNameError, VibenchError
from vibench.trajectory.core import Trajectory

SYNC_MODES = ("nearest", "interpolate")


@dataclass
class Association:
    """Two trajectories of equal length whose poses correspond one to one."""

    ref: Trajectory
    est: Trajectory
    sync: str  # "nearest" | "interpolate" | "index"
    max_diff: float
    t_offset: float

    @property
    def pairs(self) -> int:
        return len(self.est)


def _nearest(s1: np.ndarray, s2: np.ndarray, max_diff: float) -> tuple[np.ndarray, np.ndarray]:
    """evo's ``matching_time_indices`` (nearest stamp in sorted ``s2`` within ``max_diff``), vectorised."""
    if len(s1) == 0 or len(s2) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    in_range = (s1 >= s2[0] - max_diff) & (s1 <= s2[-1] + max_diff)
    idx = np.searchsorted(s2, s1, side="right")
    idx = np.minimum(idx, len(s2) - 1)
    diff_ub = s2[idx] - s1
    prev = np.maximum(idx - 1, 0)
    diff_lb = np.where(idx > 0, s1 - s2[prev], np.inf)
    take_ub = (diff_ub <= max_diff) & (diff_ub < diff_lb)
    take_lb = ~take_ub & (diff_lb <= max_diff) & (diff_lb <= diff_ub)
    ok = in_range & (take_ub | take_lb)
    i1 = np.flatnonzero(ok)
    i2 = np.where(take_ub, idx, prev)[ok]
    return i1, i2


def _one_to_one(
    i_short: np.ndarray, i_long: np.ndarray, dt: np.ndarray, stamps_short: np.ndarray
) -> np.ndarray:
    """Mask keeping, for every long-side index used more than once, only its closest pair.

    Poses of the short side that share one timestamp (duplicates kept, as evo keeps them) are one
    instant: they all keep the partner of that instant, as in evo.
    """
    keep = np.ones(len(i_short), dtype=bool)
    if len(i_long) < 2:
        return keep
    order = np.lexsort((dt, i_long))  # by long index, then by time difference
    sorted_long = i_long[order]
    first = np.concatenate(([True], sorted_long[1:] != sorted_long[:-1]))
    best = order[np.flatnonzero(first)[np.cumsum(first) - 1]]  # closest pair of each group
    keep[order] = stamps_short[i_short[order]] == stamps_short[i_short[best]]
    return keep


def _time_ranges_message(ref: Trajectory, est: Trajectory, max_diff: float, t_offset: float) -> str:
    r0, r1 = ref.t[0], ref.t[-1]
    e0, e1 = est.t[0] + t_offset, est.t[-1] + t_offset
    msg = (
        f"no matching timestamps between estimate {est.path or 'estimate'} "
        f"[{e0:.6f}, {e1:.6f}] s and reference {ref.path or 'reference'} [{r0:.6f}, {r1:.6f}] s "
        f"(max diff {max_diff} s, t_offset {t_offset} s)"
    )
    ratio = max(abs(r0), abs(e0), 1e-300) / max(min(abs(r0), abs(e0)), 1e-300)
    if 1e7 < ratio < 1e11:
        msg += "; the ranges differ by ~1e9: one file is in nanoseconds, the other in seconds"
    elif min(r0, e0) < 1e6 <= max(r0, e0):
        msg += "; one file counts seconds from its start, the other uses absolute time"
    return msg


def associate(
    ref: Trajectory,
    est: Trajectory,
    *,
    max_diff: float = 0.01,
    t_offset: float = 0.0,
    sync: str = "nearest",
) -> Association:
    """Pair estimate poses with reference poses.

    ``nearest`` follows evo's ``associate_trajectories``: starting from the trajectory with fewer
    poses, each pose takes the nearest-in-time pose of the other within ``max_diff`` (after adding
    ``t_offset`` to the estimate's stamps). Unlike evo, pairs are one to one: if two poses would
    take the same partner, only the closer pair is kept (evo would use that partner twice) --
    except poses that share one timestamp (duplicates), which all keep that stamp's partner, as
    in evo, so a file with duplicate stamps scores exactly as evo scores it.

    ``interpolate`` keeps the estimate poses that have a reference pose within ``max_diff`` and
    interpolates the reference at their stamps (linear position, slerp rotation; evo's
    ``--sync_method interpolation`` when the reference is the denser trajectory).

    Trajectories without timestamps (KITTI without a times file) are paired by index.
    """
    if sync not in SYNC_MODES:
        raise UnknownNameError("sync mode", sync, SYNC_MODES)
    if len(ref) == 0 or len(est) == 0:
        raise VibenchError("cannot associate an empty trajectory")
    if not (ref.stamped and est.stamped):
        if len(ref) != len(est):
            unstamped = est if not est.stamped else ref
            raise InputFileError(
                unstamped.path or "trajectory",
                f"has no timestamps (no times file) and {len(unstamped)} poses, while the other "
                f"trajectory has {len(ref) if unstamped is est else len(est)}: pairing by index "
                "needs equal lengths (give a times file with `est_times`/`gt_times`)",
            )
        return Association(ref, est, "index", max_diff, t_offset)

    est_t = est.t + t_offset
    if len(ref) > len(est):
        i_est, i_ref = _nearest(est_t, ref.t, max_diff)
        dt = np.abs(ref.t[i_ref] - est_t[i_est])
        keep = _one_to_one(i_est, i_ref, dt, est_t)
    else:
        i_ref, i_est = _nearest(ref.t, est_t, max_diff)
        dt = np.abs(ref.t[i_ref] - est_t[i_est])
        keep = _one_to_one(i_ref, i_est, dt, ref.t)
    i_ref, i_est = i_ref[keep], i_est[keep]
    if len(i_est) == 0:
        raise VibenchError(_time_ranges_message(ref, est, max_diff, t_offset))
    order = np.argsort(i_est, kind="stable")
    i_ref, i_est = i_ref[order], i_est[order]
    est_m = est.subset(i_est)
    if sync == "nearest":
        return Association(ref.subset(i_ref), est_m, sync, max_diff, t_offset)
    return Association(interpolate(ref, est_m.t + t_offset), est_m, sync, max_diff, t_offset)


def interpolate(traj: Trajectory, stamps: np.ndarray) -> Trajectory:
    """Poses of ``traj`` at ``stamps``: linear position, slerp rotation, clamped at the ends."""
    if len(traj) < 2:
        raise VibenchError(f"{traj.path or 'trajectory'}: cannot interpolate fewer than two poses")
    stamps = np.asarray(stamps, dtype=np.float64)
    idx = np.clip(np.searchsorted(traj.t, stamps, side="left"), 1, len(traj) - 1)
    t0, t1 = traj.t[idx - 1], traj.t[idx]
    span = t1 - t0
    frac = np.where(span > 0, (stamps - t0) / np.where(span > 0, span, 1.0), 0.0)
    frac = np.clip(frac, 0.0, 1.0)
    xyz = traj.xyz[idx - 1] + frac[:, None] * (traj.xyz[idx] - traj.xyz[idx - 1])
    q = geometry.slerp(traj.q[idx - 1], traj.q[idx], frac)
    return Trajectory(stamps, xyz, q, None, dict(traj.meta), traj.path, True)
