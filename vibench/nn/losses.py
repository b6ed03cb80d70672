"""Losses and error measures of the baselines and fusion methods (quaternions xyzw; the
quaternion algebra they use is :mod:`vibench.nn.quaternions`)."""

from __future__ import annotations

import torch
from torch import nn

from vibench.nn.quaternions import canonical_quat, normalize_quat, quat_conj, quat_mul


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
