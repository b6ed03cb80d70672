"""Regression heads: poses from 1-D features."""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import nn


class PoseHead(nn.Module):
    """PoseNet's head: FC ``hidden`` (ReLU, dropout) then two parallel FCs, position (3) and
    quaternion (4, xyzw). ``hidden=None`` regresses directly from the features (IMUNet)."""

    def __init__(self, in_dim: int, hidden: int | None = 2048, dropout: float = 0.5) -> None:
        super().__init__()
        if hidden is None:
            self.fc = None
            width = in_dim
        else:
            self.fc = nn.Linear(in_dim, hidden)
            width = hidden
        self.dropout = nn.Dropout(dropout)
        self.fc_p = nn.Linear(width, 3)
        self.fc_q = nn.Linear(width, 4)

    def hidden(self, x: torch.Tensor) -> torch.Tensor:
        """The features the two output FCs read (PoseNet's 2048-d localisation feature)."""
        if self.fc is not None:
            x = self.dropout(torch.relu(self.fc(x)))
        return x

    def outputs(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.fc_p(h), self.fc_q(h)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.outputs(self.hidden(x))


def identity_bias_(head: PoseHead) -> PoseHead:
    """Start the quaternion output at the identity rotation (w = 1), a sane prior for Δq."""
    with torch.no_grad():
        head.fc_q.bias.zero_()
        head.fc_q.bias[3] = 1.0
    return head


def gaussian_nll(sq_err: torch.Tensor, var: torch.Tensor) -> float:
    """Mean negative log-likelihood per sample (nats) of errors under independent per-axis
    Gaussians: ``sum_axes 0.5 (e^2 / var + log(2 pi var))``."""
    var = var.double().clamp_min(1e-30)
    return float((0.5 * (sq_err.double() / var + torch.log(2 * math.pi * var))).sum(-1).mean())


class VarianceHead(nn.Module):
    """A per-axis log-variance that trains at any unit scale: ``log s² + Linear(f)``.

    ``s²`` (buffer ``err_var``) is the running mean of the squared errors of the mean prediction,
    per axis, fed by :meth:`observe` during training (the first call sets it, later calls move it
    by ``momentum``); the linear layer starts at zero, so the head starts calibrated on average and
    learns only which samples are harder or easier than that. With a plain ``Linear`` the
    log-variance would start at 0 (a variance of 1 in the loss's units) and, with errors of
    millimetres, need tens of thousands of Adam steps to reach them -- untrainable in a
    fine-tune.

    Post-hoc calibration, fitted by its owner on held-out data (:meth:`fit_calibration`), saved
    with the weights and outside the training loss: the calibrated variance of an uncalibrated
    ``v`` is ``calib * exp(centre + temper * (log v - centre))`` (:meth:`calibrated`) -- a scale
    per axis (``calib``, 1 until set) and one temperature (``temper``, 1 until set) that shrinks
    (< 1) or stretches (> 1) the spread of the log-variances around their held-out mean
    (``centre``, per axis). With ``temper = 1`` it is the plain scale ``calib * v``.
    """

    # buffers (register_buffer in __init__), declared for the type checker
    err_var: torch.Tensor
    observed: torch.Tensor
    calib: torch.Tensor
    temper: torch.Tensor
    centre: torch.Tensor

    def __init__(self, in_dim: int, dims: int = 3, momentum: float = 0.05) -> None:
        super().__init__()
        self.fc = nn.Linear(in_dim, dims)
        nn.init.zeros_(self.fc.weight)
        nn.init.zeros_(self.fc.bias)
        self.momentum = momentum
        self.register_buffer("err_var", torch.ones(dims))
        self.register_buffer("observed", torch.zeros((), dtype=torch.bool))
        self.register_buffer("calib", torch.ones(dims))
        self.register_buffer("temper", torch.ones(()))
        self.register_buffer("centre", torch.zeros(dims))

    def _load_from_state_dict(
        self, state_dict: dict[str, Any], prefix: str, *args: Any, **kwargs: Any
    ) -> None:
        # checkpoints written before the temperature existed: the plain scale (temper 1)
        state_dict.setdefault(prefix + "temper", torch.ones(()))
        state_dict.setdefault(prefix + "centre", torch.zeros_like(self.centre))
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    #: The learned term is bounded softly to +-LOG_RANGE (variances within e^-7 ~ 1/1100 and
    #: 1100 times the running error variance), so a head fitted on one set of features cannot
    #: overflow the loss's ``exp(-s)`` on another.
    LOG_RANGE = 7.0

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        return torch.log(self.err_var) + self.bounded(self.fc(f))

    @classmethod
    def bounded(cls, z: torch.Tensor) -> torch.Tensor:
        return cls.LOG_RANGE * torch.tanh(z / cls.LOG_RANGE)

    @torch.no_grad()
    def observe(self, sq_err: torch.Tensor) -> None:
        """Update the running error variance from squared errors ``(..., dims)``."""
        flat = sq_err.detach().reshape(-1, sq_err.shape[-1]).float()
        flat = flat[torch.isfinite(flat).all(-1)]
        if len(flat) == 0:
            return
        batch = flat.mean(0).clamp_min(1e-12)
        if not bool(self.observed):
            self.err_var.copy_(batch)
            self.observed.fill_(True)
        else:
            self.err_var.mul_(1.0 - self.momentum).add_(self.momentum * batch)

    #: the temperatures :meth:`fit_calibration` tries (0: one constant variance per axis)
    TEMPERS = tuple(round(0.02 * k, 2) for k in range(101))  # 0, 0.02, ..., 2

    def calibrated(self, var: torch.Tensor) -> torch.Tensor:
        """The calibrated variance of uncalibrated variances ``var`` (..., dims)."""
        log = torch.log(var.clamp_min(1e-30))
        centre = self.centre.to(log)
        return self.calib.to(var) * torch.exp(centre + self.temper.to(log) * (log - centre))

    @torch.no_grad()
    def fit_calibration(
        self, sq_err: torch.Tensor, var: torch.Tensor, temper: bool = True
    ) -> dict[str, float]:
        """Fit the calibration to held-out squared errors ``sq_err`` (N, dims) of the mean
        prediction and their *uncalibrated* variances ``var`` (N, dims): the temperature of least
        Gaussian negative log-likelihood among :attr:`TEMPERS` (``temper=False``: kept at 1), and
        for it the scale per axis of least NLL, ``mean(sq_err / v)``. Returns the temperature,
        the scales and the held-out NLL per sample (nats, all axes)."""
        e = sq_err.double()
        log = torch.log(var.double().clamp_min(1e-30))
        ok = torch.isfinite(e).all(1) & torch.isfinite(log).all(1)
        e, log = e[ok], log[ok]
        if len(e) == 0:
            return {}
        centre = log.mean(0)
        best: tuple[float, float, torch.Tensor] | None = None
        for t in self.TEMPERS if temper else (1.0,):
            v = torch.exp(centre + t * (log - centre))
            scale = (e / v).mean(0).clamp_min(1e-300)
            nll = gaussian_nll(e, v * scale)
            if best is None or nll < best[0] - 1e-12:
                best = (nll, t, scale)
        assert best is not None  # at least one temperature was tried
        nll, t, scale = best
        self.centre.copy_(centre.to(self.centre))
        self.temper.fill_(t)
        self.calib.copy_(scale.to(self.calib))
        return {"temper": t, "nll": nll, **{f"scale_{k}": float(x) for k, x in enumerate(scale)}}


def fit_log_variance(
    head: VarianceHead,
    features: torch.Tensor,
    sq_err: torch.Tensor,
    l2: float,
    max_iter: int = 200,
    weight: torch.Tensor | None = None,
) -> dict[str, float]:
    """Fit ``head``'s linear layer to convergence: the per-axis log-variance
    ``log s² + bounded(W f + b)`` (:meth:`VarianceHead.forward`) of least Gaussian negative
    log-likelihood of the squared errors
    ``sq_err`` (N, dims) given the features ``features`` (N, D), with an L2 penalty ``l2`` on the
    weights of the standardised features (L-BFGS; the loss is convex in ``W`` and ``b``).

    The gradient steps of a fine-tune leave the head far from this optimum (measured on ``bnn``
    apr: validation Spearman 0.14 after its steps, 0.48-0.57 fitted this way on the same
    features). ``weight`` (N,) weighs the samples in the NLL (default: equally); the
    standardisation uses every sample. Returns the fit's weighted mean NLL per axis (nats,
    without the constant) and its steps.
    """
    with torch.inference_mode(False), torch.enable_grad():
        x = features.detach().clone().double()
        e = sq_err.detach().clone().double().clamp_min(0)
        wt = (
            torch.ones(len(x), dtype=x.dtype, device=x.device)
            if weight is None
            else weight.detach().clone().to(x)
        )
        keep = torch.isfinite(x).all(1) & torch.isfinite(e).all(1) & (wt > 0)
        x, e, wt = x[keep], e[keep], wt[keep] / wt[keep].mean()
        if len(x) < 2:
            return {}
        mu, sd = x.mean(0), x.std(0).clamp_min(1e-6)
        xs = (x - mu) / sd
        base = torch.log(head.err_var.detach().double().clamp_min(1e-12)).to(x.device)
        w = torch.zeros(x.shape[1], e.shape[1], dtype=x.dtype, device=x.device, requires_grad=True)
        b = torch.zeros(e.shape[1], dtype=x.dtype, device=x.device, requires_grad=True)
        opt = torch.optim.LBFGS([w, b], max_iter=max_iter, line_search_fn="strong_wolfe")
        steps = [0]

        def closure() -> torch.Tensor:
            opt.zero_grad()
            s = base + head.bounded(b + xs @ w)
            loss = ((0.5 * (e * torch.exp(-s) + s)).mean(1) * wt).mean() + 0.5 * l2 * (w**2).sum()
            loss.backward()
            steps[0] += 1
            return loss

        opt.step(closure)
        with torch.no_grad():
            s = base + head.bounded(b + xs @ w)
            nll = float(((0.5 * (e * torch.exp(-s) + s)).mean(1) * wt).mean())
            weight = (w / sd[:, None]).T
            bias = b - (mu / sd) @ w
            head.fc.weight.copy_(weight.to(head.fc.weight))
            head.fc.bias.copy_(bias.to(head.fc.bias))
    return {"var_fit_nll": nll, "var_fit_steps": float(steps[0])}
