"""SO(3) helpers of the solver: exponential and logarithm maps (rotation vectors, radians, xyzw
quaternions), the skew matrix and the inverse right Jacobian."""

from __future__ import annotations

import numpy as np

from vibench import geometry
from vibench.pgo.constants import SMALL

Array = np.ndarray


def so3_exp(phi: Array) -> Array:
    """Unit quaternions (xyzw) of rotation vectors ``phi`` (..., 3)."""
    phi = np.asarray(phi, dtype=float)
    theta = np.linalg.norm(phi, axis=-1, keepdims=True)
    small = theta < SMALL
    safe = np.where(small, 1.0, theta)
    k = np.where(small, 0.5 - theta**2 / 48.0, np.sin(0.5 * theta) / safe)
    return np.concatenate([k * phi, np.cos(0.5 * theta)], axis=-1)


def so3_log(q: Array) -> Array:
    """Rotation vectors (..., 3) of unit quaternions (xyzw), angle in ``[0, pi]`` (sign-safe)."""
    q = geometry.canonical(q)
    v = q[..., :3]
    w = q[..., 3:4]
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    small = n < SMALL
    safe_n = np.where(small, 1.0, n)
    safe_w = np.where(small, w, 1.0)  # w ~ 1 where n is small
    k = np.where(small, 2.0 / safe_w * (1.0 - n**2 / (3.0 * safe_w**2)), 2.0 * np.arctan2(n, w) / safe_n)
    return k * v


def skew(v: Array) -> Array:
    out = np.zeros(v.shape[:-1] + (3, 3))
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    out[..., 0, 1], out[..., 0, 2] = -z, y
    out[..., 1, 0], out[..., 1, 2] = z, -x
    out[..., 2, 0], out[..., 2, 1] = -y, x
    return out


def jr_inv(phi: Array) -> Array:
    """Inverse right Jacobian of SO(3): ``Log(Exp(phi) Exp(d)) ≈ phi + J_r^-1(phi) d``."""
    theta = np.linalg.norm(phi, axis=-1)
    small = theta < 1e-4
    t = np.where(small, 1.0, theta)
    c = np.where(small, 1.0 / 12.0 + theta**2 / 720.0, 1.0 / t**2 - (1.0 + np.cos(t)) / (2.0 * t * np.sin(t)))
    k = skew(phi)
    return np.eye(3) + 0.5 * k + c[:, None, None] * mm_product(k, k)


def tt_product(x: Array, y: Array) -> Array:
    """Batched ``x_k^T y_k`` of small matrices (a sum of outer products: for 3x3 blocks this is
    several times faster than ``np.matmul``, whose per-matrix overhead dominates)."""
    out = x[:, 0, :, None] * y[:, 0, None, :]
    for a in range(1, x.shape[1]):
        out += x[:, a, :, None] * y[:, a, None, :]
    return out


def mm_product(x: Array, y: Array) -> Array:
    """Batched ``x_k y_k`` of small matrices."""
    out = x[:, :, 0, None] * y[:, 0, None, :]
    for a in range(1, x.shape[2]):
        out += x[:, :, a, None] * y[:, a, None, :]
    return out
