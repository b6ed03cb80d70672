"""Gyroscope integration: the body rotation between two stamps from raw angular-rate samples.

The angular rate is taken as linear in time between consecutive samples (and linearly
interpolated at the two ends of an interval, held constant outside the stream). Each piece is one
rotation vector of the second-order Magnus expansion,

    theta = (w_0 + w_1) dt / 2 + (w_0 x w_1) dt^2 / 12,

exact when the rate keeps its axis over the piece; for a rate that turns its axis, the first
neglected Magnus term is O(dt^5) per piece. Pieces compose by right multiplication,
``q(t + dt) = q(t) exp(theta)``, since the gyroscope measures the body-frame rate. The result of
an interval from ``t_a`` to ``t_b`` is
``q_a^-1 q_b`` in the frame of ``a`` (vibench's relative-pose convention), when the IMU frame is
the body frame of the ground truth (EuRoC and the synthetic data: ``T_BS`` = identity).

Stamps are int64 nanoseconds; they are made relative to the first IMU stamp as integers before
any float arithmetic, so EuRoC's 1.4e18 ns clocks lose no precision.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from vibench import geometry


def rotation_steps(t_s: np.ndarray, rate: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(..., N - 1, 3)`` of the pieces between consecutive nodes (seconds
    ``(..., N)``, rates ``(..., N, 3)`` rad/s), second-order Magnus expansion."""
    dt = np.diff(t_s, axis=-1)[..., None]
    w0, w1 = rate[..., :-1, :], rate[..., 1:, :]
    return (w0 + w1) * (dt / 2) + np.cross(w0, w1) * (dt**2 / 12)


def integrate_gyro(
    imu_t_ns: np.ndarray, gyro: np.ndarray, t_a_ns: np.ndarray, t_b_ns: np.ndarray
) -> np.ndarray:
    """Per interval ``(t_a, t_b)`` the rotation ``q_a^-1 q_b`` (xyzw, ``w >= 0``) integrated from
    the raw ``gyro`` samples (rad/s) at ``imu_t_ns``; an empty or reversed interval is the
    identity. Vectorised over intervals: ``(K,)`` stamps -> ``(K, 4)``."""
    imu_t_ns = np.asarray(imu_t_ns, dtype=np.int64)
    t_a = np.atleast_1d(np.asarray(t_a_ns, dtype=np.int64))
    t_b = np.maximum(np.atleast_1d(np.asarray(t_b_ns, dtype=np.int64)), t_a)
    out = np.tile([0.0, 0.0, 0.0, 1.0], (len(t_a), 1))
    if len(imu_t_ns) == 0 or len(t_a) == 0:
        return out
    ref = imu_t_ns[0]
    first = np.searchsorted(imu_t_ns, t_a, side="right")  # first sample after t_a
    stop = np.searchsorted(imu_t_ns, t_b, side="left")  # first sample at or after t_b
    inside = np.maximum(stop - first, 0)
    width = int(inside.max()) + 2
    # nodes: t_a, the samples strictly inside, t_b (repeated to pad: zero-length pieces)
    j = np.arange(width - 2)
    picks = np.minimum(first[:, None] + j, len(imu_t_ns) - 1)
    nodes = np.where(j < inside[:, None], imu_t_ns[picks] - ref, (t_b - ref)[:, None])
    nodes = np.concatenate([(t_a - ref)[:, None], nodes, (t_b - ref)[:, None]], axis=1)
    x = (imu_t_ns - ref).astype(np.float64)
    t_s = nodes.astype(np.float64)
    rate = np.stack([np.interp(t_s, x, gyro[:, k]) for k in range(3)], axis=-1)
    steps = rotation_steps(t_s * 1e-9, rate)
    quats = Rotation.from_rotvec(steps.reshape(-1, 3)).as_quat().reshape(len(t_a), width - 1, 4)
    for k in range(width - 1):  # few pieces per interval; vectorised over the intervals
        out = geometry.mul(out, quats[:, k])
    return geometry.canonical(geometry.normalize(out))
