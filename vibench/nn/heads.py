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
