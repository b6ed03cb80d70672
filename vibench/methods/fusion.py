"""The paper's fusion methods on :class:`~vibench.methods.fusion_net.VIFusionNet`.

Names (``--task apr`` = APR_V-RPR_I, odometry-aided absolute pose regression; ``--task rpr`` =
RPR_V-RPR_I, visual-inertial odometry):

==================  =========  ==============================================================
method              tasks      network
==================  =========  ==============================================================
``concat``          apr, rpr   late fusion by concatenation
``concat-bilstm``   apr, rpr   concatenation + two-layer BiLSTM(128) over the tuple's steps
``ssf``             apr, rpr   selective sensor fusion, soft mask (``--set hard=true``: Gumbel)
``ssf-bilstm``      apr, rpr   soft mask + BiLSTM
``mmtm``            apr, rpr   MMTM intermediate fusion (``--set modules=F-F``), concat + BiLSTM
``bnn``             apr, rpr   soft mask + BiLSTM predicting mean and log-variance of the
                               position (aleatoric loss); writes ``<seq>.variance.txt``:
                               aleatoric + MC-dropout variance, scaled on validation
``apr-rpr-pgo``     apr        concat + BiLSTM with absolute and relative heads, PGO at inference
==================  =========  ==============================================================

Samples: tuples of ``steps`` consecutive frames (``fusion`` samples). For apr every frame has an
IMU window (``--set imu_window=centred``, the default: past and future readings around the frame,
as the paper and the IMUNet reference; ``causal``: ending at the frame) and an absolute label;
the prediction of a test frame is
the middle frame of the tuple centred on it. For rpr every interval of the tuple has a relative
label; the prediction of an interval ``(k, k+1)`` comes from the tuple centred on ``k`` (its interval
``(steps - 1) // 2``). ``steps`` defaults to 3 with a BiLSTM (so it has context) and to 2 without
(apr: a frame and its predecessor; rpr: one interval).

Multi-task apr. As the paper's figures say ("four FC layers regress the absolute pose [p, q] and
the relative pose [Δp, Δq]"), every apr fusion network has an absolute and a relative head on the
fused feature. Its loss is ``gamma * absolute + beta * relative`` (``--set gamma=... beta=...``,
defaults 1 and 1, on top of the learned Kendall-Cipolla weights); ``apr-rpr-pgo`` adds ``alpha *
relative-from-absolute``. ``vibench predict`` writes the relative head's poses beside the
trajectory (``<sequence>.relative.txt``), and the relative error of the run is scored on them.

Losses. Absolute: position distance in units of the training positions' spread (as PoseNet) and
quaternion distance, weighted by Kendall & Cipolla's learned log-variances (init 0, -3), over all
frames of the tuple. Relative: L1 of Δp (metres) and IMUNet's quaternion multiplicative error,
learned weights (init 0, 0), over the tuple's non-degenerate intervals. The relative-from-absolute
term of ``apr-rpr-pgo`` is the paper's (and MapNet's) simple differences of consecutive predicted
absolute poses against those of the labels (quaternions made sign-continuous along the tuple).

The inertial branch on the physics (``--set gyro_residual=true``, off by default; not the paper's
networks, whose RPR_I regresses Δq from the IMU window alone): the relative head's Δq is the
interval's integrated raw gyroscope corrected by a learned constant bias and the fused features'
rotation vector, both zero at the start (``imunet-residual``'s model inside the fusion network,
:mod:`vibench.methods.fusion_net`), so an untrained network's rotation is gyro integration.
``init_imu`` may then be an ``imunet-residual`` run (its encoder, Δp head, residual rotation head
and bias) or an IMUNet run (its encoder and Δp head; the rotation starts at the integration).

Presets. ``paper`` is the paper's network and optimisation: plain fused heads (no residual
single-modality heads), nothing frozen, Adam at the paper's constant rate. ``quick`` is a
CPU-budget variant for fine-tuning from trained baselines (``init_visual``/``init_imu``): residual
heads (each output = the baseline's head + a zero-initialised fused correction, ``residual``),
a warm-up and cosine decay, and for apr the PoseNet branch kept as trained (``freeze_visual``).
Every quick value was chosen on the validation split (see the constants below).
"""

