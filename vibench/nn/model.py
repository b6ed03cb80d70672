"""The module a method's ``build`` returns: its network and the learnable weights of its loss,
so that the optimiser trains both and the checkpoint saves both. Plugins use it as the built-in
methods do."""

from __future__ import annotations

from typing import Any, Generic, TypeVar

from torch import nn

#: the network of a :class:`WithLoss`
NetT = TypeVar("NetT", bound=nn.Module)
#: the loss module of a :class:`WithLoss`
CriterionT = TypeVar("CriterionT", bound=nn.Module)


class WithLoss(nn.Module, Generic[NetT, CriterionT]):
    """A network plus the learnable weights of its loss (so both are optimised and saved).

    Generic in both, so that ``WithLoss[PoseNetNet, HomoscedasticLoss]`` types ``model.net`` and
    ``model.criterion`` (``nn.Module.__getattr__`` alone types them ``Tensor | Module``)."""

    def __init__(self, net: NetT, criterion: CriterionT) -> None:
        super().__init__()
        self.net: NetT = net
        self.criterion: CriterionT = criterion

    def forward(self, *args: Any) -> Any:
        return self.net(*args)
