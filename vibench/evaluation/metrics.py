"""The built-in metrics (registered as default plugins in ``vibench.default_plugins.metrics``).

Every metric works on an associated pair whose estimate is already aligned. Definitions:

``ate``    ||p_est - p_ref|| after alignment (default se3): the paper's e_ATE,p, evo ``evo_ape -r
           trans_part``. Reported statistic: rmse.
``are``    rotation angle of R_ref^T R_est after alignment (default se3), degrees: evo ``evo_ape -r
           angle_deg``. Reported statistic: rmse.
``med``    the paper's APR errors, no alignment by default (APR predicts world-frame poses):
           e_med,p = median ||p_est - p_ref|| (m) and e_med,q = median angle (deg).
``rel``    the paper's relative errors between consecutive matched poses: for each i, the error
           of the relative pose E = (Q_i^-1 Q_i+1)^-1 (P_i^-1 P_i+1); Δe_med,p = median ||trans E||,
           Δe_med,q = median angle(E). Equal to evo RPE with delta 1 frame; alignment-free.
``rpe``    evo's RPE translation part with --delta/--delta-unit (frames or m), consecutive or
           all pairs, pairs selected on the estimate (default) or the reference. Statistic rmse.
``rre``    the same pairs, rotation angle of E in degrees.
``atle``   absolute trajectory (translation) error of trajectories that start at the same pose:
           the estimate is moved so its first matched pose equals the reference's (origin
           alignment, a no-op for relative predictions integrated from the first ground-truth
           pose), then RMSE of ||p_est - p_ref|| with no further alignment (IMUNet's "trajectory
           RMSE", the paper's ATLE).
``kitti``  the KITTI odometry protocol (devkit ``evaluate_odometry.cpp``): from every 10th pose,
           segments of 100, 200, ..., 800 m travelled on the reference; per segment the relative
           pose error E = (P_a^-1 P_b)^-1 (Q_a^-1 Q_b); t_rel = mean ||trans E|| / length (%),
           r_rel = mean angle(E) / length (deg/100 m). Alignment-free.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vibench import geometry
from vibench.api import AlignedPair, Metric, MetricOptions, MetricValue
from vibench.errors import VibenchError


def _position_errors(pair: AlignedPair) -> np.ndarray:
    return np.linalg.norm(pair.est.xyz - pair.ref.xyz, axis=1)


def _rotation_errors_deg(pair: AlignedPair) -> np.ndarray:
    return np.degrees(geometry.angle_between(pair.ref.q, pair.est.q))


class ATE(Metric):
    default_align = "se3"
    primary_stat = "rmse"

    def compute(self, pair: AlignedPair, options: MetricOptions) -> list[MetricValue]:
        return [MetricValue("translation", "m", _position_errors(pair), pair.est.t)]


class ARE(Metric):
    default_align = "se3"
    primary_stat = "rmse"

    def compute(self, pair: AlignedPair, options: MetricOptions) -> list[MetricValue]:
        return [MetricValue("rotation", "deg", _rotation_errors_deg(pair), pair.est.t)]


class MedianAbsolute(Metric):
    default_align = "none"
    primary_stat = "median"

    def compute(self, pair: AlignedPair, options: MetricOptions) -> list[MetricValue]:
        return [
            MetricValue("position", "m", _position_errors(pair), pair.est.t),
            MetricValue("orientation", "deg", _rotation_errors_deg(pair), pair.est.t),
        ]


# ----------------------------------------------------------------------------- relative errors


def pairs_by_frames(n: int, delta: int, all_pairs: bool) -> tuple[np.ndarray, np.ndarray]:
    """evo ``filter_pairs_by_index``."""
    if delta < 1:
        raise VibenchError(f"`delta` in frames must be a positive integer, got {delta}")
    if all_pairs:
        i = np.arange(max(n - delta, 0))
        return i, i + delta
    ids = np.arange(0, n, delta)
    return ids[:-1], ids[1:]


def pairs_by_path(
    xyz: np.ndarray, delta: float, tol: float, all_pairs: bool
) -> tuple[np.ndarray, np.ndarray]:
    """evo ``filter_pairs_by_path``: pairs ``delta`` metres apart along the travelled path.

    Consecutive mode starts the next pair where the previous one ended; all-pairs mode takes,
    from every pose, the later pose whose path distance is closest to ``delta`` and keeps it if
    within ``tol`` (absolute, metres).
    """
    if delta <= 0:
        raise VibenchError(f"`delta` in metres must be positive, got {delta}")
    steps = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    dist = np.concatenate(([0.0], np.cumsum(steps)))
    n = len(dist)
    if all_pairs:
        i = np.arange(n - 1)
        target = dist[i] + delta
        above = np.searchsorted(dist, target, side="left")
        lo = np.clip(above - 1, i + 1, n - 1)
        hi = np.clip(above, i + 1, n - 1)
        err_lo = np.abs((dist[lo] - dist[i]) - delta)  # evaluated as evo does, for equal ties
        err_hi = np.abs((dist[hi] - dist[i]) - delta)
        j = np.where(err_lo <= err_hi, lo, hi)
        # evo's argmin takes the first of equal distances (poses without motion)
        j = np.maximum(np.searchsorted(dist, dist[j], side="left"), i + 1)
        ok = np.abs((dist[j] - dist[i]) - delta) <= tol
        return i[ok], j[ok]
    ids = [0]
    start = 0.0
    while True:
        k = int(np.searchsorted(dist, start + delta, side="left"))
        # evo accumulates step lengths from the last pair start; equal up to rounding.
        if k >= n:
            break
        if k <= ids[-1]:
            k = ids[-1] + 1
        ids.append(k)
        start = float(dist[k])
    a = np.asarray(ids)
    return a[:-1], a[1:]


def relative_errors(
    ref_xyz: np.ndarray,
    ref_q: np.ndarray,
    est_xyz: np.ndarray,
    est_q: np.ndarray,
    i: np.ndarray,
    j: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Translation norm (m) and angle (rad) of ``E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`` per pair."""
    dp_ref, dq_ref = geometry.relative(ref_xyz[i], ref_q[i], ref_xyz[j], ref_q[j])
    dp_est, dq_est = geometry.relative(est_xyz[i], est_q[i], est_xyz[j], est_q[j])
    # trans(E) = R(dq_ref)^T (dp_est - dp_ref); its norm is the norm of the difference.
    t_err = np.linalg.norm(dp_est - dp_ref, axis=1)
    r_err = geometry.angle_between(dq_ref, dq_est)
    return t_err, r_err


