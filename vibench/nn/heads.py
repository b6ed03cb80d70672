"""Regression heads: poses from 1-D features."""

from __future__ import annotations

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


class VarianceHead(nn.Module):
    """A per-axis log-variance that trains at any unit scale: ``log s² + Linear(f)``.

    ``s²`` (buffer ``err_var``) is the running mean of the squared errors of the mean prediction,
    per axis, fed by :meth:`observe` during training (the first call sets it, later calls move it
    by ``momentum``); the linear layer starts at zero, so the head starts calibrated on average and
    learns only which samples are harder or easier than that. With a plain ``Linear`` the
    log-variance would start at 0 (a variance of 1 in the loss's units) and, with errors of
    millimetres, need tens of thousands of Adam steps to reach them -- untrainable in a
    fine-tune.

    ``calib`` (buffer, per axis, 1 until set) is a post-hoc scale of the predicted variance that
    its owner fits on held-out data (:meth:`fit_scale`); it is saved with the weights and does not
    enter the training loss.
    """

    def __init__(self, in_dim: int, dims: int = 3, momentum: float = 0.05) -> None:
        super().__init__()
        self.fc = nn.Linear(in_dim, dims)
        nn.init.zeros_(self.fc.weight)
        nn.init.zeros_(self.fc.bias)
        self.momentum = momentum
        self.register_buffer("err_var", torch.ones(dims))
        self.register_buffer("observed", torch.zeros((), dtype=torch.bool))
        self.register_buffer("calib", torch.ones(dims))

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

    @torch.no_grad()
    def fit_scale(self, sq_err: torch.Tensor, var: torch.Tensor) -> torch.Tensor:
        """Rescale ``calib`` so that variances ``var`` (N, dims), predicted with the current
        ``calib``, fit the squared errors ``sq_err`` (N, dims): per axis, the scale minimising the
        Gaussian negative log-likelihood is ``mean(sq_err / var)``. Returns the factor applied."""
        ratio = (sq_err.double() / var.double().clamp_min(1e-30)).mean(0)
        ok = torch.isfinite(ratio) & (ratio > 0)
        factor = torch.where(ok, ratio, torch.ones_like(ratio)).to(self.calib.dtype)
        self.calib.mul_(factor)
        return factor


def fit_log_variance(head: VarianceHead, features: torch.Tensor, sq_err: torch.Tensor,
                     l2: float, max_iter: int = 200) -> dict[str, float]:
    """Fit ``head``'s linear layer to convergence: the per-axis log-variance
    ``log s² + bounded(W f + b)`` (:meth:`VarianceHead.forward`) of least Gaussian negative log-likelihood of the squared errors
    ``sq_err`` (N, dims) given the features ``features`` (N, D), with an L2 penalty ``l2`` on the
    weights of the standardised features (L-BFGS; the loss is convex in ``W`` and ``b``).

    The gradient steps of a fine-tune leave the head far from this optimum (measured on ``bnn``
    apr: validation Spearman 0.14 after its steps, 0.48-0.57 fitted this way on the same
    features). Returns the fit's mean NLL per axis (nats, without the constant) and its steps.
    """
    with torch.inference_mode(False), torch.enable_grad():
        x = features.detach().clone().double()
        e = sq_err.detach().clone().double().clamp_min(0)
        keep = torch.isfinite(x).all(1) & torch.isfinite(e).all(1)
        x, e = x[keep], e[keep]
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
            loss = (0.5 * (e * torch.exp(-s) + s)).mean() + 0.5 * l2 * (w**2).sum()
            loss.backward()
            steps[0] += 1
            return loss

        opt.step(closure)
        with torch.no_grad():
            s = base + head.bounded(b + xs @ w)
            nll = float((0.5 * (e * torch.exp(-s) + s)).mean())
            weight = (w / sd[:, None]).T
            bias = b - (mu / sd) @ w
            head.fc.weight.copy_(weight.to(head.fc.weight))
            head.fc.bias.copy_(bias.to(head.fc.bias))
    return {"var_fit_nll": nll, "var_fit_steps": float(steps[0])}
