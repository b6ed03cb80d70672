"""Regression heads: poses from 1-D features."""

from __future__ import annotations

import torch
from torch import nn


class PoseHead(nn.Module):
    """PoseNet's head: FC ``hidden`` (ReLU, dropout) then two parallel FCs, position (3) and
    quaternion (4, xyzw). ``hidden=None`` regresses directly from the features (IMUNet)."""

    def __init__(self, in_dim: int, hidden: int | None = 2048, dropout: float = 0.5) -> None:
        super().__init__()
        if hidden is None:
            self.fc = None
            width = in_dim
        else:
            self.fc = nn.Linear(in_dim, hidden)
            width = hidden
        self.dropout = nn.Dropout(dropout)
        self.fc_p = nn.Linear(width, 3)
        self.fc_q = nn.Linear(width, 4)

    def hidden(self, x: torch.Tensor) -> torch.Tensor:
        """The features the two output FCs read (PoseNet's 2048-d localisation feature)."""
        if self.fc is not None:
            x = self.dropout(torch.relu(self.fc(x)))
        return x

    def outputs(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.fc_p(h), self.fc_q(h)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.outputs(self.hidden(x))


def identity_bias_(head: PoseHead) -> PoseHead:
    """Start the quaternion output at the identity rotation (w = 1), a sane prior for Δq."""
    with torch.no_grad():
        head.fc_q.bias.zero_()
        head.fc_q.bias[3] = 1.0
    return head


class VarianceHead(nn.Module):
    """A per-axis log-variance that trains at any unit scale: ``log s² + Linear(f)``.

    ``s²`` (buffer ``err_var``) is the running mean of the squared errors of the mean prediction,
    per axis, fed by :meth:`observe` during training (the first call sets it, later calls move it
    by ``momentum``); the linear layer starts at zero, so the head starts calibrated on average and
    learns only which samples are harder or easier than that. With a plain ``Linear`` the
    log-variance would start at 0 (a variance of 1 in the loss's units) and, with errors of
    millimetres, need tens of thousands of Adam steps to reach them -- untrainable in a
    fine-tune.

    ``calib`` (buffer, per axis, 1 until set) is a post-hoc scale of the predicted variance that
    its owner fits on held-out data (:meth:`fit_scale`); it is saved with the weights and does not
    enter the training loss.
    """

    def __init__(self, in_dim: int, dims: int = 3, momentum: float = 0.05) -> None:
        super().__init__()
        self.fc = nn.Linear(in_dim, dims)
        nn.init.zeros_(self.fc.weight)
        nn.init.zeros_(self.fc.bias)
        self.momentum = momentum
        self.register_buffer("err_var", torch.ones(dims))
        self.register_buffer("observed", torch.zeros((), dtype=torch.bool))
        self.register_buffer("calib", torch.ones(dims))

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        return torch.log(self.err_var) + self.fc(f)

    @torch.no_grad()
    def observe(self, sq_err: torch.Tensor) -> None:
        """Update the running error variance from squared errors ``(..., dims)``."""
        flat = sq_err.detach().reshape(-1, sq_err.shape[-1]).float()
        flat = flat[torch.isfinite(flat).all(-1)]
        if len(flat) == 0:
            return
        batch = flat.mean(0).clamp_min(1e-12)
        if not bool(self.observed):
            self.err_var.copy_(batch)
            self.observed.fill_(True)
        else:
            self.err_var.mul_(1.0 - self.momentum).add_(self.momentum * batch)

    @torch.no_grad()
    def fit_scale(self, sq_err: torch.Tensor, var: torch.Tensor) -> torch.Tensor:
        """Rescale ``calib`` so that variances ``var`` (N, dims), predicted with the current
        ``calib``, fit the squared errors ``sq_err`` (N, dims): per axis, the scale minimising the
        Gaussian negative log-likelihood is ``mean(sq_err / var)``. Returns the factor applied."""
        ratio = (sq_err.double() / var.double().clamp_min(1e-30)).mean(0)
        ok = torch.isfinite(ratio) & (ratio > 0)
        factor = torch.where(ok, ratio, torch.ones_like(ratio)).to(self.calib.dtype)
        self.calib.mul_(factor)
        return factor
