"""AuxiLearn (Navon et al.; reference/methods.md §6) for APR_V with RPR_I as the auxiliary task.

Main network: soft fusion + BiLSTM (``ssf-bilstm``) with an absolute head (the main task, APR_V) and
a relative head (the auxiliary task, RPR_I: the relative pose of each interval of the tuple).

Per training sample the three losses ``[L_apr, L_rpr_p, L_rpr_q]`` (the main task's Kendall-Cipolla
weighted absolute loss, the relative head's Δp L1 and Δq QME) go through an auxiliary network that
returns the training loss; the main-task loss is always added unweighted:

- ``auxnet=nonlinear`` (default): monotone, softplus, one hidden layer of 3, weight normalisation
  (AuxiLearn's ``MonoNonlinearHyperNet``; 19 parameters, the paper's count);
- ``auxnet=conv``: a small 1-D convolutional network over the loss vector (198 parameters, the
  paper's count, which its text does not pin to one architecture).

Bi-level optimisation: each step updates the main network on ``auxnet(losses)``. Every
``hypergrad_every`` steps the auxiliary network is updated with the implicit-differentiation
hypergradient: ``v = dL_A/dW``, the inverse Hessian of the training loss applied to ``v`` by a
truncated Neumann series (``neumann`` terms, step ``hpo_lr``), then
``g_phi = -(d^2 L_T / dphi dW) p``, clipped to norm 25, an SGD step (``meta_lr``, momentum 0.9,
weight decay 1e-4) and clamping to non-negative weights. ``L_A`` is the main-task loss on the
auxiliary set: the samples whose middle frame index is a multiple of ``aux_every`` (5 % by
default), which are never used for the main network's updates -- disjoint from the training
batches, deterministic, and independent of the batch order (so resumed runs stay exact).
"""

from __future__ import annotations

from typing import Any, cast

import torch

from vibench.api import Batch, ModelContext, OptimizerLike, adam
from vibench.errors import UnknownNameError
from vibench.methods.fusion import FusionModel, SSFBiLSTM
from vibench.methods.fusion_net import VIFusionNet
from vibench.nn.fusion import ConvAuxNet, MonoNonlinearAuxNet

AUXNETS = {"nonlinear": MonoNonlinearAuxNet, "conv": ConvAuxNet}


