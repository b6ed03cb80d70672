"""Quaternion and rigid-body operations, vectorised over leading axes (numpy only).

Conventions (docs/architecture.md, "Conventions"):

- Quaternions are scalar-last ``(x, y, z, w)``, as in TUM files and scipy. Readers convert at the
  boundary (EuRoC stores ``w`` first).
- A pose is body-to-world ``T_WB``: a point ``x_B`` in the body frame maps to ``R x_B + p``.
- Relative pose from a to b, expressed in frame a: ``dp = R_a^T (p_b - p_a)``, ``dq = q_a^-1 q_b``.
- Rotation angle between two orientations is the angle of ``R_1^T R_2``; computed from the relative
  quaternion as ``2 atan2(|v|, |w|)``, which equals ``2 arccos(|<q_1, q_2>|)`` but keeps full
  precision for small angles and is sign-safe (``q`` and ``-q`` are the same rotation).
"""

from __future__ import annotations

import numpy as np

Array = np.ndarray


def normalize(q: Array) -> Array:
    """Unit quaternions (no check for zero norm: readers reject those)."""
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def canonical(q: Array) -> Array:
    """The sign representative with ``w >= 0``."""
    q = np.asarray(q, dtype=float)
    return np.where(q[..., 3:4] < 0.0, -q, q)


def conj(q: Array) -> Array:
    """Conjugate (= inverse for unit quaternions)."""
    q = np.asarray(q, dtype=float)
    out = q.copy()
    out[..., :3] *= -1.0
    return out


def mul(a: Array, b: Array) -> Array:
    """Hamilton product ``a * b`` of xyzw quaternions (rotation ``b`` first, then ``a``)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        (
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ),
        axis=-1,
    )


def rotate(q: Array, v: Array) -> Array:
    """Rotate vectors ``v`` by unit quaternions ``q`` (``R(q) v``)."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    u = q[..., :3]
    w = q[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def to_matrix(q: Array) -> Array:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions."""
    x, y, z, w = np.moveaxis(normalize(q), -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.stack(
        (
            1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
            2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
            2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy),
        ),
        axis=-1,
    )  # fmt: skip
    return m.reshape(*m.shape[:-1], 3, 3)


def from_matrix(r: Array) -> Array:
    """Unit quaternions (xyzw, ``w >= 0``) of rotation matrices ``(..., 3, 3)``.

    Shepperd's method (the numerically best of the four candidate formulas per matrix), then
    normalisation; near-orthonormal input (text files with 6 decimals) gives the nearest unit
    quaternion of that formula. Pure numpy: no scipy import on the evaluation path.
    """
    r = np.asarray(r, dtype=float)
    m = r.reshape(-1, 3, 3)
    m00, m11, m22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    trace = m00 + m11 + m22
    cand = np.stack([trace, m00, m11, m22], axis=1)
    k = np.argmax(cand, axis=1)
    q = np.empty((len(m), 4))
    # k == 0: w largest
    s0 = np.sqrt(np.maximum(1.0 + trace, 0.0)) * 2.0
    s1 = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 0.0)) * 2.0
    s2 = np.sqrt(np.maximum(1.0 - m00 + m11 - m22, 0.0)) * 2.0
    s3 = np.sqrt(np.maximum(1.0 - m00 - m11 + m22, 0.0)) * 2.0
    with np.errstate(divide="ignore", invalid="ignore"):
        cases = [
            np.stack(
                [
                    (m[:, 2, 1] - m[:, 1, 2]) / s0,
                    (m[:, 0, 2] - m[:, 2, 0]) / s0,
                    (m[:, 1, 0] - m[:, 0, 1]) / s0,
                    0.25 * s0,
                ],
                1,
            ),
            np.stack(
                [
                    0.25 * s1,
                    (m[:, 0, 1] + m[:, 1, 0]) / s1,
                    (m[:, 0, 2] + m[:, 2, 0]) / s1,
                    (m[:, 2, 1] - m[:, 1, 2]) / s1,
                ],
                1,
            ),
            np.stack(
                [
                    (m[:, 0, 1] + m[:, 1, 0]) / s2,
                    0.25 * s2,
                    (m[:, 1, 2] + m[:, 2, 1]) / s2,
                    (m[:, 0, 2] - m[:, 2, 0]) / s2,
                ],
                1,
            ),
            np.stack(
                [
                    (m[:, 0, 2] + m[:, 2, 0]) / s3,
                    (m[:, 1, 2] + m[:, 2, 1]) / s3,
                    0.25 * s3,
                    (m[:, 1, 0] - m[:, 0, 1]) / s3,
                ],
                1,
            ),
        ]
    for j, c in enumerate(cases):
        sel = k == j
        q[sel] = c[sel]
    return canonical(normalize(q)).reshape(*r.shape[:-2], 4)


#: angle (rad) below which the SO(3) maps use their series expansions
SO3_SMALL = 1e-6


def so3_exp(phi: Array) -> Array:
    """Unit quaternions (xyzw) of rotation vectors ``phi`` (..., 3)."""
    phi = np.asarray(phi, dtype=float)
    theta = np.linalg.norm(phi, axis=-1, keepdims=True)
    small = theta < SO3_SMALL
    safe = np.where(small, 1.0, theta)
    k = np.where(small, 0.5 - theta**2 / 48.0, np.sin(0.5 * theta) / safe)
    return np.concatenate([k * phi, np.cos(0.5 * theta)], axis=-1)


def so3_log(q: Array) -> Array:
    """Rotation vectors (..., 3) of unit quaternions (xyzw), angle in ``[0, pi]`` (sign-safe)."""
    q = canonical(q)
    v = q[..., :3]
    w = q[..., 3:4]
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    small = n < SO3_SMALL
    safe_n = np.where(small, 1.0, n)
    safe_w = np.where(small, w, 1.0)  # w ~ 1 where n is small
    k = np.where(small, 2.0 / safe_w * (1.0 - n**2 / (3.0 * safe_w**2)), 2.0 * np.arctan2(n, w) / safe_n)
    return k * v


def skew(v: Array) -> Array:
    """The cross-product matrices ``(..., 3, 3)`` of vectors ``(..., 3)``: ``skew(a) b = a x b``."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    out[..., 0, 1], out[..., 0, 2] = -z, y
    out[..., 1, 0], out[..., 1, 2] = z, -x
    out[..., 2, 0], out[..., 2, 1] = -y, x
    return out


def right_jacobian(phi: Array) -> Array:
    """SO(3)'s right Jacobian ``(..., 3, 3)`` of rotation vectors ``(..., 3)``:
    ``Exp(phi + d) = Exp(phi) Exp(J_r(phi) d)`` to first order in ``d``."""
    theta = np.linalg.norm(phi, axis=-1)[..., None, None]
    small = theta < SO3_SMALL
    t = np.where(small, 1.0, theta)
    c1 = np.where(small, 0.5, (1 - np.cos(t)) / t**2)
    c2 = np.where(small, 1.0 / 6.0, (t - np.sin(t)) / t**3)
    k = skew(phi)
    return np.eye(3) - c1 * k + c2 * (k @ k)


def angle(q: Array) -> Array:
    """Rotation angle in radians of unit quaternions, in ``[0, pi]``."""
    q = np.asarray(q, dtype=float)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., :3], axis=-1), np.abs(q[..., 3]))


