"""The paper's three baselines: PoseNet (APR_V), IMUNet (RPR_I), FlowNet (RPR_V)."""

from __future__ import annotations

from typing import Any, TypeVar, cast

import torch
from torch import nn

from vibench.api import Batch, Method, ModelContext, OptimizerLike, SampleSpec
from vibench.errors import VibenchError
from vibench.methods._common import EncoderWidth, built_context, load_into, load_state_dict_file
from vibench.nn.backbones import FlowNetSEncoder, GoogLeNetTrunk, IMUEncoder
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
from vibench.samples import DEFAULT_IMU_WINDOW, IMU_WINDOW

#: CPU-sized training: the architectures unchanged, 64x64 input, a fixed sample budget per epoch.
QUICK = {"epochs": 4, "batch_size": 32, "lr": 3e-4, "image_size": 64, "samples_per_epoch": 1200}
#: ``vibench tune`` ranges shared by the built-in methods: Adam's rate and dropout.
TUNE_LR = {"lr": ("float", 1e-5, 1e-2, True)}
TUNE_DROPOUT = {"dropout": ("float", 0.0, 0.6, False)}


class PoseNetNet(nn.Module):
    """GoogLeNet trunk -> global pooling -> FC 2048 -> position (3) and quaternion (4).

    7,713,447 parameters for 3-channel input (the paper's appendix count) at ``width`` 1.
    """

    def __init__(self, dropout: float = 0.5, width: float = 1.0) -> None:
        super().__init__()
        self.trunk = GoogLeNetTrunk(3, width)
        self.head = PoseHead(self.trunk.out_channels, 2048, dropout)

    def forward(self, image: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.head(self.trunk(as_rgb(image)))


PoseNetModel = WithLoss[PoseNetNet, HomoscedasticLoss]


class PoseNet(EncoderWidth, Method[PoseNetModel]):
    """APR_V: absolute pose from one image (Kendall & Cipolla's learned loss weighting).

    Positions are regressed in units of the training split's position spread (normalised by its
    mean and std) and de-normalised in ``predict``.
    """

    options = {"dropout": 0.5, "s_x": 0.0, "s_q": -3.0, "weights": "", "width": 1.0}
    search_space = {**TUNE_LR, **TUNE_DROPOUT, "s_q": ("float", -6.0, 0.0, False)}
    presets = {"quick": QUICK, "paper": {}}

    def sample_spec(self) -> SampleSpec:
        return SampleSpec("apr")

    def build(self, context: ModelContext) -> PoseNetModel:
        self.context = context
        model = WithLoss(
            PoseNetNet(self.opts["dropout"], self.opts["width"]),
            HomoscedasticLoss(self.opts["s_x"], self.opts["s_q"]),
        )
        if self.opts["weights"]:
            self.load_weights(model, self.opts["weights"])
        return model

    def loss(self, model: PoseNetModel, batch: Batch) -> tuple[torch.Tensor, dict[str, float]]:
        p, q = model(batch["image"])
        lp = position_distance(p, normalize_position(batch["p"], built_context(self).stats))
        lq = quaternion_distance(q, batch["q"])
        return model.criterion(lp, lq), {"loss_p": float(lp.detach()), "loss_q": float(lq.detach())}

    def predict(self, model: PoseNetModel, batch: Batch) -> dict[str, torch.Tensor]:
        p, q = model(batch["image"])
        return {"p": denormalize_position(p, built_context(self).stats), "q": normalize_quat(q)}

    def load_weights(self, model: PoseNetModel, path: str) -> None:
        """torchvision GoogLeNet (ImageNet) state dict: the trunk; its classifier is skipped."""
        state = load_state_dict_file(path)
        load_into(
            model.net.trunk, state, path, "torchvision GoogLeNet", skip_prefixes=("fc.", "aux1.", "aux2.")
        )


class IMUNetNet(nn.Module):
    """IMUNet (Silva et al.): gyro/accel Conv1d branches, two BiLSTM(128), Δp (3) and Δq (4).

    The paper's appendix gives 961,031 parameters, which the described network cannot produce: it
    has 1,161,735 in PyTorch (two LSTM bias vectors; 1,159,687 in Keras). We implement the
    described network.
    """

    def __init__(self, dropout: float = 0.25, width: float = 1.0) -> None:
        super().__init__()
        self.encoder = IMUEncoder(128, dropout, width)
        self.head = identity_bias_(PoseHead(self.encoder.out_channels, None))

    def forward(self, gyro: torch.Tensor, accel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.head(self.encoder(gyro, accel))


#: the model of a relative-pose baseline: its network and IMUNet's learned weighting
RelModel = TypeVar("RelModel", bound=WithLoss[Any, HomoscedasticLoss])


class RelativeBaseline(EncoderWidth, Method[RelModel]):
    """Shared loss and prediction of the relative-pose baselines (IMUNet's learned weighting)."""

    def loss(self, model: RelModel, batch: Batch) -> tuple[torch.Tensor, dict[str, float]]:
        dp, dq = self.forward(model, batch)
        lp = (dp - batch["dp"]).abs().mean()
        lq = quaternion_multiplicative_error(dq, batch["dq"])
        return model.criterion(lp, lq), {"loss_p": float(lp.detach()), "loss_q": float(lq.detach())}

    def predict(self, model: RelModel, batch: Batch) -> dict[str, torch.Tensor]:
        dp, dq = self.forward(model, batch)
        return {"dp": dp, "dq": normalize_quat(dq)}

    def forward(self, model: RelModel, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        raise NotImplementedError


IMUNetModel = WithLoss[IMUNetNet, HomoscedasticLoss]


#: the shortest IMU window the encoder reads: two convolutions of kernel 11, a pooling of 3
MIN_IMU_WINDOW = 23


class IMUWindow:
    """A method reading IMUNet's window: options ``imu_window`` (placement) and ``window`` (its
    length, checked when the method is created). Listed before ``Method`` in the bases."""

    opts: dict[str, Any]

    def __init__(self, task: str, options: dict[str, Any]) -> None:
        super().__init__(task, options)  # type: ignore[call-arg]  # Method's, next in the MRO
        window = self.opts["window"]
        if isinstance(window, bool) or not isinstance(window, int) or window < MIN_IMU_WINDOW:
            raise VibenchError(
                f"option `window={window}`: IMUNet reads at least {MIN_IMU_WINDOW} IMU samples"
            )

    def window_options(self) -> dict[str, Any]:
        """The sample options of the IMU window (``window`` only where it is not the paper's)."""
        out: dict[str, Any] = {"imu_window": self.opts["imu_window"]}
        if self.opts["window"] != IMU_WINDOW:
            out["window"] = int(self.opts["window"])
        return out


class IMUNet(IMUWindow, RelativeBaseline[IMUNetModel]):
    """RPR_I: relative pose between two frames from a 200-sample IMU window, centred on the
    interval as the paper's (``--set imu_window=causal``: ending at the second frame;
    ``--set window=N``: N samples instead of the paper's 200)."""

    options = {"dropout": 0.25, "imu_window": DEFAULT_IMU_WINDOW, "width": 1.0, "window": IMU_WINDOW}
    search_space = {**TUNE_LR, **TUNE_DROPOUT}
    presets = {"quick": {**QUICK, "epochs": 6, "lr": 1e-3}, "paper": {}}

    def sample_spec(self) -> SampleSpec:
        return SampleSpec("rpr_i", self.window_options())

    def build(self, context: ModelContext) -> IMUNetModel:
        self.context = context
        return WithLoss(IMUNetNet(self.opts["dropout"], self.opts["width"]), HomoscedasticLoss(0.0, 0.0))

    def forward(self, model: IMUNetModel, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        return model(batch["gyro"], batch["accel"])


class FlowNetNet(nn.Module):
    """FlowNetS-BN encoder (conv1..conv6) -> global pooling (1024) -> FC 2048 -> Δp, Δq.

    Encoder + FC 2048 = 16,715,520 parameters (the paper's count, which excludes the 3/4 heads)
    at ``width`` 1.
    """

    def __init__(self, dropout: float = 0.5, width: float = 1.0) -> None:
        super().__init__()
        self.encoder = FlowNetSEncoder(6, width)
        self.head = identity_bias_(PoseHead(self.encoder.out_channels, 2048, dropout))

    def forward(self, pair: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.head(self.encoder(stack_pair(pair)))


#: Ranges of the pre-training warps: shift (pixels), rotation (degrees), log-scale.
WARP_RANGE = (2.0, 1.5, 0.03)


def warped_pairs(images: torch.Tensor, u: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, C, H, W) images -> pairs (B, 2, C, H, W) of each image and a copy warped by a random
    similarity transform (shift up to 2 px, rotation up to 1.5 degrees, scale within 3 %), and
    the transforms' parameters scaled to [-1, 1] (B, 4: shift x, shift y, rotation, log-scale;
    drawn uniformly unless ``u`` is given). The warped copy at pixel ``x`` shows the image at
    ``s R x + t`` (about the centre): a shift ``t`` of +1 px in x moves the content 1 px left."""
    b, _, h, w = images.shape
    if u is None:
        u = torch.rand(b, 4, device=images.device, dtype=images.dtype) * 2 - 1
    shift, rot, log_s = WARP_RANGE
    tx, ty = u[:, 0] * shift * 2 / w, u[:, 1] * shift * 2 / h  # normalised grid units
    r = torch.deg2rad(u[:, 2] * rot)
    s = torch.exp(u[:, 3] * log_s)
    theta = torch.stack(
        [
            torch.stack([s * torch.cos(r), -s * torch.sin(r), tx], dim=1),
            torch.stack([s * torch.sin(r), s * torch.cos(r), ty], dim=1),
        ],
        dim=1,
    )
    grid = nn.functional.affine_grid(theta, list(images.shape), align_corners=False)
    warped = nn.functional.grid_sample(
        images, grid, mode="bilinear", padding_mode="border", align_corners=False
    )
    return torch.stack([images, warped], dim=1), u


FlowNetModel = WithLoss[FlowNetNet, HomoscedasticLoss]


class FlowNet(RelativeBaseline[FlowNetModel]):
    """RPR_V: relative pose from two consecutive images stacked on channels."""

    #: ``pretrain_epochs``: the first epochs train on pairs of a training image and a randomly
    #: warped copy (shift up to 2 px, rotation up to 1.5 degrees, scale within 3 %), regressing the
    #: warp -- a stand-in, generated from the training images, for the Flying Chairs pre-training
    #: of the paper's FlowNet (random affine motions), whose weights are not available here. From
    #: scratch, FlowNetS needs hundreds of steps to see sub-pixel motion at all: on the synthetic
    #: quick set-up without it, validation Δp and Δq stayed at the constant-velocity reference's
    #: (0.022-0.026 m, 0.86-1.47 deg over 5 epochs) while the training loss kept falling; with 8
    #: warp epochs before 8 pose epochs, validation Δq ends at 0.35-0.64 deg (the reproduction's
    #: six FlowNet runs, synthetic generator v3, seeds 0-2; constant velocity 1.02 deg).
    options = {"dropout": 0.5, "weights": "", "pretrain_epochs": 0, "width": 1.0}
    search_space = {**TUNE_LR, **TUNE_DROPOUT}
    presets = {"quick": {**QUICK, "lr": 3e-4, "epochs": 16, "pretrain_epochs": 8}, "paper": {}}

    @property
    def pretrains(self) -> bool:
        """Warp pre-training runs from scratch only: a weights file brings its own."""
        return int(self.opts["pretrain_epochs"]) > 0 and not self.opts["weights"]

    def training_step(self, model: FlowNetModel, batch: Batch, optimizer: OptimizerLike) -> dict[str, float]:
        if self.pretrains and self.epoch < int(self.opts["pretrain_epochs"]):
            return self.warp_step(model, batch, optimizer)
        return super().training_step(model, batch, optimizer)

    def sample_spec(self) -> SampleSpec:
        return SampleSpec("rpr_v")

    def build(self, context: ModelContext) -> FlowNetModel:
        self.context = context
        model = WithLoss(FlowNetNet(self.opts["dropout"], self.opts["width"]), HomoscedasticLoss(0.0, 0.0))
        if self.pretrains:
            model.net.warp_head = nn.Linear(2048, 4)
        if self.opts["weights"]:
            self.load_weights(model, self.opts["weights"])
        return model

    def forward(self, model: FlowNetModel, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        return model(batch["images"])

    def warp_step(self, model: FlowNetModel, batch: Batch, optimizer: OptimizerLike) -> dict[str, float]:
        """One step of the motion pre-training: pairs of a training image and a randomly warped
        copy, the warp's parameters regressed from the FC 2048 feature (see ``pretrain_epochs``)."""
        pairs, target = warped_pairs(batch["images"][:, 0])
        optimizer.zero_grad(set_to_none=True)
        net = model.net
        warp_head = cast(nn.Linear, net.warp_head)  # added by build while pre-training
        pred = warp_head(net.head.hidden(net.encoder(stack_pair(pairs))))
        loss = (pred - target).abs().mean()
        self.optimise(model, loss, optimizer)
        return {"loss": float(loss.detach()), "loss_warp": float(loss.detach())}

    def load_weights(self, model: FlowNetModel, path: str) -> None:
        """FlowNetS-BN checkpoint (ClementPinard/FlowNetPytorch ``flownets_bn``): conv1..conv6."""
        state = load_state_dict_file(path)
        load_into(model.net.encoder, state, path, "FlowNetS-BN")