class OptimizerPair:
    """The primary (Adam) and meta (SGD) optimisers as one object for the engine: ``state_dict``
    and ``load_state_dict`` cover both; ``param_groups`` lists the primary's first."""

    def __init__(self, primary: torch.optim.Optimizer, meta: torch.optim.Optimizer) -> None:
        self.primary, self.meta = primary, meta

    @property
    def param_groups(self) -> list[dict[str, Any]]:
        return self.primary.param_groups + self.meta.param_groups

    def zero_grad(self, set_to_none: bool = True) -> None:
        self.primary.zero_grad(set_to_none=set_to_none)

    def step(self) -> None:
        self.primary.step()

    def state_dict(self) -> dict[str, Any]:
        return {"primary": self.primary.state_dict(), "meta": self.meta.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.primary.load_state_dict(state["primary"])
        self.meta.load_state_dict(state["meta"])


def _auxnet(model: FusionModel[VIFusionNet]) -> MonoNonlinearAuxNet | ConvAuxNet:
    """The auxiliary network :meth:`AuxiLearn.build` adds to the model (``model.auxnet``)."""
    return cast("MonoNonlinearAuxNet | ConvAuxNet", model.auxnet)


def _aux_step(model: FusionModel[VIFusionNet]) -> torch.Tensor:
    """The training-step counter :meth:`AuxiLearn.build` adds to the model (a buffer)."""
    return cast(torch.Tensor, model.aux_step)


def _subset(batch: Batch, mask: torch.Tensor) -> dict[str, Any]:
    return {
        k: v[mask] if isinstance(v, torch.Tensor) and len(v) == len(mask) else v for k, v in batch.items()
    }


class AuxiLearn(SSFBiLSTM):
    """APR_V main task with the RPR_I auxiliary task, learned auxiliary loss (bi-level)."""

    #: the auxiliary network combines the losses, so the fixed weights ``gamma``/``beta`` are not options
    options = {
        **{k: v for k, v in SSFBiLSTM.options.items() if k not in ("gamma", "beta")},
        "auxnet": "nonlinear",
        "hypergrad_every": 10,
        "aux_every": 20,
        "meta_lr": 1e-3,
        "hpo_lr": 1e-4,
        "neumann": 3,
    }
    presets = {**SSFBiLSTM.presets, "paper": {"hypergrad_every": 50}}
    search_space = {
        **{k: v for k, v in SSFBiLSTM.search_space.items() if k not in ("gamma", "beta")},
        "meta_lr": ("float", 1e-5, 1e-2, True),
        "hpo_lr": ("float", 1e-6, 1e-3, True),
    }

    def __init__(self, task: str, options: dict[str, Any]) -> None:
        super().__init__(task, options)
        if self.opts["auxnet"] not in AUXNETS:
            raise UnknownNameError("option auxnet", self.opts["auxnet"], AUXNETS)
        if int(self.opts["aux_every"]) < 2 or int(self.opts["hypergrad_every"]) < 1:
            from vibench.errors import VibenchError

            raise VibenchError("option `aux_every` must be >= 2 and option `hypergrad_every` >= 1")

    def build(self, context: ModelContext) -> FusionModel[VIFusionNet]:
        model = super().build(context)
        model.auxnet = AUXNETS[self.opts["auxnet"]](3)
        model.register_buffer("aux_step", torch.zeros((), dtype=torch.int64))
        return model

    def configure_optimizer(self, model: FusionModel[VIFusionNet], lr: float) -> OptimizerPair:
        primary = adam(self.param_groups(model, lr), lr)  # excludes the auxiliary net
        meta = torch.optim.SGD(
            _auxnet(model).parameters(), lr=float(self.opts["meta_lr"]), momentum=0.9, weight_decay=1e-4
        )
        return OptimizerPair(primary, meta)

    # -- losses
    def sample_losses(self, model: FusionModel[VIFusionNet], batch: Batch) -> torch.Tensor:
        """(B, 3): the main task's weighted absolute loss, the auxiliary Δp and Δq losses."""
        out = self.forward(model, batch)
        main = model.criteria["abs"](*self.absolute_terms(model, out, batch))
        rp, rq, valid = self.relative_terms(model, out, batch)
        m = valid.to(rp.dtype)
        count = m.sum(1).clamp_min(1.0)
        return torch.stack([main, (rp * m).sum(1) / count, (rq * m).sum(1) / count], dim=1)

    def aux_mask(self, batch: Batch) -> torch.Tensor:
        middle = batch["index"][:, batch["index"].shape[1] // 2]
        return middle % int(self.opts["aux_every"]) == 0

    def loss(self, model: FusionModel[VIFusionNet], batch: Batch) -> tuple[torch.Tensor, dict[str, float]]:
        losses = self.sample_losses(model, batch)
        total = _auxnet(model)(losses)
        mean = losses.detach().mean(0)
        return total, {"loss_apr": float(mean[0]), "loss_dp": float(mean[1]), "loss_dq": float(mean[2])}

    # -- bi-level step
    def training_step(
        self, model: FusionModel[VIFusionNet], batch: Batch, optimizer: OptimizerLike
    ) -> dict[str, float]:
        pair = cast(OptimizerPair, optimizer)  # configure_optimizer's
        aux = self.aux_mask(batch)
        train_part = _subset(batch, ~aux) if (~aux).any() else batch
        pair.primary.zero_grad(set_to_none=True)
        loss, logs = self.loss(model, train_part)
        self.optimise(model, loss, pair.primary)
        aux_step = _aux_step(model)
        aux_step.add_(1)  # in place: the model's buffer
        if int(aux_step) % int(self.opts["hypergrad_every"]) == 0 and aux.any():
            logs["hypergrad_norm"] = self.hypergrad_step(model, train_part, _subset(batch, aux), pair.meta)
        return {"loss": float(loss.detach()), **logs}

    def hypergrad_step(
        self,
        model: FusionModel[VIFusionNet],
        train_batch: Batch,
        aux_batch: Batch,
        meta: torch.optim.Optimizer,
    ) -> float:
        weights = [p for n, p in model.named_parameters() if not n.startswith("auxnet.") and p.requires_grad]
        auxnet = _auxnet(model)
        phi = list(auxnet.parameters())
        loss_aux = self.sample_losses(model, aux_batch)[:, 0].mean()
        loss_train = auxnet(self.sample_losses(model, train_batch))
        v1 = torch.autograd.grad(loss_aux, weights, allow_unused=True)
        d_train = torch.autograd.grad(loss_train, weights, create_graph=True, allow_unused=True)
        used = [
            k
            for k, (a, b) in enumerate(zip(v1, d_train, strict=False))
            if a is not None and b is not None and b.requires_grad
        ]
        w_used = [weights[k] for k in used]
        dt = [d_train[k] for k in used]
        v = [v1[k].detach() for k in used]
        p = [x.clone() for x in v]
        lr = float(self.opts["hpo_lr"])
        for _ in range(int(self.opts["neumann"])):
            hv = torch.autograd.grad(dt, w_used, grad_outputs=v, retain_graph=True, allow_unused=True)
            v = [x - lr * (h if h is not None else 0.0) for x, h in zip(v, hv, strict=False)]
            p = [a + b for a, b in zip(p, v, strict=False)]
        g = torch.autograd.grad(dt, phi, grad_outputs=p, allow_unused=True)
        meta.zero_grad(set_to_none=True)
        for param, grad in zip(phi, g, strict=False):
            param.grad = -grad if grad is not None else torch.zeros_like(param)
        norm = float(torch.nn.utils.clip_grad_norm_(phi, 25.0))
        meta.step()
        auxnet.clamp()
        for param in weights:  # the hypergradient's backward passes leave no trace on W
            param.grad = None
        return norm