class _RelativeBase(Metric):
    default_align = "none"
    primary_stat = "rmse"
    relative = True

    def pairs(self, pair: AlignedPair, options: MetricOptions) -> tuple[np.ndarray, np.ndarray]:
        delta = 1.0 if options.delta is None else options.delta
        source = pair.ref if options.pairs_from_reference else pair.est
        if options.delta_unit == "frames":
            if float(delta) != int(delta):
                raise VibenchError(f"`delta` must be an integer number of frames, got {delta}")
            i, j = pairs_by_frames(len(source), int(delta), options.all_pairs)
        elif options.delta_unit == "m":
            i, j = pairs_by_path(
                source.xyz, float(delta), float(delta) * options.delta_tol, options.all_pairs
            )
        else:
            from vibench.errors import UnknownNameError

            raise UnknownNameError("delta unit", options.delta_unit, ("frames", "m"))
        if len(i) == 0:
            raise VibenchError(
                f"delta {delta} {options.delta_unit} gives no pose pairs over {len(source)} "
                "matched poses; use a smaller `delta`"
            )
        return i, j

    def _errors(self, pair: AlignedPair, options: MetricOptions) -> tuple[np.ndarray, ...]:
        i, j = self.pairs(pair, options)
        t_err, r_err = relative_errors(pair.ref.xyz, pair.ref.q, pair.est.xyz, pair.est.q, i, j)
        return t_err, np.degrees(r_err), pair.est.t[j]