from __future__ import annotations

from typing import Any, ClassVar, Generic

import torch
from torch import nn

from vibench.api import Batch, Method, ModelContext, OptimizerLike, SampleSpec, adam
from vibench.errors import VibenchError
from vibench.methods._common import EncoderWidth, built_context
from vibench.methods.baselines import QUICK, TUNE_DROPOUT, TUNE_LR
from vibench.methods.fusion_init import init_branches
from vibench.methods.fusion_net import FusionConfig, VIFusionNet
from vibench.methods.fusion_terms import interval_mask, masked_mean, pgo_outputs, simple_difference_terms
from vibench.methods.pgo_inference import PGOInference
from vibench.nn.fusion import MMTM, parse_modules
from vibench.nn.heads import VarianceHead
from vibench.nn.inputs import denormalize_position, normalize_position
from vibench.nn.losses import (
    HomoscedasticLoss,
    aleatoric_loss,
    position_errors,
    quaternion_errors,
    quaternion_multiplicative_errors,
)
from vibench.nn.model import NetT
from vibench.nn.quaternions import normalize_quat
from vibench.samples import DEFAULT_IMU_WINDOW

#: CPU-sized engine values: an apr tuple costs ``steps`` images, so fewer samples per epoch than
#: PoseNet's. Sized for fine-tuning from trained baselines (``init_visual``/``init_imu``): a linear
#: warm-up over the first tenth of the steps, then the quick preset's cosine decay. Chosen on
#: validation: at a constant 3e-4 with no warm-up, Adam's first full-size steps threw the fine-tuned
#: PoseNet trunk off its optimum (apr validation e_med,p 0.97 m at the start, 1.37-1.80 m after each
#: epoch). From scratch, train longer (``--epochs``).
FUSION_QUICK = {**QUICK, "epochs": 3, "batch_size": 16, "samples_per_epoch": 480, "lr": 1e-4, "warmup": 0.1}
#: The quick architecture variant: residual single-modality heads, so a fine-tune from trained
#: baselines starts at their accuracy instead of from a random readout.
FUSION_QUICK_OPTIONS = {"residual": True}
#: apr: PoseNet's branch (trunk, FC 2048, pose head) kept as trained, the fusion layers and the IMU
#: encoder trained at 1e-3. Chosen on validation: fine-tuning the trunk too at 1e-4 over-fitted the
#: four training passes (apr concat validation e_med,p 0.97 -> 1.06-1.17 m while the train loss
#: fell); frozen, validation went 0.97 -> 0.89 m in two thirds of the time.
FUSION_QUICK_APR = {"lr": 1e-3, "freeze_visual": True}
FUSION_QUICK_RPR = {"epochs": 3, "samples_per_epoch": 800}


class FusionModel(nn.Module, Generic[NetT]):
    """The network plus the learnable loss weights (optimised and saved with it); generic in the
    network (``FusionModel[VIFusionNet]``) so that ``model.net`` has its type."""

    def __init__(self, net: NetT, weights: dict[str, tuple[float, float]]) -> None:
        super().__init__()
        self.net: NetT = net
        self.criteria = nn.ModuleDict({k: HomoscedasticLoss(*v) for k, v in weights.items()})
        self.frozen: list[nn.Module] = []

    def freeze(self, modules: list[nn.Module]) -> None:
        """Keep ``modules`` as initialised: no gradients, and evaluation mode (batch-norm running
        statistics and dropout) even while the rest trains."""
        for m in modules:
            m.requires_grad_(False)
        self.frozen = list(modules)
        self.train(self.training)

    def train(self, mode: bool = True) -> FusionModel[NetT]:
        super().train(mode)
        for m in self.frozen:
            m.eval()
        return self

    def forward(self, *args: Any) -> Any:
        return self.net(*args)


