"""Quaternion algebra on torch tensors (xyzw, scalar last, as :mod:`vibench.geometry` in numpy):
normalisation, sign conventions, products, rotation of vectors and relative poses; batched over
leading dimensions and differentiable."""

from __future__ import annotations

import torch


def normalize_quat(q: torch.Tensor) -> torch.Tensor:
    return q / q.norm(dim=-1, keepdim=True).clamp_min(1e-8)


def canonical_quat(q: torch.Tensor) -> torch.Tensor:
    """Sign representative with w >= 0 (labels use it; predictions are compared sign-safely)."""
    return torch.where(q[..., 3:4] < 0, -q, q)


def sign_continuous(q: torch.Tensor) -> torch.Tensor:
    """Quaternions (B, S, 4) with signs flipped along the S axis so that consecutive ones have a
    non-negative dot product: canonical labels (w >= 0) jump from ``q`` to ``-q`` where a rotation
    crosses 180 degrees, and simple differences ``q_j - q_i`` of such labels would be ~2 instead of ~0."""
    out = [q[:, 0]]
    for i in range(1, q.shape[1]):
        cur = q[:, i]
        dot = (cur * out[-1]).sum(-1, keepdim=True)
        out.append(torch.where(dot < 0, -cur, cur))
    return torch.stack(out, dim=1)


def same_hemisphere(q: torch.Tensor, ref: torch.Tensor) -> torch.Tensor:
    """``q`` or ``-q``, whichever is closer to ``ref`` (elementwise over the leading dims)."""
    return torch.where((q * ref).sum(-1, keepdim=True) < 0, -q, q)


def quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    ax, ay, az, aw = a.unbind(-1)
    bx, by, bz, bw = b.unbind(-1)
    return torch.stack(
        (
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ),
        dim=-1,
    )


def quat_conj(q: torch.Tensor) -> torch.Tensor:
    return torch.cat([-q[..., :3], q[..., 3:]], dim=-1)


def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """``R(q) v`` for unit quaternions ``q`` (..., 4 xyzw) and vectors ``v`` (..., 3)."""
    u, w = q[..., :3], q[..., 3:]
    t = 2.0 * torch.cross(u, v, dim=-1)
    return v + w * t + torch.cross(u, t, dim=-1)


def relative_pose(
    p_a: torch.Tensor, q_a: torch.Tensor, p_b: torch.Tensor, q_b: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Pose of b in frame a: ``dp = R_a^T (p_b - p_a)``, ``dq = q_a^-1 q_b`` (canonical, w >= 0)."""
    qa = normalize_quat(q_a)
    dp = quat_rotate(quat_conj(qa), p_b - p_a)
    return dp, canonical_quat(quat_mul(quat_conj(qa), normalize_quat(q_b)))


def quat_exp(v: torch.Tensor) -> torch.Tensor:
    """Unit quaternions (..., 4 xyzw) of rotation vectors (..., 3): ``exp`` of SO(3),
    differentiable at zero (the identity)."""
    angle = torch.sqrt((v * v).sum(-1, keepdim=True) + 1e-24)
    half = 0.5 * angle
    return torch.cat([v * (torch.sin(half) / angle), torch.cos(half)], dim=-1)
