"""Fusion building blocks of the paper's multimodal methods (reference/methods.md §4-§6).

- :class:`SoftMask` -- selective sensor fusion's soft mask: one ``Linear(D, D)`` and a sigmoid over
  the concatenated features ``[a_V; a_I]``, multiplied in (``D (D + 1)`` parameters: 65,792 for
  the APR features D = 256, 16,512 for the RPR features D = 128, as the paper's appendix).
- :class:`HardMask` -- SSF's hard variant: ``Linear(D, 2D)`` logits per channel (keep / drop),
  a straight-through Gumbel-softmax while training (temperature decaying from 1 to 0.5 over the
  training steps, as Chen et al.), the arg-max at evaluation.
- :class:`MMTM` -- multimodal transfer module (Joze et al.): squeeze both maps by the mean over
  every non-channel dimension, a joint ``Linear(C_A + C_B, 2 (C_A + C_B) / ratio)`` with ReLU, one
  excitation ``Linear`` per stream and the gate ``2 sigmoid(E)`` (identity at zero), multiplied
  channel-wise. ``2 d (2 d / ratio) + 2 d / ratio + d`` parameters, ``d = C_A + C_B``. Initialised
  as its authors' code does (PyTorch's default ``Linear`` init), or zero excitation on request.
- :func:`parse_modules` -- ``"F-F"``-style MMTM combinations (one character per insertion point).
- :class:`MonoNonlinearAuxNet`, :class:`ConvAuxNet` -- AuxiLearn's auxiliary networks, which map
  the per-sample losses of the tasks to one training loss.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from vibench.errors import VibenchError


class SoftMask(nn.Module):
    """``x * sigmoid(W x + b)`` over the concatenated features; returns the fused features and the
    mask (the gate recorded by ``--record-gates``)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.fc = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mask = torch.sigmoid(self.fc(x))
        return x * mask, mask


class HardMask(nn.Module):
    """Binary keep/drop mask per channel by straight-through Gumbel-softmax (SSF's hard fusion).

    Temperature ``tau = max(tau_min, exp(-decay * step))`` with ``step`` the number of training
    forward passes so far (a buffer, so resumed runs continue the schedule); evaluation uses the
    arg-max of the logits without noise.
    """

    step: torch.Tensor  # a buffer (register_buffer in __init__), declared for the type checker

    def __init__(self, dim: int, tau_min: float = 0.5, decay: float = 6e-4) -> None:
        super().__init__()
        self.fc = nn.Linear(dim, 2 * dim)
        self.tau_min, self.decay = tau_min, decay
        self.register_buffer("step", torch.zeros((), dtype=torch.int64))

    def temperature(self) -> float:
        return max(self.tau_min, math.exp(-self.decay * int(self.step)))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        logits = self.fc(x).unflatten(-1, (x.shape[-1], 2))
        if self.training:
            self.step += 1
            u = torch.rand_like(logits)
            g = -torch.log(-torch.log(u + 1e-20) + 1e-20)
            soft = torch.softmax((logits + g) / self.temperature(), dim=-1)
            hard = nn.functional.one_hot(soft.argmax(-1), 2).to(soft.dtype)
            mask = (hard - soft.detach() + soft)[..., 1]
        else:
            mask = (logits[..., 1] > logits[..., 0]).to(x.dtype)
        return x * mask, mask


