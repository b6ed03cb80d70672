"""Learned corrections to inertial integration: the network adds to the physics instead of
relearning it.

``imunet-residual`` (rpr, IMU only) is IMUNet with the gyroscope integration inside the model.
Its encoder and its Δp head are IMUNet's (the same window, samples, loss and presets); its Δq is
the interval's preintegrated raw gyroscope (``gyro_dq``, what the ``gyro-integration`` reference
predicts) corrected twice, through the rotation's bias Jacobian ``J`` (``gyro_dq_jac``):

    Δq = gyro_dq ⊗ exp(J b + r(x))

``b`` is a learned constant gyroscope bias (rad/s, one per run: the device's) and ``r(x)`` a
learned residual rotation, a linear head on IMUNet's feature of the window. Both start at zero,
so the untrained model *is* gyro integration and training can only add to it (Brossard et al.
2020 learn a gyro correction the same way, for attitude; TLIO learns displacement on top of
integrated rotation). Within the ``quick`` budget ``b`` moves little: at a fixed frame rate the
residual head's constant term is the same correction and learns it faster (benchmarks/README.md,
``experiments/inertial.yaml``). Where it departs from the paper: the paper's IMUNet regresses Δq
from the window alone; this model is not the paper's and is a row of its own.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from vibench.api import Batch, ModelContext, SampleSpec
from vibench.inertial import bias_columns
from vibench.methods.baselines import IMUNet, IMUWindow, RelativeBaseline
from vibench.nn.backbones import IMUEncoder
from vibench.nn.losses import HomoscedasticLoss
from vibench.nn.model import WithLoss
from vibench.nn.quaternions import quat_exp, quat_mul


class ResidualIMUNetNet(nn.Module):
    """IMUNet's encoder and Δp head; Δq = the integrated gyroscope corrected by a learned bias
    and a learned residual rotation (both zero at the start)."""

    def __init__(self, dropout: float = 0.25, width: float = 1.0) -> None:
        super().__init__()
        self.encoder = IMUEncoder(128, dropout, width)
        self.fc_p = nn.Linear(self.encoder.out_channels, 3)
        self.fc_r = nn.Linear(self.encoder.out_channels, 3)
        nn.init.zeros_(self.fc_r.weight)
        nn.init.zeros_(self.fc_r.bias)
        self.gyro_bias = nn.Parameter(torch.zeros(3))  # rad/s

    def forward(
        self, gyro: torch.Tensor, accel: torch.Tensor, gyro_dq: torch.Tensor, gyro_dq_jac: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.encoder(gyro, accel)
        correction = (gyro_dq_jac @ self.gyro_bias.to(gyro_dq_jac.dtype)) + self.fc_r(h)
        return self.fc_p(h), quat_mul(gyro_dq, quat_exp(correction))


ResidualIMUNetModel = WithLoss[ResidualIMUNetNet, HomoscedasticLoss]


class IMUNetResidual(IMUWindow, RelativeBaseline[ResidualIMUNetModel]):
    """RPR_I on the physics: IMUNet's Δp; Δq the integrated gyroscope with a learned bias and a
    learned residual rotation (see the module docstring)."""

    # IMUNet's options, search space and presets: the same training, only the model differs
    options = IMUNet.options
    search_space = IMUNet.search_space
    presets = IMUNet.presets

    def sample_spec(self) -> SampleSpec:
        return SampleSpec("rpr_i", {**self.window_options(), "gyro_rotation": True})

    def build(self, context: ModelContext) -> ResidualIMUNetModel:
        self.context = context
        net = ResidualIMUNetNet(self.opts["dropout"], self.opts["width"])
        return WithLoss(net, HomoscedasticLoss(0.0, 0.0))

    def forward(self, model: ResidualIMUNetModel, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        return model(batch["gyro"], batch["accel"], batch["gyro_dq"], batch["gyro_dq_jac"])

    def end_epoch(
        self, model: ResidualIMUNetModel, train: torch.utils.data.Dataset[Any], device: torch.device
    ) -> dict[str, float]:
        """The learned gyroscope bias, for the epoch's ``metrics.csv`` row (rad/s)."""
        return bias_columns(model.net.gyro_bias.detach().cpu().numpy())
