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
as the paper and the IMUNet reference; ``causal``: ending at the frame) and an absolute label; the prediction of a test frame is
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

Presets. ``paper`` is the paper's network and optimisation: plain fused heads (no residual
single-modality heads), nothing frozen, Adam at the paper's constant rate. ``quick`` is a
CPU-budget variant for fine-tuning from trained baselines (``init_visual``/``init_imu``): residual
heads (each output = the baseline's head + a zero-initialised fused correction, ``residual``),
a warm-up and cosine decay, and for apr the PoseNet branch kept as trained (``freeze_visual``).
Every quick value was chosen on the validation split (see the constants below).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import torch
from torch import nn

from vibench.api import Method, ModelContext, SampleSpec, adam
from vibench.data.samples import DEFAULT_IMU_WINDOW
from vibench.errors import VibenchError
from vibench.methods._common import load_branch, load_state_dict_file
from vibench.methods.baselines import QUICK, TUNE_DROPOUT, TUNE_LR
from vibench.methods.fusion_net import FusionConfig, VIFusionNet
from vibench.nn.fusion import parse_modules
from vibench.nn.heads import gaussian_nll  # noqa: F401 - bnn's NLL; also imported from here
from vibench.nn.inputs import denormalize_position, normalize_position
from vibench.nn.losses import (
    HomoscedasticLoss,
    aleatoric_loss,
    normalize_quat,
    position_errors,
    quaternion_errors,
    quaternion_multiplicative_errors,
    same_hemisphere,
    sign_continuous,
)

#: CPU-sized engine values: an apr tuple costs ``steps`` images, so fewer samples per epoch than
#: PoseNet's. Sized for fine-tuning from trained baselines (``init_visual``/``init_imu``): a linear
#: warm-up over the first tenth of the steps, then the quick preset's cosine decay. Chosen on
#: validation: at a constant 3e-4 with no warm-up, Adam's first full-size steps threw the fine-tuned
#: PoseNet trunk off its optimum (apr validation e_med,p 0.97 m at the start, 1.37-1.80 m after each
#: epoch). From scratch, train longer (``--epochs``).
FUSION_QUICK = {**QUICK, "epochs": 3, "batch_size": 16, "samples_per_epoch": 480, "lr": 1e-4,
                "warmup": 0.1}
#: The quick architecture variant: residual single-modality heads, so a fine-tune from trained
#: baselines starts at their accuracy instead of from a random readout.
FUSION_QUICK_OPTIONS = {"residual": True}
#: apr: PoseNet's branch (trunk, FC 2048, pose head) kept as trained, the fusion layers and the IMU
#: encoder trained at 1e-3. Chosen on validation: fine-tuning the trunk too at 1e-4 over-fitted the
#: four training passes (apr concat validation e_med,p 0.97 -> 1.06-1.17 m while the train loss
#: fell); frozen, validation went 0.97 -> 0.89 m in two thirds of the time.
FUSION_QUICK_APR = {"lr": 1e-3, "freeze_visual": True}
FUSION_QUICK_RPR = {"epochs": 3, "samples_per_epoch": 800}


# ----------------------------------------------------------------------------- per-sample terms


def masked_mean(x: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    if mask is None:
        return x.mean()
    m = mask.to(x.dtype)
    return (x * m).sum() / m.sum().clamp_min(1.0)


def interval_mask(t_ns: torch.Tensor) -> torch.Tensor:
    """(B, S) frame stamps -> (B, S-1): True where the interval has length (tuples repeat their
    end frames; such intervals carry no label information)."""
    return t_ns[:, 1:] != t_ns[:, :-1]


def simple_difference_terms(p: torch.Tensor, q: torch.Tensor, target_p: torch.Tensor,
                            target_q: torch.Tensor, t_ns: torch.Tensor
                            ) -> tuple[torch.Tensor, torch.Tensor]:
    """The paper's (and MapNet's) relative-from-absolute loss v_ij: simple differences of
    consecutive predicted poses (positions in normalised units, normalised quaternions) against
    those of the labels, averaged over the tuple's non-degenerate intervals. Labels are made
    sign-continuous along the tuple and each predicted quaternion takes its label's sign (the
    absolute loss is sign-blind), so a yaw through 180 degrees is no jump."""
    target_q = sign_continuous(target_q)
    q = same_hemisphere(normalize_quat(q), target_q)
    lp = position_errors(p[:, 1:] - p[:, :-1], target_p[:, 1:] - target_p[:, :-1])
    lq = (q[:, 1:] - q[:, :-1] - (target_q[:, 1:] - target_q[:, :-1])).norm(dim=-1)
    valid = interval_mask(t_ns)
    return masked_mean(lp, valid), masked_mean(lq, valid)


def pgo_outputs(dp: torch.Tensor, dq: torch.Tensor, batch: dict[str, Any], m: int
                ) -> dict[str, torch.Tensor]:
    """The relative prediction of the interval ``(m-1, m)`` ending at the tuple's middle frame
    ``m``: written as ``<sequence>.relative.txt`` (with both ends' stamps ``rel_t_ns``) and read by
    :class:`PGOInference` (with both ends' frame indices ``rel_index``)."""
    return {"rel_dp": dp, "rel_dq": normalize_quat(dq), "rel_t_ns": batch["t_ns"][:, m - 1:m + 1],
            "rel_index": batch["index"][:, m - 1:m + 1], "node": batch["index"][:, m]}


class FusionModel(nn.Module):
    """The network plus the learnable loss weights (optimised and saved with it)."""

    def __init__(self, net: nn.Module, weights: dict[str, tuple[float, float]]) -> None:
        super().__init__()
        self.net = net
        self.criteria = nn.ModuleDict({k: HomoscedasticLoss(*v) for k, v in weights.items()})
        self.frozen: list[nn.Module] = []

    def freeze(self, modules: list[nn.Module]) -> None:
        """Keep ``modules`` as initialised: no gradients, and evaluation mode (batch-norm running
        statistics and dropout) even while the rest trains."""
        for m in modules:
            m.requires_grad_(False)
        self.frozen = list(modules)
        self.train(self.training)

    def train(self, mode: bool = True) -> FusionModel:
        super().train(mode)
        for m in self.frozen:
            m.eval()
        return self

    def forward(self, *args: Any) -> Any:
        return self.net(*args)


# ----------------------------------------------------------------------------- methods


class FusionMethod(Method):
    """Base of the VIFusionNet methods; subclasses fix the network through class attributes."""

    tasks: ClassVar[tuple[str, ...]] = ("apr", "rpr")
    inputs = ("camera", "imu")
    fusion: ClassVar[str] = "concat"
    bilstm: ClassVar[bool] = False
    uses_mmtm: ClassVar[bool] = False
    variance: ClassVar[bool] = False
    #: Option defaults are the paper's architecture (``residual`` off, nothing frozen); ``gamma`` and
    #: ``beta`` weight the absolute and relative losses (apr: both; rpr: only the relative one).
    options = {"steps": 0, "dropout": 0.25, "init_visual": "", "init_imu": "", "head_lr_mult": 1.0,
               "imu_window": DEFAULT_IMU_WINDOW, "residual": False, "freeze_visual": False,
               "gamma": 1.0, "beta": 1.0}
    #: loss weights on a log scale around 1 (the paper tunes them with Optuna)
    search_space = {**TUNE_LR, **TUNE_DROPOUT, "gamma": ("float", 0.1, 10.0, True),
                    "beta": ("float", 0.1, 10.0, True), "head_lr_mult": ("float", 0.1, 10.0, True)}
    presets = {"quick": {**FUSION_QUICK, **FUSION_QUICK_OPTIONS}, "quick:apr": FUSION_QUICK_APR,
               "quick:rpr": FUSION_QUICK_RPR, "paper": {}}

    def __init__(self, task: str, options: dict[str, Any]) -> None:
        super().__init__(task, options)
        steps = int(self.opts["steps"]) or (3 if self.bilstm else 2)
        if steps < 2:
            raise VibenchError(f"--set steps={steps}: fusion tuples need at least 2 frames")
        self.steps = steps
        self.modules = (parse_modules(self.opts["modules"]) if self.uses_mmtm
                        else (False, False, False))

    # -- configuration
    def config(self) -> FusionConfig:
        fusion = self.fusion
        if fusion == "ssf" and self.opts.get("hard"):
            fusion = "ssf-hard"
        return FusionConfig(task=self.task, fusion=fusion, bilstm=self.bilstm, mmtm=self.modules,
                            relative_head=True, variance=self.variance,
                            variance_detach=bool(self.opts.get("var_detach", False)),
                            dropout=float(self.opts["dropout"]),
                            residual=bool(self.opts["residual"]))

    def loss_weights(self) -> dict[str, tuple[float, float]]:
        if self.task == "rpr":
            return {"rel": (0.0, 0.0)}
        return {"abs": (0.0, -3.0), "rel": (0.0, 0.0)}

    def sample_spec(self) -> SampleSpec:
        return SampleSpec("fusion", {"steps": self.steps, "imu_per_frame": self.task == "apr",
                                     "imu_window": self.opts["imu_window"]})

    def build(self, context: ModelContext) -> nn.Module:
        self.context = context
        model = FusionModel(VIFusionNet(self.config()), self.loss_weights())
        self.init_branches(model.net)
        if self.opts["freeze_visual"]:
            net = model.net
            model.freeze([m for m in (net.visual, net.visual_fc, net.base_abs) if m is not None])
        return model

    def configure_optimizer(self, model: nn.Module, lr: float) -> torch.optim.Optimizer:
        """Adam; the layers after the encoders (projections, fusion, BiLSTM, fused heads, loss
        weights) at ``head_lr_mult`` times the encoders' rate (default 1: with the residual heads
        a faster rate only adds noise to the baselines' predictions -- measured on rpr concat,
        validation Δp 0.0067 m after one epoch at 1x against 0.017 m at 10x)."""
        return adam(self.param_groups(model, lr), lr)

    def param_groups(self, model: nn.Module, lr: float) -> list[dict[str, Any]]:
        encoder_names = ("net.visual.", "net.visual_fc.", "net.inertial.", "net.mmtm.",
                         "net.base_abs.", "net.base_rel.",
                         "net.posenet.trunk.", "net.posenet.head.fc.")
        enc, rest, var = [], [], []
        for name, p in model.named_parameters():
            if name.startswith("auxnet.") or not p.requires_grad:
                continue
            if name.startswith("net.var_head."):
                var.append(p)
            else:
                (enc if name.startswith(encoder_names) else rest).append(p)
        groups = [{"params": enc, "lr": lr},
                  {"params": rest, "lr": lr * float(self.opts["head_lr_mult"])}]
        if var:  # BNN's log-variance head: ``var_lr_mult`` times the encoders' rate
            groups.append({"params": var, "lr": lr * float(self.opts.get(
                "var_lr_mult", self.opts["head_lr_mult"]))})
        return groups

    def init_branches(self, net: VIFusionNet) -> None:
        """``--set init_visual=RUN`` / ``init_imu=RUN``: start the visual encoder from a trained
        PoseNet (apr) or FlowNet (rpr) run, the IMU encoder from an IMUNet run (a run directory,
        a checkpoint, or a bare state dict of the encoder), as the paper starts from pretrained
        single-modality networks."""
        if self.opts["init_visual"]:
            path = self.opts["init_visual"]
            state = load_state_dict_file(path)
            load_branch(net.visual, state, path,
                        ("net.trunk.", "net.encoder.", "net.net.visual.", ""),
                        "GoogLeNet trunk" if self.task == "apr" else "FlowNetS-BN encoder")
            # the baseline's FC 2048 too, when the file has it (not in ImageNet/FlyingChairs files)
            load_branch(net.visual_fc, state, path, ("net.head.fc.", "net.net.visual_fc."),
                        "FC 2048", optional=True)
            if net.base_abs is not None:  # PoseNet's position and orientation FCs
                load_branch(net.base_abs, state, path, ("net.head.", "net.net.base_abs."),
                            "PoseNet head", optional=True)
        if self.opts["init_imu"]:
            path = self.opts["init_imu"]
            state = load_state_dict_file(path)
            load_branch(net.inertial, state, path, ("net.encoder.", "net.net.inertial.", ""),
                        "IMUNet encoder")
            if net.base_rel is not None:  # IMUNet's Δp and Δq FCs
                load_branch(net.base_rel, state, path, ("net.head.", "net.net.base_rel."),
                            "IMUNet head", optional=True)

    def initialised(self) -> bool:
        return bool(self.opts["init_visual"] or self.opts["init_imu"])

    # -- loss
    def forward(self, model: nn.Module, batch: dict[str, Any]) -> dict[str, Any]:
        return model(batch["images"], batch["gyro"], batch["accel"])

    def absolute_terms(self, model: nn.Module, out: dict[str, Any], batch: dict[str, Any]
                       ) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-sample position and orientation losses over the tuple's frames (B,)."""
        target = normalize_position(batch["p"], self.context.stats)
        if self.variance and self.opts.get("attenuate", True):
            self.observe_errors(model, (out["p"] - target) ** 2)
            lp = aleatoric_loss(out["p"], target, out["log_var"])
        else:
            lp = position_errors(out["p"], target)
            if self.variance:  # the log-variance learns on the detached mean (variance_terms)
                self.observe_errors(model, (out["p"] - target) ** 2)
                self.variance_terms.append(
                    aleatoric_loss(out["p"].detach(), target, out["log_var"]).mean())
        return lp.mean(1), quaternion_errors(out["q"], batch["q"]).mean(1)

    def relative_terms(self, model: nn.Module, out: dict[str, Any], batch: dict[str, Any]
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
                self.variance_terms.append(masked_mean(
                    aleatoric_loss(dp.detach(), batch["dp"], out["log_var"]), valid))
        return lp, quaternion_multiplicative_errors(dq, batch["dq"]), valid

    @staticmethod
    def observe_errors(model: nn.Module, sq_err: torch.Tensor) -> None:
        """Training batches calibrate the BNN's variance scale (:class:`VarianceHead`)."""
        if model.training:
            model.net.var_head.observe(sq_err)

    #: BNN without ``attenuate``: the log-variance's NLL terms of the batch, added to the loss
    #: outside the learned task weighting (their gradient reaches the variance head only)
    variance_terms: list[torch.Tensor]

    def loss(self, model: nn.Module, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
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

    def vo_terms(self, out: dict[str, Any], batch: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor]:
        """Relative-from-absolute: :func:`simple_difference_terms`."""
        return simple_difference_terms(out["p"], out["q"],
                                       normalize_position(batch["p"], self.context.stats),
                                       batch["q"], batch["t_ns"])

    # -- prediction
    def predict(self, model: nn.Module, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        out = self.forward(model, batch)
        gates = out["gates"]
        if self.task == "apr":
            m = batch["images"].shape[1] // 2
            res = {"p": denormalize_position(out["p"][:, m], self.context.stats),
                   "q": normalize_quat(out["q"][:, m]), "t_ns": batch["t_ns"][:, m]}
            if self.variance:
                res["var_p_raw"] = self.predictive_variance(model, batch, out, m)
                res["var_p"] = model.net.var_head.calibrated(res["var_p_raw"])
            if m > 0:  # the relative head at frame m predicts the interval (m-1, m)
                res.update(pgo_outputs(out["dp"][:, m], out["dq"][:, m], batch, m))
        else:
            m = (batch["images"].shape[1] - 1) // 2
            res = {"dp": out["dp"][:, m], "dq": normalize_quat(out["dq"][:, m]),
                   "t_ns": batch["t_ns"][:, m:m + 2]}
            if self.variance:
                res["var_dp_raw"] = self.predictive_variance(model, batch, out, m)
                res["var_dp"] = model.net.var_head.calibrated(res["var_dp_raw"])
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
    seven combinations such as ``F-F``), on the late concatenation + BiLSTM base model."""

    bilstm = True
    uses_mmtm = True
    options = {**FusionMethod.options, "modules": "FFF"}
    search_space = {**FusionMethod.search_space,
                    "modules": ["FFF", "FF-", "F-F", "-FF", "F--", "-F-", "--F"]}


#: BNN's uncertainty options: ``mc_samples`` Monte-Carlo dropout passes at prediction (0:
#: aleatoric only, as the paper), ``calibrate`` the variance's calibration on validation (a scale
#: per axis and, with ``var_temper``, a temperature of the log-variances), ``var_lr_mult`` the
#: log-variance head's rate (times the encoders'), ``var_detach`` the head reading the fused
#: feature without back-propagating into it, ``var_fit`` the head fitted to convergence after
#: every epoch on ``var_fit_samples`` training samples in eval mode (L2 ``var_fit_l2`` on
#: standardised features; :meth:`BNN.end_epoch`), each also entering corrupted by every corruption
#: of ``var_fit_corrupt`` with the weight ``var_fit_corrupt_weight``. Chosen on the validation
#: split of the synthetic dataset (bnn, seed 0, quick; benchmarks/README.md, bench_bnn.py): with
#: the head's gradient steps alone Spearman's rho of variance against squared error was 0.14 on
#: validation; fitted on eval-mode training features 0.48 (l2 1e-3) to 0.57 (1e-4); fitted on
#: training-mode features (dropout on) only 0.23. Fitted on clean images only, the head was
#: overconfident on corrupted ones (apr validation NLL 55.9 and 30.9 nats on salt-and-pepper and
#: occlusion copies, against 1.75 clean); the corruptions and their weight are those of least mean
#: validation NLL over the clean, salt-and-pepper and occlusion copies of the validation split
#: (``benchmarks/bench_bnn_choice.py``, seed 0: apr 4.39 nats with weight 0.25, 4.49 with 0.5,
#: 4.68 with 1, 5.09 adding ``patch``; rpr within 0.04 nats of each other; least sum of both).
#: Blur is in neither the fit nor the choice. Monte-Carlo dropout passes made validation worse
#: (rho -0.25 with 16 passes against -0.05 without, before the fit), so they are off unless asked
#: for.
#: ``attenuate`` (the paper's loss): the mean's errors weighted by the predicted ``exp(-s)``; off,
#: the mean trains on the fusion methods' own loss (L1 of Δp, PoseNet's position error) and the
#: log-variance on the detached mean, outside the task weighting -- with the fitted head the
#: attenuated loss let Δp's NLL (variances of ~1e-5 m²) dominate the shared features: validation
#: Δe_med,q of rpr 0.32° (3 seeds) against 0.22° for ssf-bilstm, the same network without the
#: variance, and 0.26° for IMUNet.
BNN_OPTIONS = {"mc_samples": 0, "calibrate": True, "var_temper": True, "var_lr_mult": 10.0,
               "var_detach": True, "var_fit": True, "var_fit_samples": 1024, "var_fit_l2": 1e-4,
               "attenuate": False, "var_fit_corrupt": "salt-pepper,occlusion",
               "var_fit_corrupt_weight": 0.25}
#: corruptions ``var_fit_corrupt`` may name (those that need no other image of the sequence)
FIT_CORRUPTIONS = ("salt_pepper", "blur", "noise_blur", "occlusion", "patch")


def corrupt_images(images: torch.Tensor, stats: Any, names: tuple[str, ...], levels: np.ndarray,
                   keys: np.ndarray, seed: int) -> torch.Tensor:
    """Normalised image tuples (B, S, C, H, W) corrupted as ``vibench predict --corrupt`` would
    corrupt the uint8 images they were made from: sample ``b`` by ``names[b % len(names)]`` at
    level ``levels[b]`` (1-5), keyed by ``keys[b]`` (its frame rows), seeded by ``seed``."""
    from vibench.data.corruptions import Corruption

    mean = torch.as_tensor(stats.image_mean, dtype=images.dtype).view(-1, 1, 1)
    std = torch.as_tensor(stats.image_std, dtype=images.dtype).view(-1, 1, 1)
    raw = ((images.detach().cpu() * std + mean) * 255.0).round().clamp(0, 255).to(torch.uint8)
    out = raw.numpy().copy()
    for b in range(out.shape[0]):
        fn = Corruption(names[b % len(names)], int(levels[b]), seed)
        for t in range(out.shape[1]):
            frame = np.moveaxis(out[b, t], 0, -1)  # (H, W, C)
            out[b, t] = np.moveaxis(fn(frame, key=int(keys[b, t])), -1, 0)
    back = (torch.from_numpy(out).to(images.dtype) / 255.0 - mean) / std
    return back.to(images.device)


def rank_correlation(a: torch.Tensor, b: torch.Tensor) -> float:
    """Spearman's rho of two 1-d tensors (ranks by sorting; ties are measure-zero here)."""
    if len(a) < 2:
        return math.nan
    ra = torch.argsort(torch.argsort(a)).double()
    rb = torch.argsort(torch.argsort(b)).double()
    return float(torch.corrcoef(torch.stack([ra, rb]))[0, 1])


class BNN(SSFBiLSTM):
    """Bayesian late fusion: soft mask + BiLSTM predicting the position (apr) or Δp (rpr) with a
    per-axis log-variance, trained with Kendall & Gal's aleatoric loss; the predicted variances are
    written beside the trajectory (``<sequence>.variance.txt``, m²).

    The written variance is Kendall & Gal's (2017) predictive variance ``v = aleatoric +
    epistemic``, calibrated on validation: ``calib * exp(centre + temper * (log v - centre))``
    (:meth:`~vibench.nn.heads.VarianceHead.calibrated`).

    - aleatoric: ``exp(s)`` of the log-variance head (:class:`~vibench.nn.heads.VarianceHead`),
      with dropout off. It learns what is hard *in the training data*.
    - epistemic (``--set mc_samples=T``, 0 turns it off): the variance of the position (Δp) over
      ``T`` passes with the training-time dropout of the layers after the encoders on
      (Monte-Carlo dropout; the encoders run once, see
      :meth:`~vibench.methods.fusion_net.VIFusionNet.dropout_samples`). It is meant to grow where
      the model is unsure of its own weights, e.g. on inputs unlike the training images, which
      the aleatoric head never saw. The passes are seeded by the run's seed and the batch, so a
      prediction is repeatable; the reported pose stays the deterministic (dropout off) one, so
      the accuracy does not depend on ``T``.
    - calibration (``--set calibrate=true``): fitted at every validation, on the validation split
      only: the temperature ``temper`` of the log-variances (``var_temper``; 0-2, 1 when off) and
      one scale ``calib`` per axis of least Gaussian NLL, saved in the checkpoint and recorded per
      epoch in ``metrics.csv`` (``var_scale_x/y/z``, ``var_temper``, with the validation NLL
      ``val_nll`` and Spearman's ``val_var_rho`` of variance against squared error). A
      temperature below 1 says the head's log-variances spread wider than the errors' do on
      held-out data; the outputs ``var_p_raw`` / ``var_dp_raw`` are the uncalibrated ones.

    ``var_lr_mult`` and ``var_detach`` give the per-sample head its own rate and keep its gradient
    out of the shared features (the mean's accuracy is then what the other losses make it).
    """

    variance = True
    options = {**SSFBiLSTM.options, **BNN_OPTIONS}
    #: ``paper``: the paper's loss (attenuated by the predicted variance) and no fit of the head
    #: (a 1000-epoch training has the steps to train it); ``quick`` keeps the defaults above.
    presets = {**SSFBiLSTM.presets,
               "paper": {**SSFBiLSTM.presets.get("paper", {}), "attenuate": True, "var_fit": False}}

    def __init__(self, task: str, options: dict[str, Any]) -> None:
        super().__init__(task, options)
        passes = int(self.opts["mc_samples"])
        if passes < 0 or passes == 1:
            raise VibenchError(f"--set mc_samples={passes}: 0 (aleatoric variance only) or at "
                               "least 2 Monte-Carlo dropout passes")
        if not float(self.opts["var_lr_mult"]) > 0:
            raise VibenchError(f"--set var_lr_mult={self.opts['var_lr_mult']}: must be > 0")
        self.fit_corruptions()  # an unknown name is refused before anything runs
        if self.opts["var_fit"] and not self.opts["var_detach"]:
            raise VibenchError("--set var_fit=true needs var_detach=true (the fit replaces the "
                               "head, which would otherwise shape the shared features)")
        if int(self.opts["var_fit_samples"]) < 2 or not float(self.opts["var_fit_l2"]) >= 0:
            raise VibenchError("--set var_fit_samples must be >= 2 and var_fit_l2 >= 0 (got "
                               f"{self.opts['var_fit_samples']}, {self.opts['var_fit_l2']})")
        if not float(self.opts["var_fit_corrupt_weight"]) >= 0:
            raise VibenchError("--set var_fit_corrupt_weight="
                               f"{self.opts['var_fit_corrupt_weight']}: must be >= 0")

    def predictive_variance(self, model: nn.Module, batch: dict[str, Any], out: dict[str, Any],
                            m: int) -> torch.Tensor:
        """Per-axis *uncalibrated* variance of step ``m``'s position (apr, m²) or Δp (rpr, m²),
        (B, 3); :meth:`~vibench.nn.heads.VarianceHead.calibrated` gives the written one."""
        var = torch.exp(out["log_var"][:, m])
        if int(self.opts["mc_samples"]):
            var = var + self.dropout_variance(model, batch, m)
        if self.task == "apr":  # normalised units -> metres
            std = torch.as_tensor(self.context.stats.position_std, dtype=var.dtype,
                                  device=var.device)
            var = var * std**2
        return var

    def end_epoch(self, model: nn.Module, train: Any, device: torch.device) -> dict[str, float]:
        """``var_fit``: fit the log-variance head to convergence on the training split.

        ``var_fit_samples`` training samples, evenly spaced (the same every epoch), run through
        the model in eval mode -- the features the head reads at prediction, without dropout --
        and the head's linear layer is fitted to their squared errors (the units of the loss:
        normalised positions for apr, metres for rpr Δp) by :func:`~vibench.nn.heads.
        fit_log_variance`. The head reads detached features (``var_detach``), so the fit changes
        no prediction of the pose, only its variance.

        ``var_fit_corrupt`` (comma-separated names of :mod:`vibench.data.corruptions`; default
        ``salt-pepper,occlusion``, empty for none): each fit sample also enters corrupted by each
        of those corruptions, at a level 1-5 drawn per sample and corruption once per run seed,
        weighted ``var_fit_corrupt_weight`` against its clean copy's 1, so the head sees what
        errors degraded images give -- a clean training split has none. Only the variance learns
        from them; the poses never see them.
        """
        if not self.opts["var_fit"]:
            return {}
        from torch.utils.data import DataLoader, Subset

        from vibench.nn.heads import fit_log_variance

        n = min(int(self.opts["var_fit_samples"]), len(train))
        if n < 2:
            return {}
        corrupt = self.fit_corruptions()
        weight_corrupt = float(self.opts["var_fit_corrupt_weight"])
        seed = int(self.context.config.get("seed", 0)) if self.context is not None else 0
        levels = np.random.default_rng([seed, 5]).integers(1, 6, size=(max(len(corrupt), 1), n))
        index = np.linspace(0, len(train) - 1, n).round().astype(int).tolist()
        head = model.net.var_head
        seen: list[torch.Tensor] = []
        hook = head.register_forward_hook(lambda _m, inputs, _o: seen.append(inputs[0]))
        feats, errs, weights = [], [], []

        def passes(batch: dict[str, Any], first: int) -> list[tuple[dict[str, Any], float]]:
            """The clean batch (weight 1), then a copy per corruption of ``var_fit_corrupt``."""
            out = [(batch, 1.0)]
            if not corrupt or weight_corrupt == 0:
                return out
            b = batch["images"].shape[0]
            for k, name in enumerate(corrupt):
                out.append((self.corrupted(batch, name, levels[k, first:first + b], seed),
                            weight_corrupt))
            return out

        try:
            with torch.inference_mode():
                first = 0
                for clean in DataLoader(Subset(train, index), batch_size=128, shuffle=False):
                    clean = {k: v.to(device) if isinstance(v, torch.Tensor) else v
                             for k, v in clean.items()}
                    for batch, weight in passes(clean, first):
                        seen.clear()
                        f, sq = self.fit_pair(self.forward(model, batch), batch, seen[-1])
                        feats.append(f.float().cpu())
                        errs.append(sq.float().cpu())
                        weights.append(torch.full((len(f),), weight))
                    first += clean["images"].shape[0]
        finally:
            hook.remove()
        return fit_log_variance(head, torch.cat(feats), torch.cat(errs),
                                float(self.opts["var_fit_l2"]), weight=torch.cat(weights))

    def corrupted(self, batch: dict[str, Any], name: str, levels: np.ndarray,
                  seed: int) -> dict[str, Any]:
        """``batch`` with its images corrupted by ``name`` at ``levels`` (one per sample, 1-5),
        keyed by their frame rows, as :func:`corrupt_images` does."""
        images = batch["images"]
        b = images.shape[0]
        keys = batch["index"].cpu().numpy() if "index" in batch else np.zeros((b, 1), int)
        keys = np.broadcast_to(keys, images.shape[:2])
        return {**batch, "images": corrupt_images(images, self.context.stats, (name,), levels,
                                                  keys, seed)}

    def fit_pair(self, out: dict[str, Any], batch: dict[str, Any], f: torch.Tensor
                 ) -> tuple[torch.Tensor, torch.Tensor]:
        """The head's features at the predicted step and their squared errors, in the loss's
        units (normalised positions for apr, metres of Δp for rpr; rpr's empty intervals left out)."""
        if self.task == "apr":
            m = batch["images"].shape[1] // 2
            target = normalize_position(batch["p"], self.context.stats)[:, m]
            return f[:, m], (out["p"][:, m] - target) ** 2
        m = (batch["images"].shape[1] - 1) // 2
        keep = interval_mask(batch["t_ns"])[:, m]
        return f[:, m][keep], ((out["dp"][:, m] - batch["dp"][:, m]) ** 2)[keep]

    def fit_corruptions(self) -> tuple[str, ...]:
        """``var_fit_corrupt``: comma-separated corruption names, or empty."""
        names = tuple(n.strip().lower().replace("-", "_")
                      for n in str(self.opts["var_fit_corrupt"]).split(",") if n.strip())
        for name in names:
            if name not in FIT_CORRUPTIONS:
                from vibench.errors import UnknownNameError

                raise UnknownNameError("var_fit_corrupt corruption", name, FIT_CORRUPTIONS)
        return names

    def dropout_variance(self, model: nn.Module, batch: dict[str, Any], m: int) -> torch.Tensor:
        """Variance over ``mc_samples`` dropout passes of step ``m``'s position output, (B, 3)."""
        images = batch["images"]
        seed = int(self.context.config.get("seed", 0)) * 1_000_003 + int(batch["index"][0, 0])
        with torch.random.fork_rng(devices=[images.device] if images.is_cuda else []):
            torch.manual_seed(seed)
            passes = model.net.dropout_samples(images, batch["gyro"], batch["accel"],
                                               int(self.opts["mc_samples"]))
        key = "p" if self.task == "apr" else "dp"
        return torch.stack([o[key][:, m] for o in passes]).var(0)

    def calibrate(self, model: nn.Module, outputs: dict[str, torch.Tensor],
                  labels: dict[str, torch.Tensor]) -> dict[str, float]:
        """Fit the variance's calibration on the validation predictions (``calibrate``: a scale
        per axis and, with ``var_temper``, a temperature) and report the validation NLL, rank
        correlation, scale and temperature."""
        head = model.net.var_head
        if self.task == "apr":
            target, pred, raw, keep = labels["p"], outputs["p"], outputs["var_p_raw"], None
        else:
            target, pred, raw = labels["dp"], outputs["dp"], outputs["var_dp_raw"]
            keep = outputs["t_ns"][:, 0] != outputs["t_ns"][:, 1]
        sq = (pred.double() - target[:, target.shape[1] // 2].double()) ** 2
        raw = raw.double()
        if keep is not None:
            sq, raw = sq[keep], raw[keep]
        if self.opts["calibrate"] and len(sq):
            head.fit_calibration(sq, raw, temper=bool(self.opts["var_temper"]))
        var = head.calibrated(raw)
        scale = head.calib.detach().cpu().tolist()
        return {"val_nll": gaussian_nll(sq, var),
                "val_var_rho": rank_correlation(var.sum(1), sq.sum(1)),
                **{f"var_scale_{axis}": float(v) for axis, v in zip("xyz", scale)},
                "var_temper": float(head.temper)}


# ----------------------------------------------------------------------------- PGO at inference


class PGOInference:
    """Mixin: pose graph optimisation of a sequence's absolute predictions with the relative
    predictions of an independent head (``rel_dp``, ``rel_dq`` between frames ``rel_index``).

    Options: ``pgo`` = ``window`` (MapNet's sliding window of ``pgo_window`` frames, the middle
    pose kept), ``full`` (the whole trajectory as one graph) or ``none``; the four ``pgo_sigma_*``
    standard deviations (metres, radians) of :mod:`vibench.pgo`.
    """

    pgo_options: ClassVar[dict[str, Any]] = {
        "pgo": "window", "pgo_window": 7, "pgo_sigma_abs_t": 1.0, "pgo_sigma_abs_r": 0.1,
        "pgo_sigma_rel_t": 0.05, "pgo_sigma_rel_r": 0.02,
    }
    #: PGO standard deviations, a decade either side of the defaults
    pgo_space: ClassVar[dict[str, Any]] = {
        "pgo_sigma_abs_t": ("float", 0.1, 10.0, True), "pgo_sigma_abs_r": ("float", 0.01, 1.0, True),
        "pgo_sigma_rel_t": ("float", 0.005, 0.5, True), "pgo_sigma_rel_r": ("float", 0.002, 0.2, True),
    }
    opts: dict[str, Any]

    def check_pgo(self) -> None:
        if self.opts["pgo"] not in ("window", "full", "none"):
            from vibench.errors import UnknownNameError

            raise UnknownNameError("--set pgo mode", self.opts["pgo"], ("window", "full", "none"))

    def postprocess(self, outputs: dict[str, Any], sequence: Any) -> dict[str, Any]:
        from vibench import pgo

        graph_keys = ("rel_index", "node")  # the relative poses themselves are written too
        if self.opts["pgo"] == "none" or "rel_dp" not in outputs:
            return {k: v for k, v in outputs.items() if k not in graph_keys}
        node = outputs["node"].astype(np.int64)
        pairs = outputs["rel_index"].astype(np.int64)
        keep = pairs[:, 0] != pairs[:, 1]
        a = np.searchsorted(node, pairs[keep, 0])
        b = np.searchsorted(node, pairs[keep, 1])
        ok = (a < len(node)) & (b < len(node))
        ok[ok] &= (node[a[ok]] == pairs[keep][ok, 0]) & (node[b[ok]] == pairs[keep][ok, 1])
        rel_pairs = np.column_stack([a[ok], b[ok]])
        dp = outputs["rel_dp"][keep][ok].astype(np.float64)
        dq = outputs["rel_dq"][keep][ok].astype(np.float64)
        sig = {k: float(self.opts[f"pgo_{k}"]) for k in
               ("sigma_abs_t", "sigma_abs_r", "sigma_rel_t", "sigma_rel_r")}
        p, q = outputs["p"].astype(np.float64), outputs["q"].astype(np.float64)
        if self.opts["pgo"] == "full" or len(p) < 3:
            res = pgo.optimize(p, q, rel_pairs, dp, dq, **sig)
        else:
            res = pgo.optimize_windows(p, q, rel_pairs, dp, dq, window=int(self.opts["pgo_window"]),
                                       **sig)
        out = {k: v for k, v in outputs.items() if k not in graph_keys}
        out["p"], out["q"] = res.p, res.q
        return out


class AprRprPGO(PGOInference, FusionMethod):
    """APR_V-RPR_I + PGO: both branches fused (concatenation + BiLSTM, the size the paper's
    appendix gives this model), absolute and relative heads, loss ``gamma * absolute + alpha *
    relative-from-absolute + beta * relative``; at inference the absolute predictions and the
    relative head's predictions between consecutive frames go through pose graph optimisation."""

    tasks = ("apr",)
    bilstm = True
    options = {**FusionMethod.options, "alpha": 1.0, **PGOInference.pgo_options}
    search_space = {**FusionMethod.search_space, "alpha": ("float", 0.1, 10.0, True),
                    **PGOInference.pgo_space}

    def __init__(self, task: str, options: dict[str, Any]) -> None:
        super().__init__(task, options)
        self.check_pgo()

    def loss_weights(self) -> dict[str, tuple[float, float]]:
        return {"abs": (0.0, -3.0), "vo": (0.0, -3.0), "rel": (0.0, 0.0)}
