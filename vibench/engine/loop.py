"""Batches on devices, validation errors: the helpers training and prediction share."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from vibench.nn.losses import quaternion_angle


def to_device(batch: dict[str, Any], device: torch.device) -> dict[str, Any]:
    return {k: v.to(device, non_blocking=True) if isinstance(v, torch.Tensor) else v
            for k, v in batch.items()}


def image_channels(dataset: Any) -> int:
    """Channels of a dataset's images (0 for inertial-only samples)."""
    item = dataset[0]
    for key in ("image", "images"):
        if key in item:
            return int(item[key].shape[-3])
    return 0


def errors_of(outputs: dict[str, torch.Tensor], batch: dict[str, Any]) -> dict[str, np.ndarray]:
    """Per-sample position (m) and orientation (deg) errors of absolute or relative outputs."""
    out: dict[str, np.ndarray] = {}
    keep = None
    t = outputs.get("t_ns")
    if isinstance(t, torch.Tensor) and t.dim() == 2 and t.shape[1] == 2:
        keep = (t[:, 0] != t[:, 1]).cpu().numpy()  # zero-length intervals are not predictions
    for key_p, key_q, label in (("p", "q", "p"), ("dp", "dq", "dp")):
        if key_p in outputs and key_p in batch:
            target_p, target_q = batch[key_p], batch[key_q]
            if target_p.dim() == 3:  # tuples: compare the middle frame
                mid = target_p.shape[1] // 2
                target_p, target_q = target_p[:, mid], target_q[:, mid]
            pe = (outputs[key_p].float() - target_p.float()).norm(dim=-1)
            qe = torch.rad2deg(quaternion_angle(outputs[key_q].float(), target_q.float()))
            out[f"{label}_err"] = pe.detach().cpu().numpy()
            out[f"{label}_ang"] = qe.detach().cpu().numpy()
            if keep is not None and label == "dp":
                out["dp_err"], out["dp_ang"] = out["dp_err"][keep], out["dp_ang"][keep]
    return out


def summarize(parts: list[dict[str, np.ndarray]], prefix: str = "val") -> dict[str, float]:
    if not parts:
        return {}
    merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    out = {}
    for key, values in merged.items():
        name = {"p_err": "p_median", "p_ang": "q_median_deg", "dp_err": "dp_median",
                "dp_ang": "dq_median_deg"}[key]
        out[f"{prefix}_{name}"] = float(np.median(values))
    return out


def main_error_key(kind: str) -> str:
    return "val_p_median" if kind == "absolute" else "val_dp_median"