class MMTM(nn.Module):
    """Multimodal transfer module between a map ``a`` (B, C_A, ...) and a map ``b`` (B, C_B, ...).

    ``init`` says how the excitation layers start:

    - ``"authors"`` (the default): as the MMTM authors' code does -- haamoon/mmtm @ 1c81cfe,
      ``mmtm.py``, whose ``init_weights`` only prints the layers, so ``fc_squeeze``,
      ``fc_visual`` and ``fc_skeleton`` keep PyTorch's default ``nn.Linear`` initialisation
      (weights and biases uniform in ``±1/sqrt(fan_in)``; Joze et al., CVPR 2020, name no other).
      The gates start spread around 1 (sigmoid around 0.5), different per channel and sample.
    - ``"identity"``: the two excitation layers zero, so every gate starts at exactly
      ``2 sigmoid(0) = 1`` (sigmoid 0.5) and a module inserted between trained streams leaves
      their features unchanged; the squeeze layer keeps the default init, so the gates still get
      gradients and move after the first step. vibench's own variant, not the authors'.
    """

    INITS = ("authors", "identity")

    def __init__(self, channels_a: int, channels_b: int, ratio: int = 4, init: str = "authors") -> None:
        super().__init__()
        if init not in self.INITS:
            raise VibenchError(f"option `mmtm_init={init}`: expected one of {', '.join(self.INITS)}")
        dim = channels_a + channels_b
        hidden = int(2 * dim / ratio)
        self.fc_squeeze = nn.Linear(dim, hidden)
        self.fc_a = nn.Linear(hidden, channels_a)
        self.fc_b = nn.Linear(hidden, channels_b)
        if init == "identity":
            for fc in (self.fc_a, self.fc_b):
                nn.init.zeros_(fc.weight)
                nn.init.zeros_(fc.bias)

    @staticmethod
    def squeeze(x: torch.Tensor) -> torch.Tensor:
        return x.flatten(2).mean(-1) if x.dim() > 2 else x

    @staticmethod
    def _excite(x: torch.Tensor, gate: torch.Tensor) -> torch.Tensor:
        return x * gate.view(*gate.shape, *([1] * (x.dim() - 2)))

    def forward(
        self, a: torch.Tensor, b: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Re-weighted ``a`` and ``b`` and their gates (B, C_A), (B, C_B) in (0, 2)."""
        z = torch.relu(self.fc_squeeze(torch.cat([self.squeeze(a), self.squeeze(b)], dim=1)))
        gate_a = 2.0 * torch.sigmoid(self.fc_a(z))
        gate_b = 2.0 * torch.sigmoid(self.fc_b(z))
        return self._excite(a, gate_a), self._excite(b, gate_b), gate_a, gate_b


def mmtm_parameters(channels_a: int, channels_b: int, ratio: int = 4) -> int:
    """Closed form of :class:`MMTM`'s parameter count."""
    d = channels_a + channels_b
    h = int(2 * d / ratio)
    return 2 * d * h + h + d


def parse_modules(text: str, points: int = 3) -> tuple[bool, ...]:
    """``"FFF"``, ``"F-F"``, ``"--F"`` ... -> which insertion points get an MMTM (``F``) or not
    (``-``); separators ``,`` and spaces are ignored. At least one ``F``: seven combinations."""
    chars = [c for c in str(text).strip().upper() if c not in ", "]
    if len(chars) != points or any(c not in "F-" for c in chars) or "F" not in chars:
        raise VibenchError(
            f"option `modules={text}`: expected {points} characters of F (MMTM) or - (none) with at "
            f"least one F, one per insertion point, e.g. FFF, F-F, --F"
        )
    return tuple(c == "F" for c in chars)


# ----------------------------------------------------------------------------- AuxiLearn


class _WeightNormLinear(nn.Module):
    """``y = g * v x / ||v||_row (+ b)``: a linear layer with weight normalisation (AuxiLearn's
    default), parameters ``g`` (out), ``v`` (out, in) and optionally ``b`` (out)."""

    def __init__(self, n_in: int, n_out: int, bias: bool) -> None:
        super().__init__()
        self.v = nn.Parameter(torch.rand(n_out, n_in))  # U(0, 1) as AuxiLearn's init
        self.g = nn.Parameter(self.v.detach().norm(dim=1))
        self.b = nn.Parameter(torch.zeros(n_out)) if bias else None

    def weight(self) -> torch.Tensor:
        return self.g[:, None] * self.v / self.v.norm(dim=1, keepdim=True).clamp_min(1e-12)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = x @ self.weight().T
        return y + self.b if self.b is not None else y


class MonoNonlinearAuxNet(nn.Module):
    """AuxiLearn's ``MonoNonlinearHyperNet``: losses (B, n) -> Linear(n, hidden) + Softplus ->
    Linear(hidden, 1, no bias), weight-normalised, non-negative weights (monotone in each loss);
    the main task's loss is added unweighted. 19 parameters for n = 3, hidden = 3 (the paper's)."""

    def __init__(self, n_losses: int = 3, hidden: int = 3, main: int = 0) -> None:
        super().__init__()
        self.l1 = _WeightNormLinear(n_losses, hidden, bias=True)
        self.l2 = _WeightNormLinear(hidden, 1, bias=False)
        self.main = main

    def forward(self, losses: torch.Tensor) -> torch.Tensor:
        h = nn.functional.softplus(self.l1(losses))
        return self.l2(h).mean() + losses[:, self.main].mean()

    def clamp(self) -> None:
        """Keep the network monotone: negative weights are set to zero (after each meta step)."""
        with torch.no_grad():
            for layer in (self.l1, self.l2):
                layer.v.clamp_(min=0)
                layer.g.clamp_(min=0)


class ConvAuxNet(nn.Module):
    """A 1-D convolutional auxiliary network over the loss vector (B, n) seen as a 1-channel
    sequence: Conv1d(1, 6, 2) + Softplus -> Conv1d(6, 9, 3, padding 1) + Softplus ->
    Conv1d(9, 1, 1, no bias), averaged, plus the main loss. 198 parameters -- the paper's count
    for its convolutional network, which its text does not determine; this is one small stack that
    has it, not the authors' (unpublished) layers."""

    def __init__(self, n_losses: int = 3, main: int = 0) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv1d(1, 6, 2),
            nn.Softplus(),
            nn.Conv1d(6, 9, 3, padding=1),
            nn.Softplus(),
            nn.Conv1d(9, 1, 1, bias=False),
        )
        with torch.no_grad():
            for m in self.net:
                if isinstance(m, nn.Conv1d):
                    m.weight.uniform_(0.0, 0.1)
        self.main = main
        self.n_losses = n_losses

    def forward(self, losses: torch.Tensor) -> torch.Tensor:
        return self.net(losses[:, None, :]).mean() + losses[:, self.main].mean()

    def clamp(self) -> None:
        with torch.no_grad():
            for m in self.net:
                if isinstance(m, nn.Conv1d):
                    m.weight.clamp_(min=0)