# ----------------------------------------------------------------------------- methods


class FusionMethod(EncoderWidth, Method[FusionModel[VIFusionNet]]):
    """Base of the VIFusionNet methods; subclasses fix the network through class attributes."""

    fusion: ClassVar[str] = "concat"
    bilstm: ClassVar[bool] = False
    uses_mmtm: ClassVar[bool] = False
    variance: ClassVar[bool] = False
    #: Option defaults are the paper's architecture (``residual`` off, nothing frozen); ``gamma`` and
    #: ``beta`` weight the absolute and relative losses (apr: both; rpr: only the relative one).
    options = {
        "steps": 0,
        "dropout": 0.25,
        "init_visual": "",
        "init_imu": "",
        "head_lr_mult": 1.0,
        "imu_window": DEFAULT_IMU_WINDOW,
        "residual": False,
        "freeze_visual": False,
        "gamma": 1.0,
        "beta": 1.0,
        "width": 1.0,
        "gyro_residual": False,
    }
    #: loss weights on a log scale around 1 (the paper tunes them with Optuna)
    search_space = {
        **TUNE_LR,
        **TUNE_DROPOUT,
        "gamma": ("float", 0.1, 10.0, True),
        "beta": ("float", 0.1, 10.0, True),
        "head_lr_mult": ("float", 0.1, 10.0, True),
    }
    presets = {
        "quick": {**FUSION_QUICK, **FUSION_QUICK_OPTIONS},
        "quick:apr": FUSION_QUICK_APR,
        "quick:rpr": FUSION_QUICK_RPR,
        "paper": {},
    }

    def __init__(self, task: str, options: dict[str, Any]) -> None:
        super().__init__(task, options)
        steps = int(self.opts["steps"]) or (3 if self.bilstm else 2)
        if steps < 2:
            raise VibenchError(f"option `steps={steps}`: fusion tuples need at least 2 frames")
        self.steps = steps
        self.modules = parse_modules(self.opts["modules"]) if self.uses_mmtm else (False, False, False)

    # -- configuration
    def config(self) -> FusionConfig:
        fusion = self.fusion
        if fusion == "ssf" and self.opts.get("hard"):
            fusion = "ssf-hard"
        return FusionConfig(
            task=self.task,
            fusion=fusion,
            bilstm=self.bilstm,
            mmtm=self.modules,
            mmtm_init=str(self.opts.get("mmtm_init", "authors")),
            relative_head=True,
            variance=self.variance,
            variance_detach=bool(self.opts.get("var_detach", False)),
            dropout=float(self.opts["dropout"]),
            residual=bool(self.opts["residual"]),
            width=float(self.opts["width"]),
            gyro_residual=bool(self.opts["gyro_residual"]),
        )

    def loss_weights(self) -> dict[str, tuple[float, float]]:
        if self.task == "rpr":
            return {"rel": (0.0, 0.0)}
        return {"abs": (0.0, -3.0), "rel": (0.0, 0.0)}

    def sample_spec(self) -> SampleSpec:
        options = {
            "steps": self.steps,
            "imu_per_frame": self.task == "apr",
            "imu_window": self.opts["imu_window"],
        }
        if self.opts["gyro_residual"]:
            options["gyro_rotation"] = True
        return SampleSpec("fusion", options)

    def build(self, context: ModelContext) -> FusionModel[VIFusionNet]:
        self.context = context
        model = FusionModel(VIFusionNet(self.config()), self.loss_weights())
        self.init_branches(model.net)
        if self.opts["freeze_visual"]:
            net = model.net
            model.freeze([m for m in (net.visual, net.visual_fc, net.base_abs) if m is not None])
        return model

    def configure_optimizer(self, model: FusionModel[VIFusionNet], lr: float) -> OptimizerLike:
        """Adam; the layers after the encoders (projections, fusion, BiLSTM, fused heads, loss
        weights) at ``head_lr_mult`` times the encoders' rate (default 1: with the residual heads
        a faster rate only adds noise to the baselines' predictions -- measured on rpr concat,
        validation Δp 0.0067 m after one epoch at 1x against 0.017 m at 10x)."""
        return adam(self.param_groups(model, lr), lr)

    def param_groups(self, model: nn.Module, lr: float) -> list[dict[str, Any]]:
        encoder_names = (
            "net.visual.",
            "net.visual_fc.",
            "net.inertial.",
            "net.mmtm.",
            "net.base_abs.",
            "net.base_rel.",
            "net.posenet.trunk.",
            "net.posenet.head.fc.",
        )
        enc: list[nn.Parameter] = []
        rest: list[nn.Parameter] = []
        var: list[nn.Parameter] = []
        for name, p in model.named_parameters():
            if name.startswith("auxnet.") or not p.requires_grad:
                continue
            if name.startswith("net.var_head."):
                var.append(p)
            else:
                (enc if name.startswith(encoder_names) else rest).append(p)
        groups = [{"params": enc, "lr": lr}, {"params": rest, "lr": lr * float(self.opts["head_lr_mult"])}]
        if var:  # BNN's log-variance head: ``var_lr_mult`` times the encoders' rate
            groups.append(
                {"params": var, "lr": lr * float(self.opts.get("var_lr_mult", self.opts["head_lr_mult"]))}
            )
        return groups

    def init_branches(self, net: VIFusionNet) -> None:
        """``--set init_visual=RUN`` / ``init_imu=RUN``: :func:`~vibench.methods.fusion_init.
        init_branches` (the visual encoder from a PoseNet/FlowNet run, the IMU encoder from an
        IMUNet or ``imunet-residual`` run)."""
        init_branches(net, self.opts, self.task)

    def initialised(self) -> bool:
        return bool(self.opts["init_visual"] or self.opts["init_imu"])

    # -- loss
    def forward(self, model: FusionModel[VIFusionNet], batch: Batch) -> dict[str, Any]:
        if self.opts["gyro_residual"]:
            return model(
                batch["images"], batch["gyro"], batch["accel"], batch["gyro_dq"], batch["gyro_dq_jac"]
            )
        return model(batch["images"], batch["gyro"], batch["accel"])

    def absolute_terms(
        self, model: FusionModel[VIFusionNet], out: dict[str, Any], batch: Batch
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-sample position and orientation losses over the tuple's frames (B,)."""
        target = normalize_position(batch["p"], built_context(self).stats)
        if self.variance and self.opts.get("attenuate", True):
            self.observe_errors(model, (out["p"] - target) ** 2)
            lp = aleatoric_loss(out["p"], target, out["log_var"])
        else:
            lp = position_errors(out["p"], target)
            if self.variance:  # the log-variance learns on the detached mean (variance_terms)
                self.observe_errors(model, (out["p"] - target) ** 2)
                self.variance_terms.append(aleatoric_loss(out["p"].detach(), target, out["log_var"]).mean())
        return lp.mean(1), quaternion_errors(out["q"], batch["q"]).mean(1)

    def relative_terms(
        self, model: FusionModel[VIFusionNet], out: dict[str, Any], batch: Batch
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per-interval Δp (L1, or aleatoric for BNN) and QME, and the valid mask (B, S-1)."""
        dp, dq = out["dp"], out["dq"]
        if self.task == "apr":  # the head at frame i predicts the interval (i-1, i)
            dp, dq = dp[:, 1:], dq[:, 1:]
        valid = interval_mask(batch["t_ns"])
        bnn = self.variance and self.task == "rpr"
        if bnn and self.opts.get("attenuate", True):
            self.observe_errors(model, ((dp - batch["dp"]) ** 2)[valid])
            lp = aleatoric_loss(dp, batch["dp"], out["log_var"])
        else:
            lp = (dp - batch["dp"]).abs().mean(-1)
            if bnn:  # the log-variance learns on the detached mean (variance_terms)
                self.observe_errors(model, ((dp - batch["dp"]) ** 2)[valid])
                self.variance_terms.append(
                    masked_mean(aleatoric_loss(dp.detach(), batch["dp"], out["log_var"]), valid)
                )
        return lp, quaternion_multiplicative_errors(dq, batch["dq"]), valid

    @staticmethod
    def variance_head(model: FusionModel[VIFusionNet]) -> VarianceHead:
        """The network's log-variance head (a ``variance`` method's; :class:`VarianceHead`)."""
        head = model.net.var_head
        if head is None:
            raise VibenchError("the fusion network has no variance head (FusionConfig.variance)")
        return head

    def predictive_variance(
        self, model: FusionModel[VIFusionNet], batch: Batch, out: dict[str, Any], m: int
    ) -> torch.Tensor:
        """The predicted variance of step ``m``, (B, 3): a ``variance`` method's (``bnn``)."""
        raise NotImplementedError(f"{type(self).__name__} predicts no variance")

    @staticmethod
    def observe_errors(model: FusionModel[VIFusionNet], sq_err: torch.Tensor) -> None:
        """Training batches calibrate the BNN's variance scale (:class:`VarianceHead`)."""
        if model.training:
            FusionMethod.variance_head(model).observe(sq_err)

    #: BNN without ``attenuate``: the log-variance's NLL terms of the batch, added to the loss
    #: outside the learned task weighting (their gradient reaches the variance head only)
    variance_terms: list[torch.Tensor]

    def loss(self, model: FusionModel[VIFusionNet], batch: Batch) -> tuple[torch.Tensor, dict[str, float]]:
        self.variance_terms = []
        out = self.forward(model, batch)
        logs: dict[str, float] = {}
        total = torch.zeros((), device=batch["images"].device)
        if "abs" in model.criteria:
            lp, lq = self.absolute_terms(model, out, batch)
            lp, lq = lp.mean(), lq.mean()
            total = total + self.weight("gamma") * model.criteria["abs"](lp, lq)
            logs.update(loss_p=float(lp.detach()), loss_q=float(lq.detach()))
        if "vo" in model.criteria:
            lp, lq = self.vo_terms(out, batch)
            total = total + self.weight("alpha") * model.criteria["vo"](lp, lq)
            logs.update(loss_vo_p=float(lp.detach()), loss_vo_q=float(lq.detach()))
        if "rel" in model.criteria:
            lp, lq, valid = self.relative_terms(model, out, batch)
            lp, lq = masked_mean(lp, valid), masked_mean(lq, valid)
            total = total + self.weight("beta") * model.criteria["rel"](lp, lq)
            logs.update(loss_dp=float(lp.detach()), loss_dq=float(lq.detach()))
        if self.variance_terms:
            nll = torch.stack(self.variance_terms).sum()
            total = total + nll
            logs.update(loss_var=float(nll.detach()))
        return total, logs

    def weight(self, name: str) -> float:
        return float(self.opts.get(name, 1.0))

    def vo_terms(self, out: dict[str, Any], batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        """Relative-from-absolute: :func:`simple_difference_terms`."""
        return simple_difference_terms(
            out["p"],
            out["q"],
            normalize_position(batch["p"], built_context(self).stats),
            batch["q"],
            batch["t_ns"],
        )

    # -- prediction
    def predict(self, model: FusionModel[VIFusionNet], batch: Batch) -> dict[str, torch.Tensor]:
        out = self.forward(model, batch)
        gates = out["gates"]
        if self.task == "apr":
            m = batch["images"].shape[1] // 2
            res = {
                "p": denormalize_position(out["p"][:, m], built_context(self).stats),
                "q": normalize_quat(out["q"][:, m]),
                "t_ns": batch["t_ns"][:, m],
            }
            if self.variance:
                res["var_p_raw"] = self.predictive_variance(model, batch, out, m)
                res["var_p"] = self.variance_head(model).calibrated(res["var_p_raw"])
            if m > 0:  # the relative head at frame m predicts the interval (m-1, m)
                res.update(pgo_outputs(out["dp"][:, m], out["dq"][:, m], batch, m))
        else:
            m = (batch["images"].shape[1] - 1) // 2
            res = {
                "dp": out["dp"][:, m],
                "dq": normalize_quat(out["dq"][:, m]),
                "t_ns": batch["t_ns"][:, m : m + 2],
            }
            if self.variance:
                res["var_dp_raw"] = self.predictive_variance(model, batch, out, m)
                res["var_dp"] = self.variance_head(model).calibrated(res["var_dp_raw"])
        for name, g in gates.items():
            res[f"gate_{name}"] = g[:, m]
        return res


class Concat(FusionMethod):
    """Late fusion by concatenation of the visual and inertial features."""


class ConcatBiLSTM(FusionMethod):
    """Late fusion by concatenation, then a two-layer BiLSTM(128) over the tuple."""

    bilstm = True


class SSF(FusionMethod):
    """Selective sensor fusion: a soft (sigmoid) mask over the concatenated features;
    ``--set hard=true`` uses the hard (straight-through Gumbel-softmax) mask instead."""

    fusion = "ssf"
    options = {**FusionMethod.options, "hard": False}
    search_space = {**FusionMethod.search_space, "hard": [False, True]}


class SSFBiLSTM(SSF):
    """Selective sensor fusion followed by the two-layer BiLSTM(128)."""

    bilstm = True


class MMTMFusion(FusionMethod):
    """MMTM intermediate fusion at the three insertion points (``--set modules=FFF``, any of the
    seven combinations such as ``F-F``), on the late concatenation + BiLSTM base model.

    ``mmtm_init`` (:class:`~vibench.nn.fusion.MMTM`): ``authors`` by default, the MMTM authors'
    initialisation (PyTorch's default ``Linear`` init, haamoon/mmtm's ``mmtm.py``), so the gates
    start spread around 1 rather than exactly at the 0.5 sigmoid the gate analysis counts
    against; ``identity`` zeroes the excitation layers (every gate 1 at the start: a module
    between trained streams leaves them as they were)."""

    bilstm = True
    uses_mmtm = True
    options = {**FusionMethod.options, "modules": "FFF", "mmtm_init": "authors"}
    search_space = {**FusionMethod.search_space, "modules": ["FFF", "FF-", "F-F", "-FF", "F--", "-F-", "--F"]}

    def __init__(self, task: str, options: dict[str, Any]) -> None:
        super().__init__(task, options)
        if self.opts["mmtm_init"] not in MMTM.INITS:
            raise VibenchError(
                f"option `mmtm_init={self.opts['mmtm_init']}`: expected one of {', '.join(MMTM.INITS)}"
            )


class AprRprPGO(PGOInference, FusionMethod):
    """APR_V-RPR_I + PGO: both branches fused (concatenation + BiLSTM, the size the paper's
    appendix gives this model), absolute and relative heads, loss ``gamma * absolute + alpha *
    relative-from-absolute + beta * relative``; at inference the absolute predictions and the
    relative head's predictions between consecutive frames go through pose graph optimisation."""

    bilstm = True
    options = {**FusionMethod.options, "alpha": 1.0, **PGOInference.pgo_options}
    search_space = {
        **FusionMethod.search_space,
        "alpha": ("float", 0.1, 10.0, True),
        **PGOInference.pgo_space,
    }

    def __init__(self, task: str, options: dict[str, Any]) -> None:
        super().__init__(task, options)
        self.check_pgo()

    def loss_weights(self) -> dict[str, tuple[float, float]]:
        return {"abs": (0.0, -3.0), "vo": (0.0, -3.0), "rel": (0.0, 0.0)}
