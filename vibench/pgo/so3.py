"""SO(3) helpers of the solver: the inverse right Jacobian and batched small-matrix products; the
exponential and logarithm maps and the skew matrix are :mod:`vibench.geometry`'s."""

from __future__ import annotations

import numpy as np

from vibench.geometry import skew, so3_exp, so3_log

__all__ = ["jr_inv", "mm_product", "skew", "so3_exp", "so3_log", "tt_product"]

Array = np.ndarray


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
