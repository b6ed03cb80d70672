"""Gyroscope integration: the body rotation between two stamps from raw angular-rate samples.

The angular rate is taken as linear in time between consecutive samples (and linearly
interpolated at the two ends of an interval, held constant outside the stream). Each piece is one
rotation vector of the second-order Magnus expansion,

    theta = (w_0 + w_1) dt / 2 + (w_0 x w_1) dt^2 / 12,

exact when the rate keeps its axis over the piece; for a rate that turns its axis, the first
neglected Magnus term is O(dt^5) per piece. Pieces compose by right multiplication,
``q(t + dt) = q(t) exp(theta)``, since the gyroscope measures the body-frame rate. The result of
an interval from ``t_a`` to ``t_b`` is
``q_a^-1 q_b`` in the frame of the samples at ``a`` (vibench's relative-pose convention).

Frames. The gyroscope measures in its own frame S; the ground truth is the pose of a body frame B
(``T_WB``), and the IMU's ``T_BS`` (``imu0/sensor.yaml``) maps S to B. The rotation of B over an
interval is the sensor's conjugated by the extrinsic, ``dR_B = R_BS dR_S R_BS^T``, which is what
integrating the rates rotated into the body frame, ``w_B = R_BS w_S``, gives exactly (the Magnus
terms are equivariant under a constant rotation): :func:`body_rates` does that before every
comparison with ground truth (:attr:`vibench.samples.SequenceData.gyro_preintegration`), so
the references and the gyro-residual models compare rotations of one frame. EuRoC, TUM-VI and the
synthetic data have ``T_BS`` = identity for the IMU (their ground truth is the IMU's pose);
PennCOSYVIO's ground truth is the rig's, and its IMU extrinsic is applied where ``imu.yaml`` gives it
(docs/datasets.md).

Stamps are int64 nanoseconds; they are made relative to the first IMU stamp as integers before
any float arithmetic, so EuRoC's 1.4e18 ns clocks lose no precision.

A constant gyroscope bias ``b`` (subtracted from every sample) changes an interval's rotation to
first order as ``q(b) = q(0) exp(J b)`` (right perturbation, Forster et al. 2017's
preintegration): :func:`integrate_gyro_jacobian` gives ``J`` with the rotation, and
:func:`bias_normal_equations` / :func:`solve_bias` fit the bias that best explains ground-truth
rotations by linear least squares (VINS-Mono's gyroscope-bias initialisation, over a whole
training split). The first-order model is exact to O((b dt)^2): 4e-7 rad for V1_01's 0.08 rad/s
bias over 20 Hz frame intervals (tests/test_references.py).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from vibench import geometry


def body_rates(gyro: np.ndarray, T_BS: np.ndarray | None) -> np.ndarray:
    """Angular rates ``(N, 3)`` measured in the sensor frame, expressed in the body frame:
    ``w_B = R_BS w_S`` with ``R_BS`` the rotation of the sensor-to-body extrinsic ``T_BS``
    (4x4; None or the identity: the rates as they are)."""
    gyro = np.asarray(gyro, dtype=np.float64)
    if T_BS is None:
        return gyro
    R_BS = np.asarray(T_BS, dtype=np.float64)[:3, :3]
    if np.array_equal(R_BS, np.eye(3)):
        return gyro
    return gyro @ R_BS.T


def rotation_steps(t_s: np.ndarray, rate: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(..., N - 1, 3)`` of the pieces between consecutive nodes (seconds
    ``(..., N)``, rates ``(..., N, 3)`` rad/s), second-order Magnus expansion."""
    dt = np.diff(t_s, axis=-1)[..., None]
    w0, w1 = rate[..., :-1, :], rate[..., 1:, :]
    return (w0 + w1) * (dt / 2) + np.cross(w0, w1) * (dt**2 / 12)


