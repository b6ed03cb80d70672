"""The module a method's ``build`` returns: its network and the learnable weights of its loss,
so that the optimiser trains both and the checkpoint saves both. Plugins use it as the built-in
methods do."""

from __future__ import annotations

from typing import Any

from torch import nn


class WithLoss(nn.Module):
    """A network plus the learnable weights of its loss (so both are optimised and saved)."""

    def __init__(self, net: nn.Module, criterion: nn.Module) -> None:
        super().__init__()
        self.net = net
        self.criterion = criterion

    def forward(self, *args: Any) -> Any:
        return self.net(*args)
