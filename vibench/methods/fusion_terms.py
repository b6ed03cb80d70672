"""Per-sample terms of the fusion losses: masked means, the mask of non-degenerate intervals,
MapNet's relative-from-absolute simple differences and the graph outputs PGO needs."""

from __future__ import annotations

from typing import Any

import torch

from vibench.nn.losses import (
    position_errors,
)
from vibench.nn.quaternions import normalize_quat, same_hemisphere, sign_continuous


def masked_mean(x: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    if mask is None:
        return x.mean()
    m = mask.to(x.dtype)
    return (x * m).sum() / m.sum().clamp_min(1.0)


def interval_mask(t_ns: torch.Tensor) -> torch.Tensor:
    """(B, S) frame stamps -> (B, S-1): True where the interval has length (tuples repeat their
    end frames; such intervals carry no label information)."""
    return t_ns[:, 1:] != t_ns[:, :-1]


def simple_difference_terms(
    p: torch.Tensor, q: torch.Tensor, target_p: torch.Tensor, target_q: torch.Tensor, t_ns: torch.Tensor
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


def pgo_outputs(dp: torch.Tensor, dq: torch.Tensor, batch: dict[str, Any], m: int) -> dict[str, torch.Tensor]:
    """The relative prediction of the interval ``(m-1, m)`` ending at the tuple's middle frame
    ``m``: written as ``<sequence>.relative.txt`` (with both ends' stamps ``rel_t_ns``) and read by
    :class:`PGOInference` (with both ends' frame indices ``rel_index``)."""
    return {
        "rel_dp": dp,
        "rel_dq": normalize_quat(dq),
        "rel_t_ns": batch["t_ns"][:, m - 1 : m + 1],
        "rel_index": batch["index"][:, m - 1 : m + 1],
        "node": batch["index"][:, m],
    }
