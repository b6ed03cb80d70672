"""MapNet and MapNet+PGO (Brahmbhatt et al.; reference/methods.md §1c-§1e).

- ``mapnet`` (apr): PoseNet applied time-distributed (shared weights) to MapNet tuples of
  ``steps`` frames ``gap`` apart (3 and 1 by default), trained with the absolute loss on every frame
  plus the relative loss between consecutive predicted poses -- the paper's and MapNet's simple
  differences ``(p_j - p_i, q_j - q_i)`` against those of the labels -- each with learned
  Kendall-Cipolla weights (init ``s = 0`` for positions, ``-3`` for rotations). Same parameters as
  PoseNet (7,713,447).
- ``mapnet-pgo`` (apr): MapNet plus a visual-odometry head, trained jointly, that predicts the
  relative pose between consecutive tuple frames from their two 2048-d localisation features
  (``Linear(4096, 256)`` + ReLU, then Δp and Δq). At inference its predictions are the relative
  factors of the pose graph (sliding window of 7 frames by default, :mod:`vibench.pgo`).
  Why this source: relative poses computed from the same absolute predictions agree with them
  exactly, so PGO would change nothing; relative poses from ground truth would leak the labels.
  The VO head is a second, independent estimate from the same images -- what MapNet's authors
  used an external VO for.
"""

from __future__ import annotations

from typing import Any, ClassVar

import torch
from torch import nn

from vibench.api import Batch, Method, ModelContext, SampleSpec
from vibench.methods._common import EncoderWidth, built_context, load_branch, load_state_dict_file
from vibench.methods.baselines import TUNE_DROPOUT, TUNE_LR, PoseNetNet
from vibench.methods.fusion import FUSION_QUICK, FusionModel
from vibench.methods.fusion_terms import interval_mask, masked_mean, pgo_outputs, simple_difference_terms
from vibench.methods.pgo_inference import PGOInference
from vibench.nn.heads import PoseHead, identity_bias_
from vibench.nn.inputs import as_rgb, denormalize_position, normalize_position
from vibench.nn.losses import (
    position_distance,
    quaternion_distance,
    quaternion_multiplicative_errors,
)
from vibench.nn.quaternions import normalize_quat, relative_pose


class MapNetNet(nn.Module):
    """Time-distributed PoseNet, optionally with the VO head of ``mapnet-pgo``."""

    def __init__(self, dropout: float = 0.5, vo_head: bool = False, width: float = 1.0) -> None:
        super().__init__()
        self.posenet = PoseNetNet(dropout, width)
        self.vo = identity_bias_(PoseHead(4096, 256, dropout)) if vo_head else None

    def forward(self, images: torch.Tensor) -> dict[str, torch.Tensor]:
        b = images.shape[0]
        h = self.posenet.head.hidden(self.posenet.trunk(as_rgb(images).flatten(0, 1)))
        p, q = self.posenet.head.outputs(h)
        out = {"p": p.unflatten(0, (b, -1)), "q": q.unflatten(0, (b, -1))}
        if self.vo is not None:
            h = h.unflatten(0, (b, -1))
            dp, dq = self.vo(torch.cat([h[:, :-1], h[:, 1:]], dim=-1))
            out["dp"], out["dq"] = dp, dq  # (B, S-1, ...): interval (i, i+1)
        return out


class MapNet(EncoderWidth, Method[FusionModel[MapNetNet]]):
    """Time-distributed PoseNet with MapNet's relative-pose loss between predicted poses."""

    vo_head: ClassVar[bool] = False
    options = {"steps": 3, "gap": 1, "dropout": 0.5, "init_visual": "", "width": 1.0}
    search_space = {**TUNE_LR, **TUNE_DROPOUT}
    presets = {"quick": FUSION_QUICK, "paper": {}}

    def sample_spec(self) -> SampleSpec:
        return SampleSpec("apr", {"steps": int(self.opts["steps"]), "gap": int(self.opts["gap"])})

    def build(self, context: ModelContext) -> FusionModel[MapNetNet]:
        self.context = context
        weights = {"abs": (0.0, -3.0), "vo": (0.0, -3.0)}
        if self.vo_head:
            weights["rel"] = (0.0, 0.0)
        net = MapNetNet(float(self.opts["dropout"]), self.vo_head, float(self.opts["width"]))
        model = FusionModel(net, weights)
        path = self.opts["init_visual"]
        if path:  # a trained PoseNet run: MapNet fine-tunes PoseNet
            load_branch(model.net.posenet, load_state_dict_file(path), path, ("net.", ""), "PoseNet")
        return model

    def initialised(self) -> bool:
        return bool(self.opts["init_visual"])

    def loss(self, model: FusionModel[MapNetNet], batch: Batch) -> tuple[torch.Tensor, dict[str, float]]:
        out = model(batch["images"])
        target = normalize_position(batch["p"], built_context(self).stats)
        lp = position_distance(out["p"], target)
        lq = quaternion_distance(out["q"], batch["q"])
        vp, vq = simple_difference_terms(out["p"], out["q"], target, batch["q"], batch["t_ns"])
        total = model.criteria["abs"](lp, lq) + model.criteria["vo"](vp, vq)
        logs = {
            "loss_p": float(lp.detach()),
            "loss_q": float(lq.detach()),
            "loss_vo_p": float(vp.detach()),
            "loss_vo_q": float(vq.detach()),
        }
        if self.vo_head:
            dp, dq = relative_pose(
                batch["p"][:, :-1], batch["q"][:, :-1], batch["p"][:, 1:], batch["q"][:, 1:]
            )
            valid = interval_mask(batch["t_ns"])
            rp = masked_mean((out["dp"] - dp).abs().mean(-1), valid)
            rq = masked_mean(quaternion_multiplicative_errors(out["dq"], dq), valid)
            total = total + model.criteria["rel"](rp, rq)
            logs.update(loss_dp=float(rp.detach()), loss_dq=float(rq.detach()))
        return total, logs

    def predict(self, model: FusionModel[MapNetNet], batch: Batch) -> dict[str, torch.Tensor]:
        out = model(batch["images"])
        m = batch["images"].shape[1] // 2
        res = {
            "p": denormalize_position(out["p"][:, m], built_context(self).stats),
            "q": normalize_quat(out["q"][:, m]),
            "t_ns": batch["t_ns"][:, m],
        }
        if self.vo_head and m > 0:  # the VO head's interval m-1 is (m-1, m)
            res.update(pgo_outputs(out["dp"][:, m - 1], out["dq"][:, m - 1], batch, m))
        return res


class MapNetPGO(PGOInference, MapNet):
    """MapNet with a jointly trained visual-odometry head and PGO at inference."""

    vo_head = True
    options = {**MapNet.options, **PGOInference.pgo_options}
    search_space = {**MapNet.search_space, **PGOInference.pgo_space}

    def __init__(self, task: str, options: dict[str, Any]) -> None:
        super().__init__(task, options)
        self.check_pgo()
