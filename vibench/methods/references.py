"""Trivial references every learned method must beat clearly (honest results).

- ``mean-pose`` (apr): predicts the training split's mean position and mean orientation for every
  frame (the chordal L2 mean of the sign-aligned training quaternions).
- ``zero-motion`` (rpr): predicts no motion between frames (Δp = 0, Δq = identity).
- ``constant-velocity`` (rpr): predicts the training split's mean relative pose between consecutive
  frames (a constant body-frame velocity and turn rate).
- ``gyro-integration`` (rpr): the physics reference. Δq is the raw gyroscope integrated from one
  frame's stamp to the next (:func:`vibench.inertial.integrate_gyro`: exact quaternion
  integration of the samples, linearly interpolated at the two stamps), with no knowledge of the
  gyroscope's bias; Δp is constant velocity's (the training mean). A learned IMU model that loses
  to it on Δq has learned less than the physics.
- ``gyro-calibrated`` (rpr): the same integration with the gyroscope's constant bias removed: the
  bias (one per device, shared by the training sequences) that best explains the training split's
  ground-truth rotations, fitted by linear least squares on the preintegrated rotations' bias
  Jacobians (VINS-Mono's gyroscope-bias initialisation, over the whole training split). It uses
  the training split's ground truth only; the fitted bias is in ``metrics.csv`` and the
  checkpoint. ``gyro-integration --set bias=train`` is the same reference.

They "train" by averaging the training labels during the engine's normal epoch loop (no gradient
steps), so they run through exactly the same engine, checkpoints and scoring as the real methods.
"""

from __future__ import annotations

from typing import Any, ClassVar, cast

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


class BiasFit(Averager):
    """The averager of constant velocity plus the normal equations of a constant gyroscope bias
    (float64 buffers, saved in checkpoints)."""

    jtj: torch.Tensor
    jtr: torch.Tensor
    intervals: torch.Tensor

    def __init__(self) -> None:
        super().__init__()
        self.register_buffer("jtj", torch.zeros(3, 3, dtype=torch.float64))
        self.register_buffer("jtr", torch.zeros(3, dtype=torch.float64))
        self.register_buffer("intervals", torch.zeros((), dtype=torch.float64))

    def add_rotations(self, q_int: torch.Tensor, jac: torch.Tensor, q_true: torch.Tensor) -> None:
        from vibench.inertial import bias_normal_equations

        jtj, jtr = bias_normal_equations(*(x.detach().double().cpu().numpy() for x in (q_int, jac, q_true)))
        self.jtj += torch.from_numpy(jtj).to(self.jtj.device)
        self.jtr += torch.from_numpy(jtr).to(self.jtr.device)
        self.intervals += len(q_int)

    def bias(self) -> torch.Tensor:
        """The least-squares bias (rad/s) of the intervals seen in training; zero before any."""
        if self.intervals <= 0:
            return torch.zeros(3, dtype=torch.float64, device=self.jtj.device)
        return torch.linalg.solve(self.jtj, self.jtr)


BIAS_MODES = ("none", "train")


class GyroIntegration(ConstantVelocity):
    """Δq from the integrated gyroscope, Δp from constant velocity. ``bias``: ``none`` (the raw
    samples, no bias knowledge) or ``train`` (minus the constant bias fitted on the training
    split's ground-truth rotations)."""

    options: ClassVar[dict[str, Any]] = {"bias": "none"}

    def __init__(self, task: str, options: dict[str, Any]) -> None:
        super().__init__(task, options)
        if self.opts["bias"] not in BIAS_MODES:
            from vibench.errors import UnknownNameError

            raise UnknownNameError("gyroscope bias mode (option `bias`)", str(self.opts["bias"]), BIAS_MODES)

    @property
    def calibrated(self) -> bool:
        return self.opts["bias"] == "train"

    def sample_spec(self) -> SampleSpec:
        return SampleSpec("rpr_i", {"gyro_rotation": True})

    def build(self, context: ModelContext) -> Averager:
        self.context = context
        return BiasFit() if self.calibrated else Averager()

    def training_step(self, model: Averager, batch: Batch, optimizer: OptimizerLike) -> dict[str, float]:
        logs = super().training_step(model, batch, optimizer)
        if self.calibrated and model.training:
            cast(BiasFit, model).add_rotations(batch["gyro_dq"], batch["gyro_dq_jac"], batch["dq"])
        return logs

    def end_epoch(
        self, model: Averager, train: torch.utils.data.Dataset[Any], device: torch.device
    ) -> dict[str, float]:
        """The fitted bias, for the epoch's ``metrics.csv`` row (rad/s)."""
        if not self.calibrated:
            return {}
        fit = cast(BiasFit, model)
        if fit.intervals <= 0:
            from vibench.errors import VibenchError

            raise VibenchError("gyro-calibrated: the training split has no frame intervals to fit a bias on")
        from vibench.inertial import bias_columns

        return bias_columns(fit.bias().cpu().numpy())

    def predict(self, model: Averager, batch: Batch) -> dict[str, torch.Tensor]:
        dp, _ = self._repeat(model, batch)
        dq = batch["gyro_dq"]
        if self.calibrated:
            from vibench.inertial import apply_bias

            bias = cast(BiasFit, model).bias().cpu().numpy()
            fixed = apply_bias(dq.double().cpu().numpy(), batch["gyro_dq_jac"].double().cpu().numpy(), bias)
            dq = torch.from_numpy(fixed).to(dq.device)
        return {"dp": dp, "dq": dq.to(dp.dtype)}


class GyroCalibrated(GyroIntegration):
    """``gyro-integration`` with ``bias=train``: the gyroscope's constant bias, fitted on the
    training split's ground truth, removed before integration."""

    options: ClassVar[dict[str, Any]] = {"bias": "train"}
