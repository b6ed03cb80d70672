"""Losses of the baselines and fusion methods (quaternions xyzw)."""

from __future__ import annotations

import torch
from torch import nn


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
    return torch.stack((
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ), dim=-1)


def quat_conj(q: torch.Tensor) -> torch.Tensor:
    return torch.cat([-q[..., :3], q[..., 3:]], dim=-1)


def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """``R(q) v`` for unit quaternions ``q`` (..., 4 xyzw) and vectors ``v`` (..., 3)."""
    u, w = q[..., :3], q[..., 3:]
    t = 2.0 * torch.cross(u, v, dim=-1)
    return v + w * t + torch.cross(u, t, dim=-1)


def relative_pose(p_a: torch.Tensor, q_a: torch.Tensor, p_b: torch.Tensor,
                  q_b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Pose of b in frame a: ``dp = R_a^T (p_b - p_a)``, ``dq = q_a^-1 q_b`` (canonical, w >= 0)."""
    qa = normalize_quat(q_a)
    dp = quat_rotate(quat_conj(qa), p_b - p_a)
    return dp, canonical_quat(quat_mul(quat_conj(qa), normalize_quat(q_b)))


def position_errors(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Euclidean distance per element (the last dimension is the vector)."""
    return (pred - target).norm(dim=-1)


def position_distance(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean Euclidean distance."""
    return position_errors(pred, target).mean()


def quaternion_errors(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """||q̂/|q̂| - q|| per element, with the sign of q̂ chosen closest to q (q and -q are one
    rotation)."""
    qn = normalize_quat(pred)
    return torch.minimum((qn - target).norm(dim=-1), (qn + target).norm(dim=-1))


def quaternion_distance(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean of :func:`quaternion_errors`."""
    return quaternion_errors(pred, target).mean()


def quaternion_multiplicative_errors(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """IMUNet's QME per element: the mean of |2 vec(q̂/|q̂| * conj(q))| over the 3 vector parts."""
    e = canonical_quat(quat_mul(normalize_quat(pred), quat_conj(target)))
    return (2.0 * e[..., :3]).abs().mean(-1)


def quaternion_multiplicative_error(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """IMUNet's QME: mean |2 vec(q̂/|q̂| * conj(q))| (elementwise, over the 3 vector parts)."""
    return quaternion_multiplicative_errors(pred, target).mean()


def quaternion_angle(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Rotation angle (rad) between normalised ``pred`` and ``target``, per sample."""
    e = quat_mul(quat_conj(target), normalize_quat(pred))
    return 2.0 * torch.atan2(e[..., :3].norm(dim=-1), e[..., 3].abs())


class HomoscedasticLoss(nn.Module):
    """Kendall & Cipolla's learned weighting: ``L_p exp(-s_x) + s_x + L_q exp(-s_q) + s_q``.

    ``s_x`` and ``s_q`` are learnable log-variances, initialised to 0 and -3 (PoseNet); IMUNet
    initialises both to 0.
    """

    def __init__(self, s_x: float = 0.0, s_q: float = -3.0) -> None:
        super().__init__()
        self.s_x = nn.Parameter(torch.tensor(float(s_x)))
        self.s_q = nn.Parameter(torch.tensor(float(s_q)))

    def forward(self, loss_p: torch.Tensor, loss_q: torch.Tensor) -> torch.Tensor:
        return loss_p * torch.exp(-self.s_x) + self.s_x + loss_q * torch.exp(-self.s_q) + self.s_q


def aleatoric_loss(pred: torch.Tensor, target: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
    """Kendall & Gal's heteroscedastic loss ``0.5 exp(-s) (y - y_hat)^2 + 0.5 s`` with ``s`` the
    predicted log-variance per axis, averaged over the last (axis) dimension."""
    return (0.5 * torch.exp(-log_var) * (pred - target) ** 2 + 0.5 * log_var).mean(-1)