class RPE(_RelativeBase):
    def compute(self, pair: AlignedPair, options: MetricOptions) -> list[MetricValue]:
        t_err, _, stamps = self._errors(pair, options)
        return [MetricValue("translation", "m", t_err, stamps)]


class RRE(_RelativeBase):
    def compute(self, pair: AlignedPair, options: MetricOptions) -> list[MetricValue]:
        _, r_err, stamps = self._errors(pair, options)
        return [MetricValue("rotation", "deg", r_err, stamps)]


class MedianRelative(_RelativeBase):
    """The paper's Δe_med,p and Δe_med,q: consecutive matched poses (delta fixed to 1 frame)."""

    primary_stat = "median"
    relative = False

    def compute(self, pair: AlignedPair, options: MetricOptions) -> list[MetricValue]:
        n = len(pair.est)
        if n < 2:
            raise VibenchError("rel needs at least 2 matched poses")
        i, j = np.arange(n - 1), np.arange(1, n)
        t_err, r_err = relative_errors(pair.ref.xyz, pair.ref.q, pair.est.xyz, pair.est.q, i, j)
        stamps = pair.est.t[j]
        return [
            MetricValue("position", "m", t_err, stamps),
            MetricValue("orientation", "deg", np.degrees(r_err), stamps),
        ]


class ATLE(Metric):
    default_align = "origin"
    primary_stat = "rmse"

    def compute(self, pair: AlignedPair, options: MetricOptions) -> list[MetricValue]:
        return [MetricValue("translation", "m", _position_errors(pair), pair.est.t)]


KITTI_LENGTHS = (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)
KITTI_STEP = 10


def kitti_segments(
    ref_xyz: np.ndarray, lengths: Sequence[float] = KITTI_LENGTHS, step: int = KITTI_STEP
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """KITTI devkit segments: (first, last, length) for every ``step``-th first frame and length.

    ``last`` is the first frame whose travelled distance exceeds ``dist[first] + length``.
    """
    steps = np.linalg.norm(np.diff(ref_xyz, axis=0), axis=1)
    dist = np.concatenate(([0.0], np.cumsum(steps)))
    firsts = np.arange(0, len(dist), step)
    out_first: list[np.ndarray] = []
    out_last: list[np.ndarray] = []
    out_len: list[np.ndarray] = []
    for length in lengths:
        last = np.searchsorted(dist, dist[firsts] + length, side="right")
        ok = last < len(dist)
        out_first.append(firsts[ok])
        out_last.append(last[ok])
        out_len.append(np.full(int(ok.sum()), length))
    # devkit order: by first frame, then by length
    first = np.concatenate(out_first)
    last = np.concatenate(out_last)
    seg_len = np.concatenate(out_len)
    order = np.lexsort((seg_len, first))
    return first[order], last[order], seg_len[order]


class KITTI(Metric):
    default_align = "none"
    primary_stat = "mean"

    def compute(self, pair: AlignedPair, options: MetricOptions) -> list[MetricValue]:
        first, last, seg_len = kitti_segments(pair.ref.xyz)
        if len(first) == 0:
            raise VibenchError(
                f"kitti needs a reference path longer than {KITTI_LENGTHS[0]:.0f} m; this one is "
                f"{pair.ref.path_length():.1f} m"
            )
        t_err, r_err = relative_errors(pair.ref.xyz, pair.ref.q, pair.est.xyz, pair.est.q, first, last)
        stamps = pair.est.t[first]
        extra = {"segments": int(len(first))}
        return [
            MetricValue("translation", "%", 100.0 * t_err / seg_len, stamps, extra),
            MetricValue("rotation", "deg/100m", np.degrees(r_err) / seg_len * 100.0, stamps, extra),
        ]
