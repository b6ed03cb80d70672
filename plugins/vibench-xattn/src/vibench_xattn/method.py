"""``xattn``: bidirectional cross-modal attention between visual and inertial tokens.

Tokens
    *Visual*: the cells of the backbone's last feature map, one token per cell: GoogLeNet's
    ``inception5b`` (1024 channels, 1/32 of the input side) of the last frame for ``apr``,
    FlowNetS-BN's ``conv6`` (1024 channels, 1/64) of the channel-stacked image pair for ``rpr``.
    *Inertial*: the IMU branch's convolutional features over time (IMUNet's gyro and accel Conv1d
    branches, concatenated: 256 channels x 60 steps for the 200-sample window that ends at the
    (last) frame). Each set is projected to a common width ``width`` (a linear map and LayerNorm),
    plus a sinusoidal positional encoding (2-D over the cells, 1-D over time) and a learned
    modality embedding.

Fusion
    ``layers`` blocks of bidirectional cross-attention: in each block the visual tokens attend to
    the inertial ones and the inertial tokens to the visual ones (both from the block's inputs,
    ``nn.MultiheadAttention`` with positional encodings added to queries and keys), each followed by
    a residual connection, LayerNorm and a feed-forward network (residual, LayerNorm).

Heads and losses (those of the built-in methods)
    The mean-pooled visual and inertial tokens, concatenated (``2 * width``), go into
    ``vibench.nn.heads.PoseHead``. ``apr`` (``fusion`` samples, 2 frames): the absolute pose of the
    last frame, positions normalised by the training split's spread, PoseNet's learned
    homoscedastic weighting (``s_x`` 0, ``s_q`` -3); a second head regresses the relative pose of
    the interval the IMU window covers, weighted ``rel_weight`` (IMUNet's L1 + QME), so the inertial
    tokens get a direct training signal. ``rpr`` (``rpr_v`` pairs with their IMU window): Δp, Δq
    with IMUNet's loss and learned weighting (both 0), Δq starting at identity.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import nn

from vibench.api import Method, ModelContext, SampleSpec
from vibench.methods.baselines import QUICK
from vibench.nn.backbones import FlowNetSEncoder, GoogLeNetTrunk, IMUBranch
from vibench.nn.heads import PoseHead, identity_bias_
from vibench.nn.inputs import (
    as_rgb,
    denormalize_position,
    normalize_position,
    stack_pair,
)
from vibench.nn.losses import (
    HomoscedasticLoss,
    position_distance,
    quaternion_distance,
    quaternion_multiplicative_error,
)
from vibench.nn.model import WithLoss
from vibench.nn.quaternions import normalize_quat


def sinusoid(positions: torch.Tensor, dim: int) -> torch.Tensor:
    """Transformer sinusoids of (N,) positions: (N, dim), sin in even, cos in odd channels."""
    half = dim // 2
    freq = torch.exp(
        -math.log(10000.0) * torch.arange(half, dtype=torch.float32, device=positions.device) / half
    )
    angle = positions.float()[:, None] * freq[None]
    out = torch.zeros(len(positions), dim, device=positions.device)
    out[:, 0 : 2 * half : 2] = torch.sin(angle)
    out[:, 1 : 2 * half : 2] = torch.cos(angle)
    return out


def grid_encoding(h: int, w: int, dim: int, device: torch.device) -> torch.Tensor:
    """2-D sinusoids for an h x w grid of cells, row-major: (h*w, dim) (half rows, half columns)."""
    rows = sinusoid(torch.arange(h, device=device), dim // 2)
    cols = sinusoid(torch.arange(w, device=device), dim - dim // 2)
    return torch.cat([rows[:, None].expand(h, w, -1), cols[None].expand(h, w, -1)], -1).flatten(0, 1)


class InertialConv(nn.Module):
    """IMUNet's convolutional stage: gyro and accel ``IMUBranch``es, concatenated channels.

    The same modules and parameter names as ``vibench.nn.backbones.IMUEncoder``'s ``gyro`` and
    ``accel`` (so IMUNet weights fit), without its BiLSTMs, which xattn does not use.
    """

    out_channels = 256

    def __init__(self) -> None:
        super().__init__()
        self.gyro = IMUBranch()
        self.accel = IMUBranch()

    def forward(self, gyro: torch.Tensor, accel: torch.Tensor) -> torch.Tensor:
        """(B, T, 3) each -> (B, 256, T') (T = 200: T' = 60), as ``IMUEncoder.conv_features``."""
        return torch.cat([self.gyro(gyro.transpose(1, 2)), self.accel(accel.transpose(1, 2))], 1)


class CrossBlock(nn.Module):
    """One bidirectional cross-attention block (post-norm, as the original Transformer)."""

    def __init__(self, width: int, heads: int, ff: int, dropout: float) -> None:
        super().__init__()
        self.v_from_i = nn.MultiheadAttention(width, heads, dropout=dropout, batch_first=True)
        self.i_from_v = nn.MultiheadAttention(width, heads, dropout=dropout, batch_first=True)
        self.norm_v1, self.norm_i1 = nn.LayerNorm(width), nn.LayerNorm(width)
        self.ff_v = nn.Sequential(nn.Linear(width, ff), nn.GELU(), nn.Dropout(dropout), nn.Linear(ff, width))
        self.ff_i = nn.Sequential(nn.Linear(width, ff), nn.GELU(), nn.Dropout(dropout), nn.Linear(ff, width))
        self.norm_v2, self.norm_i2 = nn.LayerNorm(width), nn.LayerNorm(width)
        self.drop = nn.Dropout(dropout)

    def forward(
        self, v: torch.Tensor, i: torch.Tensor, pos_v: torch.Tensor, pos_i: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        qv, qi = v + pos_v, i + pos_i
        dv, _ = self.v_from_i(qv, qi, i, need_weights=False)  # visual queries, inertial keys
        di, _ = self.i_from_v(qi, qv, v, need_weights=False)  # inertial queries, visual keys
        v = self.norm_v1(v + self.drop(dv))
        i = self.norm_i1(i + self.drop(di))
        v = self.norm_v2(v + self.drop(self.ff_v(v)))
        i = self.norm_i2(i + self.drop(self.ff_i(i)))
        return v, i


class CrossModalFusion(nn.Module):
    """Visual (B, Cv, h, w) and inertial (B, Ci, T) maps -> fused feature (B, 2 * width)."""

    def __init__(
        self,
        visual_channels: int,
        inertial_channels: int,
        width: int = 128,
        heads: int = 4,
        layers: int = 2,
        ff: int = 512,
        dropout: float = 0.1,
    ) -> None:
        super().__init__()
        self.width = width
        self.proj_v = nn.Sequential(nn.Linear(visual_channels, width), nn.LayerNorm(width))
        self.proj_i = nn.Sequential(nn.Linear(inertial_channels, width), nn.LayerNorm(width))
        self.modality = nn.Parameter(torch.zeros(2, width))
        nn.init.normal_(self.modality, std=0.02)
        self.blocks = nn.ModuleList(CrossBlock(width, heads, ff, dropout) for _ in range(layers))
        self.out_channels = 2 * width

    def forward(self, visual: torch.Tensor, inertial: torch.Tensor) -> torch.Tensor:
        _, _, h, w = visual.shape
        v = self.proj_v(visual.flatten(2).transpose(1, 2))  # (B, h*w, width)
        i = self.proj_i(inertial.transpose(1, 2))  # (B, T, width)
        pos_v = (grid_encoding(h, w, self.width, v.device) + self.modality[0]).to(v.dtype)[None]
        pos_i = (sinusoid(torch.arange(i.shape[1], device=i.device), self.width) + self.modality[1]).to(
            i.dtype
        )[None]
        for block in self.blocks:
            v, i = block(v, i, pos_v, pos_i)
        return torch.cat([v.mean(1), i.mean(1)], dim=1)


class XAttnNet(nn.Module):
    """Backbone taps -> cross-modal fusion -> pose head (+ relative head for apr)."""

    def __init__(self, task: str, opts: dict[str, Any]) -> None:
        super().__init__()
        self.task = task
        if task == "apr":
            self.visual: nn.Module = GoogLeNetTrunk(3)
            self.tap = "inception5b"
        else:
            self.visual = FlowNetSEncoder(6)
            self.tap = "conv6"
        self.inertial = InertialConv()
        self.fusion = CrossModalFusion(
            self.visual.taps[self.tap],
            InertialConv.out_channels,
            width=opts["width"],
            heads=opts["heads"],
            layers=opts["layers"],
            ff=opts["ff"],
            dropout=opts["attn_dropout"],
        )
        dim = self.fusion.out_channels
        self.head = PoseHead(dim, opts["hidden"], opts["dropout"])
        if task == "rpr":
            identity_bias_(self.head)
            self.rel_head: PoseHead | None = None
        else:
            self.rel_head = identity_bias_(PoseHead(dim, None))

    def forward(
        self, images: torch.Tensor, gyro: torch.Tensor, accel: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        if self.task == "apr":
            x = as_rgb(images[:, -1])  # the last frame of the tuple
        else:
            x = stack_pair(images)
        visual = self.visual.forward_features(x)[self.tap]
        fused = self.fusion(visual, self.inertial(gyro, accel))
        p, q = self.head(fused)
        out = {"p": p, "q": q}
        if self.rel_head is not None:
            out["dp"], out["dq"] = self.rel_head(fused)
        return out


class CrossAttention(Method):
    """VI fusion by bidirectional cross-attention (see the module docstring)."""

    options = {
        "width": 128,
        "heads": 4,
        "layers": 2,
        "ff": 512,
        "attn_dropout": 0.1,
        "hidden": 2048,
        "dropout": 0.5,
        "s_x": 0.0,
        "s_q": -3.0,
        "rel_weight": 0.5,
    }
    #: trained from scratch, it keeps a constant rate in ``quick`` (vibench's quick preset decays
    #: by a cosine, sized for its baselines; over xattn's 4 epochs that left rpr at 0.0237 m on
    #: validation where the constant rate reached 0.017 m)
    presets = {"quick": {**QUICK, "lr_schedule": "constant"}, "paper": {}}

    def sample_spec(self) -> SampleSpec:
        if self.task == "apr":
            return SampleSpec("fusion", {"steps": 2})
        return SampleSpec("rpr_v", {"with_imu": True})

    def build(self, context: ModelContext) -> nn.Module:
        self.context = context
        if self.opts["width"] % self.opts["heads"]:
            from vibench.errors import VibenchError

            raise VibenchError(
                f"xattn: width {self.opts['width']} is not divisible by heads {self.opts['heads']}"
            )
        if self.task == "apr":
            criterion = HomoscedasticLoss(self.opts["s_x"], self.opts["s_q"])
        else:
            criterion = HomoscedasticLoss(0.0, 0.0)
        return WithLoss(XAttnNet(self.task, self.opts), criterion)

    @staticmethod
    def _imu(batch: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor]:
        gyro, accel = batch["gyro"], batch["accel"]
        if gyro.dim() == 4:  # fusion samples: (B, S-1, W, 3), the window ending at the last frame
            gyro, accel = gyro[:, -1], accel[:, -1]
        return gyro, accel

    def _outputs(self, model: nn.Module, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        return model(batch["images"], *self._imu(batch))

    def loss(self, model: nn.Module, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        out = self._outputs(model, batch)
        if self.task == "apr":
            target_p = normalize_position(batch["p"][:, -1], self.context.stats)
            lp = position_distance(out["p"], target_p)
            lq = quaternion_distance(out["q"], batch["q"][:, -1])
            loss = model.criterion(lp, lq)
            ldp = (out["dp"] - batch["dp"][:, -1]).abs().mean()
            ldq = quaternion_multiplicative_error(out["dq"], batch["dq"][:, -1])
            loss = loss + float(self.opts["rel_weight"]) * (ldp + ldq)
            return loss, {
                "loss_p": float(lp.detach()),
                "loss_q": float(lq.detach()),
                "loss_dp": float(ldp.detach()),
                "loss_dq": float(ldq.detach()),
            }
        lp = (out["p"] - batch["dp"]).abs().mean()
        lq = quaternion_multiplicative_error(out["q"], batch["dq"])
        return model.criterion(lp, lq), {"loss_p": float(lp.detach()), "loss_q": float(lq.detach())}

    def predict(self, model: nn.Module, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        out = self._outputs(model, batch)
        if self.task == "apr":
            # t_ns of fusion samples is (B, 2): vibench stamps absolute tuples by frame S // 2 = 1,
            # the last frame, whose pose this is.
            return {"p": denormalize_position(out["p"], self.context.stats), "q": normalize_quat(out["q"])}
        return {"dp": out["p"], "dq": normalize_quat(out["q"])}
