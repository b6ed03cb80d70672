"""The visual-inertial fusion network behind the built-in fusion methods.

One network, configured per method (reference/methods.md §0, §4, §5; the paper's Methodology):

Streams, time-distributed over the ``T`` steps of a sample (the batch is flattened to ``B * T``):

- ``apr`` (APR_V-RPR_I): step ``i`` is frame ``i`` of a tuple of ``S`` frames -- the GoogLeNet trunk
  on its image and the IMUNet encoder on the IMU window of that frame (centred on it by default,
  ending at it with ``imu_window=causal``; its relative head predicts the interval ``(i-1, i)``),
  so ``T = S``.
- ``rpr`` (RPR_V-RPR_I): step ``j`` is the interval ``(j, j+1)`` of the tuple -- the FlowNetS
  encoder on the stacked image pair and the IMUNet encoder on the interval's window, ``T = S - 1``.

Late fusion: the pooled visual feature (1024) goes through the baselines' FC 2048 (ReLU, dropout
0.5; PoseNet's localisation feature, FlowNet's motion feature), then it and the inertial feature
(256) go through ``Linear`` + ReLU to ``a_V`` and ``a_I`` channels (128 + 128 for apr, 64 + 64
for rpr, the widths the paper's
SSF counts imply), are concatenated (``D = a_V + a_I``) and optionally re-weighted by SSF's soft or
hard mask. An optional two-layer bidirectional LSTM(D, 128) runs over the ``T`` steps
(``LSTM(128, 128, 2, bidirectional)`` for rpr, as the paper's appendix). Linear heads give, per
step, an absolute pose (apr: ``p`` in normalised units, ``q``), a relative pose (``dp`` in metres,
``dq``; apr: of the interval ending at the step's frame -- the paper's apr fusion networks are
multi-task) and, for the Bayesian variant, a per-axis log-variance of the position output
(:class:`~vibench.nn.heads.VarianceHead`). The defaults are the paper's network. With ``residual``
(the quick preset's CPU-budget variant) each pose output is the single-modality baseline's head --
PoseNet's on the visual FC 2048 feature, IMUNet's on the inertial feature -- plus the fused head,
which starts at zero: fusion learns a correction of what each sensor alone predicts, and a
fine-tune from trained baselines (``init_visual``/``init_imu``) starts at their accuracy instead of
from a random readout.

With ``gyro_residual`` (off by default; not the paper's network) the relative head's rotation is
the interval's integrated raw gyroscope corrected, as in ``imunet-residual``: the head's rotation
output is a 3-vector ``r`` (zero at the start) and ``Δq = gyro_dq ⊗ exp(J b + r)``, with ``J`` the
rotation's bias Jacobian and ``b`` a learned constant gyroscope bias -- so the untrained network's
Δq is gyro integration and the fused features only add corrections. With ``residual`` the inertial
base head's rotation output is such a 3-vector too (an ``imunet-residual`` run initialises it).

Intermediate fusion (MMTM): modules between the visual maps at the paper's three insertion points
(apr: inception4e, inception5a, inception5b; rpr: conv5, conv5_1, conv6) and the inertial maps at
the same depth (``conv``, ``lstm1``, ``lstm2``; 256 channels each); the re-weighted maps continue
in their streams. The rest of the network is late concatenation (+ BiLSTM), the paper's base model.

``forward`` returns a dict: ``p``, ``q`` (B, T, 3|4) when the absolute head exists, ``dp``,
``dq`` for the relative head, ``log_var`` (B, T, 3), and ``gates`` -- name -> (B, T, C) fusion
gates (the SSF mask ``ssf``; MMTM excitations ``mmtm1_visual``, ``mmtm1_imu``, ...).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypedDict

import torch
from torch import nn

from vibench.errors import VibenchError
from vibench.nn.backbones import FlowNetSEncoder, GoogLeNetTrunk, IMUEncoder
from vibench.nn.fusion import MMTM, HardMask, SoftMask
from vibench.nn.heads import PoseHead, VarianceHead, identity_bias_
from vibench.nn.inputs import as_rgb
from vibench.nn.quaternions import quat_exp, quat_mul

IMU_STAGES = ("conv", "lstm1", "lstm2")


def _zero_(head: PoseHead) -> None:
    for layer in (head.fc_p, head.fc_q):
        nn.init.zeros_(layer.weight)
        nn.init.zeros_(layer.bias)


def _rotation_vector_(head: PoseHead) -> PoseHead:
    """The head's rotation output as a rotation vector (3), zero at the start: a correction of
    the integrated gyroscope (``gyro_residual``)."""
    head.fc_q = nn.Linear(head.fc_q.in_features, 3)
    nn.init.zeros_(head.fc_q.weight)
    nn.init.zeros_(head.fc_q.bias)
    return head


@dataclass(frozen=True)
class FusionConfig:
    task: str  # "apr" | "rpr"
    fusion: str = "concat"  # "concat" | "ssf" | "ssf-hard"
    bilstm: bool = False
    mmtm: tuple[bool, ...] = (False, False, False)  # per insertion point (three)
    mmtm_init: str = "authors"  # "authors" (PyTorch's default, as haamoon/mmtm) | "identity"
    absolute_head: bool = True  # apr only
    relative_head: bool = True  # apr: an RPR_I-style head per frame (multi-task); rpr: always
    variance: bool = False  # a log-variance head for the position output (BNN)
    variance_detach: bool = False  # the log-variance head reads the fused feature detached
    dropout: float = 0.25
    residual: bool = False  # outputs = single-modality head + a zero-initialised fused correction
    gyro_residual: bool = False  # Δq = integrated gyroscope ⊗ exp(J b + learned correction)
    width: float = 1.0  # channel multiplier of the encoders (1: the paper's)

    @property
    def widths(self) -> tuple[int, int]:
        return (128, 128) if self.task == "apr" else (64, 64)


class FusionOutputs(TypedDict, total=False):
    """What :meth:`VIFusionNet.forward` returns (see the module docstring): ``gates`` always, the
    rest where the network has the head."""

    gates: dict[str, torch.Tensor]
    p: torch.Tensor
    q: torch.Tensor
    dp: torch.Tensor
    dq: torch.Tensor
    log_var: torch.Tensor


class VIFusionNet(nn.Module):
    def __init__(self, cfg: FusionConfig) -> None:
        super().__init__()
        self.cfg = cfg
        a_v, a_i = cfg.widths
        self.visual: GoogLeNetTrunk | FlowNetSEncoder = (
            GoogLeNetTrunk(3, cfg.width) if cfg.task == "apr" else FlowNetSEncoder(6, cfg.width)
        )
        self.inertial = IMUEncoder(128, cfg.dropout, cfg.width)
        taps = list(self.visual.taps.items())
        self.mmtm = nn.ModuleDict(
            {
                f"mmtm{k + 1}": MMTM(channels, self.inertial.taps[IMU_STAGES[k]], init=cfg.mmtm_init)
                for k, (_, channels) in enumerate(taps)
                if cfg.mmtm[k]
            }
        )
        self.tap_names = [name for name, _ in taps]
        # the baselines' FC 2048 (PoseNet's localisation feature, FlowNet's motion feature)
        self.visual_fc = nn.Linear(self.visual.out_channels, 2048)
        self.visual_dropout = nn.Dropout(0.5)
        self.proj_v = nn.Linear(2048, a_v)
        self.proj_i = nn.Linear(self.inertial.out_channels, a_i)
        dim = a_v + a_i
        self.mask: nn.Module | None = None
        if cfg.fusion == "ssf":
            self.mask = SoftMask(dim)
        elif cfg.fusion == "ssf-hard":
            self.mask = HardMask(dim)
        self.lstm = (
            nn.LSTM(dim, 128, num_layers=2, batch_first=True, bidirectional=True, dropout=cfg.dropout)
            if cfg.bilstm
            else None
        )
        width = 256 if cfg.bilstm else dim
        self.dropout = nn.Dropout(cfg.dropout)
        self.abs_head = PoseHead(width, None) if cfg.task == "apr" and cfg.absolute_head else None
        rel = cfg.task == "rpr" or cfg.relative_head
        self.rel_head = identity_bias_(PoseHead(width, None)) if rel else None
        self.var_head = VarianceHead(width, 3) if cfg.variance else None
        # residual: PoseNet's pose head on the visual FC 2048 feature and IMUNet's relative head on
        # the inertial feature predict as the baselines do; the fused heads start at zero and
        # learn the correction (so a fine-tune from trained baselines starts at their accuracy)
        self.base_abs = self.base_rel = None
        if cfg.residual:
            if self.abs_head is not None:
                self.base_abs = PoseHead(2048, None)
                _zero_(self.abs_head)
            if self.rel_head is not None:
                self.base_rel = identity_bias_(PoseHead(self.inertial.out_channels, None))
                _zero_(self.rel_head)
        self.gyro_bias: nn.Parameter | None = None
        if cfg.gyro_residual:
            if self.rel_head is None:
                raise VibenchError("gyro_residual needs the relative head")
            _rotation_vector_(self.rel_head)
            if self.base_rel is not None:
                _rotation_vector_(self.base_rel)
            self.gyro_bias = nn.Parameter(torch.zeros(3))  # rad/s

    # -- streams
    def _visual_input(self, images: torch.Tensor) -> torch.Tensor:
        images = as_rgb(images)  # (B, S, 3, H, W)
        if self.cfg.task == "apr":
            return images.flatten(0, 1)
        pairs = torch.cat([images[:, :-1], images[:, 1:]], dim=2)  # (B, S-1, 6, H, W)
        return pairs.flatten(0, 1)

    def encode(
        self, images: torch.Tensor, gyro: torch.Tensor, accel: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
        """Both streams over the flattened steps, MMTMs in between: (N, 1024), (N, 256), gates."""
        x = self._visual_input(images)
        g, a = gyro.flatten(0, 1), accel.flatten(0, 1)
        gates: dict[str, torch.Tensor] = {}
        if not self.mmtm:
            v = self.visual(x)
            return v, self.inertial(g, a), gates
        imu = self.inertial.conv_features(g, a)
        stage_of_tap = {name: k for k, name in enumerate(self.tap_names)}
        for name, module in self.visual.stages():
            x = module(x)
            k = stage_of_tap.get(name)
            if k is None:
                continue
            if k > 0:
                imu = self.inertial.lstm_stage(IMU_STAGES[k], imu)
            key = f"mmtm{k + 1}"
            if key in self.mmtm:
                x, imu, gv, gi = self.mmtm[key](x, imu)
                gates[f"{key}_visual"], gates[f"{key}_imu"] = gv, gi
        v = torch.flatten(nn.functional.adaptive_avg_pool2d(x, 1), 1)
        return v, self.inertial.pool(imu), gates

    def forward(
        self,
        images: torch.Tensor,
        gyro: torch.Tensor,
        accel: torch.Tensor,
        gyro_dq: torch.Tensor | None = None,
        gyro_dq_jac: torch.Tensor | None = None,
    ) -> FusionOutputs:
        """``gyro_dq`` (B, T, 4) and ``gyro_dq_jac`` (B, T, 3, 3): the integrated gyroscope of
        each step's interval and its bias Jacobian, which ``gyro_residual`` needs."""
        v, i, gates = self.encode(images, gyro, accel)
        return self.fuse(images.shape[0], v, i, gates, self._gyro(gyro_dq, gyro_dq_jac))

    def _gyro(
        self, gyro_dq: torch.Tensor | None, gyro_dq_jac: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor] | None:
        if not self.cfg.gyro_residual:
            return None
        if gyro_dq is None or gyro_dq_jac is None:
            raise VibenchError(
                "gyro_residual: the batch has no gyro_dq / gyro_dq_jac (sample option gyro_rotation)"
            )
        return gyro_dq, gyro_dq_jac

    def on_gyro(self, r: torch.Tensor, gyro: tuple[torch.Tensor, torch.Tensor] | None) -> torch.Tensor:
        """``gyro_dq ⊗ exp(J b + r)``: the integrated gyroscope corrected by the learned bias and
        the heads' rotation vector ``r`` (B, T, 3)."""
        assert gyro is not None and self.gyro_bias is not None
        gyro_dq, jac = gyro
        correction = jac @ self.gyro_bias.to(jac.dtype) + r
        return quat_mul(gyro_dq, quat_exp(correction))

    def dropout_samples(
        self,
        images: torch.Tensor,
        gyro: torch.Tensor,
        accel: torch.Tensor,
        passes: int,
        gyro_dq: torch.Tensor | None = None,
        gyro_dq_jac: torch.Tensor | None = None,
    ) -> list[FusionOutputs]:
        """``passes`` outputs with the training-time dropout of the layers after the encoders on
        (Monte-Carlo dropout, Gal & Ghahramani 2016): the dropout of the visual FC 2048 feature,
        of the fusion BiLSTM and before the heads. The encoders run once, as in evaluation (the
        visual one holds no dropout; repeating the IMU encoder's BiLSTMs ``passes`` times would
        multiply the prediction's cost), so the passes cost little. The caller seeds the random
        generator."""
        v, i, gates = self.encode(images, gyro, accel)
        rotation = self._gyro(gyro_dq, gyro_dq_jac)
        encoders = {id(m) for enc in (self.visual, self.inertial, self.mmtm) for m in enc.modules()}
        layers = [m for m in self.modules() if isinstance(m, (nn.Dropout, nn.LSTM)) and id(m) not in encoders]
        modes = [m.training for m in layers]
        try:
            for m in layers:
                m.train()
            return [self.fuse(images.shape[0], v, i, dict(gates), rotation) for _ in range(passes)]
        finally:
            for m, mode in zip(layers, modes, strict=False):
                m.train(mode)

    def fuse(
        self,
        b: int,
        v: torch.Tensor,
        i: torch.Tensor,
        gates: dict[str, torch.Tensor],
        gyro: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> FusionOutputs:
        """The layers after the encoders on the flattened steps' features: (N, 1024), (N, 256);
        ``gyro``: ``(gyro_dq, gyro_dq_jac)`` for ``gyro_residual``."""
        v = self.visual_dropout(torch.relu(self.visual_fc(v)))
        f = torch.cat([torch.relu(self.proj_v(v)), torch.relu(self.proj_i(i))], dim=1)
        if self.mask is not None:
            f, mask = self.mask(f)
            gates["ssf"] = mask
        f = f.unflatten(0, (b, -1))  # (B, T, D)
        if self.lstm is not None:
            f, _ = self.lstm(f)
        shared = f  # the variance head reads the features before dropout: in training as at
        f = self.dropout(f)  # prediction, so a head fitted on eval-mode features fits training
        out: FusionOutputs = {"gates": {k: g.unflatten(0, (b, -1)) for k, g in gates.items()}}
        if self.abs_head is not None:
            out["p"], out["q"] = self.abs_head(f)
            if self.base_abs is not None:
                bp, bq = self.base_abs(v.unflatten(0, (b, -1)))
                out["p"], out["q"] = out["p"] + bp, out["q"] + bq
        if self.rel_head is not None:
            dp, dq = self.rel_head(f)
            if self.base_rel is not None:
                bp, bq = self.base_rel(i.unflatten(0, (b, -1)))
                dp, dq = dp + bp, dq + bq
            out["dp"], out["dq"] = dp, (self.on_gyro(dq, gyro) if self.cfg.gyro_residual else dq)
        if self.var_head is not None:
            out["log_var"] = self.var_head(shared.detach() if self.cfg.variance_detach else shared)
        return out
