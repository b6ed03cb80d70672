"""Trivial references every learned method must beat clearly (honest results).

- ``mean-pose`` (apr): predicts the training split's mean position and mean orientation for every
  frame (the chordal L2 mean of the sign-aligned training quaternions).
- ``zero-motion`` (rpr): predicts no motion between frames (Δp = 0, Δq = identity).
- ``constant-velocity`` (rpr): predicts the training split's mean relative pose between consecutive
  frames (a constant body-frame velocity and turn rate).
- ``gyro-integration`` (rpr): the physics reference. Δq is the raw gyroscope integrated from one
  frame's stamp to the next (:func:`vibench.data.inertial.integrate_gyro`: exact quaternion
  integration of the samples, linearly interpolated at the two stamps), with no knowledge of the
  gyroscope's bias; Δp is constant velocity's (the training mean). A learned IMU model that loses
  to it on Δq has learned less than the physics.

They "train" by averaging the training labels during the engine's normal epoch loop (no gradient
steps), so they run through exactly the same engine, checkpoints and scoring as the real methods.
"""

from __future__ import annotations

from typing import Any, ClassVar

import torch
from torch import nn

from vibench.api import Batch, Method, ModelContext, OptimizerLike, SampleSpec


class Averager(nn.Module):
    """Running sums of position and quaternion labels (buffers, saved in checkpoints)."""

    # buffers (register_buffer in __init__), declared for the type checker
    sum_p: torch.Tensor
    sum_q: torch.Tensor
    count: torch.Tensor

    def __init__(self) -> None:
        super().__init__()
        self.register_buffer("sum_p", torch.zeros(3, dtype=torch.float64))
        self.register_buffer("sum_q", torch.zeros(4, dtype=torch.float64))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.dummy = nn.Parameter(torch.zeros(()))  # optimisers need one parameter

    def add(self, p: torch.Tensor, q: torch.Tensor) -> None:
        ref = self.sum_q if self.count > 0 else torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=torch.float64)
        q = q.double()
        sign = torch.where((q @ ref.to(q.device)) < 0, -1.0, 1.0).unsqueeze(-1)
        self.sum_p += p.double().sum(0)
        self.sum_q += (sign * q).sum(0)
        self.count += len(p)

    def mean(self) -> tuple[torch.Tensor, torch.Tensor]:
        n = self.count.clamp_min(1.0)
        p = self.sum_p / n
        q = self.sum_q if self.count > 0 else torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=torch.float64)
        return p.float(), (q / q.norm().clamp_min(1e-12)).float()


class _Reference(Method[Averager]):
    options: ClassVar[dict[str, Any]] = {}
    presets = {"quick": {"epochs": 1}, "paper": {"epochs": 1}}
    labels = ("p", "q")

    def build(self, context: ModelContext) -> Averager:
        self.context = context
        return Averager()

    def training_step(self, model: Averager, batch: Batch, optimizer: OptimizerLike) -> dict[str, float]:
        kp, kq = self.labels
        if model.training:
            with torch.no_grad():
                model.add(batch[kp].reshape(-1, 3), batch[kq].reshape(-1, 4))
        return {"loss": 0.0}

    def loss(self, model: Averager, batch: Batch) -> tuple[torch.Tensor, dict[str, float]]:
        return model.dummy * 0.0, {}

    def _repeat(self, model: Averager, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        n = len(batch["t_ns"])
        p, q = model.mean()
        device = batch["t_ns"].device
        return p.to(device).expand(n, 3), q.to(device).expand(n, 4)


class MeanPose(_Reference):
    def sample_spec(self) -> SampleSpec:
        return SampleSpec("apr")

    def predict(self, model: Averager, batch: Batch) -> dict[str, torch.Tensor]:
        p, q = self._repeat(model, batch)
        return {"p": p, "q": q}


class ConstantVelocity(_Reference):
    labels = ("dp", "dq")

    def sample_spec(self) -> SampleSpec:
        return SampleSpec("rpr_i")

    def predict(self, model: Averager, batch: Batch) -> dict[str, torch.Tensor]:
        dp, dq = self._repeat(model, batch)
        return {"dp": dp, "dq": dq}


class ZeroMotion(ConstantVelocity):
    def predict(self, model: Averager, batch: Batch) -> dict[str, torch.Tensor]:
        n = len(batch["t_ns"])
        device = batch["t_ns"].device
        dq = torch.tensor([0.0, 0.0, 0.0, 1.0], device=device).expand(n, 4)
        return {"dp": torch.zeros(n, 3, device=device), "dq": dq}


class GyroIntegration(ConstantVelocity):
    """Δq from the integrated raw gyroscope (no bias knowledge), Δp from constant velocity."""

    def sample_spec(self) -> SampleSpec:
        return SampleSpec("rpr_i", {"gyro_rotation": True})

    def predict(self, model: Averager, batch: Batch) -> dict[str, torch.Tensor]:
        dp, _ = self._repeat(model, batch)
        return {"dp": dp, "dq": batch["gyro_dq"].to(dp.dtype)}