def angle_between(q1: Array, q2: Array) -> Array:
    """Angle in radians of ``R_1^T R_2`` for unit quaternions ``q1``, ``q2``."""
    return angle(mul(conj(q1), q2))


def relative(p_a: Array, q_a: Array, p_b: Array, q_b: Array) -> tuple[Array, Array]:
    """Relative pose from a to b in frame a: ``(R_a^T (p_b - p_a), q_a^-1 q_b)``."""
    qa_inv = conj(q_a)
    return rotate(qa_inv, np.asarray(p_b) - np.asarray(p_a)), mul(qa_inv, q_b)


def compose(p_a: Array, q_a: Array, p_ab: Array, q_ab: Array) -> tuple[Array, Array]:
    """``T_a * T_ab``: ``(p_a + R_a p_ab, q_a q_ab)``."""
    return np.asarray(p_a) + rotate(q_a, p_ab), mul(q_a, q_ab)


def slerp(q0: Array, q1: Array, frac: Array) -> Array:
    """Spherical linear interpolation along the shorter arc, vectorised.

    ``frac`` has shape ``(...,)``; fractions are used as given (clamp before if needed).
    """
    q0 = normalize(q0)
    q1 = normalize(q1)
    frac = np.asarray(frac, dtype=float)[..., None]
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0.0, -q1, q1)
    d = np.abs(d)
    close = d > 1.0 - 1e-12
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    sin_theta = np.sin(theta)
    safe = np.where(close, 1.0, sin_theta)
    w0 = np.where(close, 1.0 - frac, np.sin((1.0 - frac) * theta) / safe)
    w1 = np.where(close, frac, np.sin(frac * theta) / safe)
    return normalize(w0 * q0 + w1 * q1)


def rot_z(yaw: float) -> Array:
    """Rotation matrix about the z (gravity) axis."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def se3_matrix(r: Array, t: Array, s: float = 1.0) -> Array:
    """4x4 matrix of ``x -> s R x + t`` (a Sim(3) element when ``s != 1``)."""
    m = np.eye(4)
    m[:3, :3] = s * np.asarray(r, dtype=float)
    m[:3, 3] = np.asarray(t, dtype=float)
    return m