def _pieces(
    imu_t_ns: np.ndarray, gyro: np.ndarray, t_a_ns: np.ndarray, t_b_ns: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The Magnus pieces of each interval: rotation vectors ``(K, P, 3)`` and durations ``(K, P)``
    in seconds (zero-length pieces pad the shorter intervals)."""
    imu_t_ns = np.asarray(imu_t_ns, dtype=np.int64)
    t_a = np.atleast_1d(np.asarray(t_a_ns, dtype=np.int64))
    t_b = np.maximum(np.atleast_1d(np.asarray(t_b_ns, dtype=np.int64)), t_a)
    if len(imu_t_ns) == 0 or len(t_a) == 0:
        return np.zeros((len(t_a), 0, 3)), np.zeros((len(t_a), 0))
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
    return rotation_steps(t_s * 1e-9, rate), np.diff(t_s, axis=-1) * 1e-9


def integrate_gyro(
    imu_t_ns: np.ndarray, gyro: np.ndarray, t_a_ns: np.ndarray, t_b_ns: np.ndarray
) -> np.ndarray:
    """Per interval ``(t_a, t_b)`` the rotation ``q_a^-1 q_b`` (xyzw, ``w >= 0``) integrated from
    the raw ``gyro`` samples (rad/s) at ``imu_t_ns``; an empty or reversed interval is the
    identity. Vectorised over intervals: ``(K,)`` stamps -> ``(K, 4)``."""
    return integrate_gyro_jacobian(imu_t_ns, gyro, t_a_ns, t_b_ns, jacobian=False)[0]


def integrate_gyro_jacobian(
    imu_t_ns: np.ndarray,
    gyro: np.ndarray,
    t_a_ns: np.ndarray,
    t_b_ns: np.ndarray,
    *,
    jacobian: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`integrate_gyro`'s rotations ``(K, 4)`` and their bias Jacobians ``(K, 3, 3)``: the
    rotation of the samples minus a bias ``b`` is ``q exp(J b)`` to first order. For piece ``k``
    of rotation ``theta_k`` and duration ``dt_k``, ``J = -sum_k R_after(k)^T J_r(theta_k) dt_k``,
    ``R_after(k)`` the rotation of the pieces after ``k`` and ``J_r`` SO(3)'s right Jacobian."""
    steps, dt = _pieces(imu_t_ns, gyro, t_a_ns, t_b_ns)
    k_int, width = steps.shape[:2]
    out = np.tile([0.0, 0.0, 0.0, 1.0], (k_int, 1))
    jac = np.zeros((k_int, 3, 3))
    if width == 0:
        return out, jac
    rot = Rotation.from_rotvec(steps.reshape(-1, 3))
    quats = rot.as_quat().reshape(k_int, width, 4)
    for k in range(width):  # few pieces per interval; vectorised over the intervals
        out = geometry.mul(out, quats[:, k])
    if jacobian:
        mats = rot.as_matrix().reshape(k_int, width, 3, 3)
        after = np.tile(np.eye(3), (k_int, 1, 1))
        for k in reversed(range(width)):
            jr = geometry.right_jacobian(steps[:, k])
            jac -= np.einsum("kji,kjl->kil", after, jr) * dt[:, k, None, None]
            after = mats[:, k] @ after
    return geometry.canonical(geometry.normalize(out)), jac


def bias_normal_equations(
    q_int: np.ndarray, jac: np.ndarray, q_true: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(J^T J, J^T r)`` summed over intervals, ``r = log(q_int^-1 q_true)``: the normal equations
    of the constant bias that best explains the true rotations ``q_true`` of intervals whose raw
    integration is ``q_int`` with bias Jacobians ``jac`` (add them up over batches, then
    :func:`solve_bias`)."""
    r = geometry.so3_log(geometry.mul(geometry.conj(q_int), q_true))
    return np.einsum("kji,kjl->il", jac, jac), np.einsum("kji,kj->i", jac, r)


def solve_bias(jtj: np.ndarray, jtr: np.ndarray) -> np.ndarray:
    """The least-squares bias ``(3,)`` rad/s from summed normal equations."""
    return np.linalg.solve(jtj, jtr)


def apply_bias(q_int: np.ndarray, jac: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """The rotations of the samples minus ``bias``, to first order: ``q_int exp(J bias)``."""
    delta = geometry.so3_exp(np.einsum("kij,j->ki", jac, bias))
    return geometry.canonical(geometry.normalize(geometry.mul(q_int, delta)))


def bias_columns(bias: np.ndarray) -> dict[str, float]:
    """A gyroscope bias ``(3,)`` rad/s as the ``metrics.csv`` columns ``gyro_bias_x/y/z``."""
    return {f"gyro_bias_{axis}": float(v) for axis, v in zip("xyz", bias, strict=True)}
