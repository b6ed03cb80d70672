"""The association and alignment behind each score, in words (``vibench eval -v``), as evo's
verbose output gives them: the pairs found, the largest time difference, and the alignment's
scale, rotation and translation."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def _rotation_text(rotation: np.ndarray) -> str:
    from vibench import geometry

    q = geometry.from_matrix(rotation)  # xyzw
    angle = float(np.degrees(2.0 * np.arctan2(np.linalg.norm(q[:3]), abs(q[3]))))
    if angle < 1e-9:
        return "rotation 0 deg"
    axis = q[:3] / np.linalg.norm(q[:3]) * np.sign(q[3] or 1.0)
    return f"rotation {angle:.4g} deg about ({axis[0]:.3f}, {axis[1]:.3f}, {axis[2]:.3f})"


def detail_lines(results: Sequence[Any]) -> list[str]:
    """One line per estimate and alignment used: ``est vs ref: N pairs (nearest within 0.01 s,
    max time difference ...); sim3 alignment: scale ..., rotation ..., translation ...``."""
    lines: list[str] = []
    seen: set[tuple[str, str]] = set()
    for res in results:
        rec, assoc, al = res.record, res.association, res.alignment
        key = (rec["estimate"], al.mode)
        if key in seen:
            continue
        seen.add(key)
        if assoc.sync == "index":
            how = "by index"
        else:
            diff = np.abs(assoc.ref.t - (assoc.est.t + assoc.t_offset)) if assoc.pairs else np.zeros(0)
            worst = f", max time difference {float(diff.max()):.3g} s" if diff.size else ""
            how = f"{assoc.sync} within {assoc.max_diff:g} s{worst}"
        text = f"{Path(rec['estimate']).name} vs {Path(rec['reference']).name}: {assoc.pairs} pairs ({how})"
        if al.mode == "none":
            text += "; not aligned"
        else:
            frames = f" from the first {al.frames} pairs" if al.frames else ""
            t = al.translation
            text += (
                f"; {al.mode} alignment{frames}: scale {al.scale:.5f}, {_rotation_text(al.rotation)}, "
                f"translation ({t[0]:.4g}, {t[1]:.4g}, {t[2]:.4g}) m"
            )
        if rec.get("note"):
            text += f" ({rec['note']})"
        lines.append(text)
    return lines
