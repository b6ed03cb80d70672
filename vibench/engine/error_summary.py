"""Validation errors: per-sample position and orientation errors of a batch, their medians over
an epoch, and the one the engine selects epochs on."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from vibench.nn.losses import quaternion_angle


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
    """Medians of the per-sample errors of all batches, named as the run's metrics
    (``val_p_median`` m, ``val_q_median_deg``, ``val_dp_median``, ``val_dq_median_deg``)."""
    if not parts:
        return {}
    merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    out = {}
    for key, values in merged.items():
        name = {
            "p_err": "p_median",
            "p_ang": "q_median_deg",
            "dp_err": "dp_median",
            "dp_ang": "dq_median_deg",
        }[key]
        out[f"{prefix}_{name}"] = float(np.median(values))
    return out


def main_error_key(kind: str) -> str:
    """The validation error epochs are selected on, per output kind (absolute or relative)."""
    return "val_p_median" if kind == "absolute" else "val_dp_median"
