"""Learned corrections to inertial integration: the network adds to the physics instead of
relearning it.

``imunet-residual`` (rpr, IMU only) is IMUNet with the gyroscope integration inside the model.
Its encoder and its Δp head are IMUNet's (the same window, samples, loss and presets); its Δq is
the interval's preintegrated raw gyroscope (``gyro_dq``, what the ``gyro-integration`` reference
predicts) corrected twice, through the rotation's bias Jacobian ``J`` (``gyro_dq_jac``):

    Δq = gyro_dq ⊗ exp(J b + r(x))

``b`` is a constant gyroscope bias (rad/s, one per run: the device's) and ``r(x)`` a learned
residual rotation, a linear head on IMUNet's feature of the window. Before training
(:meth:`IMUNetResidual.fit_start`) ``b`` is fitted by least squares on the training split's
ground-truth rotations and the Δp head is set to the training mean, so the untrained model *is*
``gyro-calibrated`` (Δq) and constant velocity (Δp): a physics start
(:attr:`vibench.api.Method.physics_start`) that model selection keeps unless a trained epoch
beats it on validation (``selected: epoch 0 = physics start``). ``r`` starts at zero, so training
can only add to the physics (Brossard et al. 2020 learn a gyro correction the same way, for
attitude; TLIO learns displacement on top of integrated rotation). The correction (``b`` and
``r``) learns at ``correction_lr_mult`` x ``lr``: Adam moves each parameter by about its rate
per step whatever the gradient's size, and at ``lr`` 1e-3 one step of ``r``'s constant is
0.057°, several times the calibrated integration's error (benchmarks/README.md,
``experiments/inertial.yaml``). Where it departs from the paper: the paper's IMUNet regresses Δq
from the window alone; this model is not the paper's and is a row of its own.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from vibench.api import Batch, ModelContext, OptimizerLike, SampleSpec, adam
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
        # the physics start's bias (fit_start) and the correction's scale in evaluation, fitted
        # on validation (calibrate: 0 = the physics start's Δq); training always uses the whole
        self.register_buffer("start_bias", torch.zeros(3))
        self.register_buffer("correction_scale", torch.ones(()))

    start_bias: torch.Tensor
    correction_scale: torch.Tensor

    def parts(
        self, gyro: torch.Tensor, accel: torch.Tensor, gyro_dq: torch.Tensor, gyro_dq_jac: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Δp, the physics start's rotation vector ``J b0`` and the correction ``J (b - b0) + r``."""
        h = self.encoder(gyro, accel)
        jac = gyro_dq_jac
        start = jac @ self.start_bias.to(jac.dtype)
        correction = jac @ (self.gyro_bias - self.start_bias).to(jac.dtype) + self.fc_r(h)
        return self.fc_p(h), start, correction

    def forward(
        self, gyro: torch.Tensor, accel: torch.Tensor, gyro_dq: torch.Tensor, gyro_dq_jac: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        dp, start, correction = self.parts(gyro, accel, gyro_dq, gyro_dq_jac)
        scale = 1.0 if self.training else self.correction_scale
        return dp, quat_mul(gyro_dq, quat_exp(start + scale * correction))


#: The correction's scales tried on validation (0: the physics start's Δq)
CORRECTION_SCALES = (0.0, 0.25, 0.5, 0.75, 1.0)


ResidualIMUNetModel = WithLoss[ResidualIMUNetNet, HomoscedasticLoss]

#: The correction's learning rate as a multiple of ``lr`` (chosen on validation: benchmarks/README.md)
CORRECTION_LR_MULT = 0.01


class IMUNetResidual(IMUWindow, RelativeBaseline[ResidualIMUNetModel]):
    """RPR_I on the physics: IMUNet's Δp; Δq the integrated gyroscope with a learned bias and a
    learned residual rotation (see the module docstring)."""

    # IMUNet's options, search space and presets (the same training, only the model differs),
    # and the correction's own learning rate, a multiple of ``lr`` (see fit_start)
    options = {**IMUNet.options, "correction_lr_mult": CORRECTION_LR_MULT}
    search_space = IMUNet.search_space
    presets = IMUNet.presets
    #: untrained (after fit_start) the model is ``gyro-calibrated``: a selection candidate
    physics_start = True

    def sample_spec(self) -> SampleSpec:
        return SampleSpec("rpr_i", {**self.window_options(), "gyro_rotation": True})

    def build(self, context: ModelContext) -> ResidualIMUNetModel:
        self.context = context
        net = ResidualIMUNetNet(self.opts["dropout"], self.opts["width"])
        return WithLoss(net, HomoscedasticLoss(0.0, 0.0))

    def configure_optimizer(self, model: ResidualIMUNetModel, lr: float) -> OptimizerLike:
        """Adam; the correction (bias and residual rotation head) at ``correction_lr_mult`` x
        ``lr``: Adam moves each parameter by about its rate per step whatever the gradient's
        size, and the correction's parameters are rotations (rad, rad/s): at ``lr`` 1e-3 one step
        of the residual's constant is 0.057 deg, five times the calibrated integration's error."""
        net = model.net
        correction = [net.gyro_bias, *net.fc_r.parameters()]
        ids = {id(p) for p in correction}
        rest = [p for p in model.parameters() if id(p) not in ids]
        mult = float(self.opts["correction_lr_mult"])
        groups: list[dict[str, Any]] = [{"params": rest}, {"params": correction, "lr": lr * mult}]
        return adam(groups, lr)

    def fit_start(
        self, model: ResidualIMUNetModel, train: torch.utils.data.Dataset[Any], device: torch.device
    ) -> dict[str, float]:
        """The physics start: the gyroscope bias fitted by least squares on the training split's
        ground-truth rotations (``gyro-calibrated``'s) and the Δp head at the training mean
        (constant velocity's, weights zero), so the untrained model is ``gyro-calibrated``."""
        from vibench.inertial import bias_normal_equations, solve_bias

        jtj, jtr = np.zeros((3, 3)), np.zeros(3)
        sum_dp, n = np.zeros(3), 0
        for batch in torch.utils.data.DataLoader(train, batch_size=256):
            q_int, jac, dq = (batch[k].double().numpy() for k in ("gyro_dq", "gyro_dq_jac", "dq"))
            a, b = bias_normal_equations(q_int, jac, dq)
            jtj, jtr = jtj + a, jtr + b
            sum_dp, n = sum_dp + batch["dp"].double().sum(0).numpy(), n + len(dq)
        bias = solve_bias(jtj, jtr)
        net = model.net
        with torch.no_grad():
            net.gyro_bias.copy_(torch.from_numpy(bias))
            net.start_bias.copy_(torch.from_numpy(bias))
            net.fc_p.weight.zero_()
            net.fc_p.bias.copy_(torch.from_numpy(sum_dp / max(n, 1)))
        return bias_columns(bias)

    def forward(self, model: ResidualIMUNetModel, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        return model(batch["gyro"], batch["accel"], batch["gyro_dq"], batch["gyro_dq_jac"])

    def predict(self, model: ResidualIMUNetModel, batch: Batch) -> dict[str, torch.Tensor]:
        """Δp and Δq, and for :meth:`calibrate` the physics start's Δq and the correction."""
        out = super().predict(model, batch)
        _, start, correction = model.net.parts(
            batch["gyro"], batch["accel"], batch["gyro_dq"], batch["gyro_dq_jac"]
        )
        return {**out, "dq_start": quat_mul(batch["gyro_dq"], quat_exp(start)), "correction": correction}

    def calibrate(
        self, model: ResidualIMUNetModel, outputs: dict[str, torch.Tensor], labels: dict[str, torch.Tensor]
    ) -> dict[str, float]:
        """The correction's scale of least median Δq error on the validation split (ties: the
        smaller, 0 being the physics start), saved with the checkpoint; the epoch's
        ``val_dq_median_deg`` is then that of the scaled model, as it predicts."""
        from vibench.nn.losses import quaternion_angle

        errors = {}
        for scale in CORRECTION_SCALES:
            dq = quat_mul(outputs["dq_start"], quat_exp(scale * outputs["correction"]))
            errors[scale] = float(torch.rad2deg(quaternion_angle(dq.float(), labels["dq"].float())).median())
        best = min(CORRECTION_SCALES, key=lambda a: (errors[a], a))
        model.net.correction_scale.fill_(best)
        return {
            "correction_scale": best,
            "val_dq_median_deg": errors[best],
            "val_dq_unscaled_deg": errors[1.0],
        }

    def end_epoch(
        self, model: ResidualIMUNetModel, train: torch.utils.data.Dataset[Any], device: torch.device
    ) -> dict[str, float]:
        """The learned gyroscope bias, for the epoch's ``metrics.csv`` row (rad/s)."""
        return bias_columns(model.net.gyro_bias.detach().cpu().numpy())
