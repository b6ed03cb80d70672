"""Built-in metrics, registered through the public ``register_metrics`` hook."""

from __future__ import annotations

from typing import Any

from vibench import hookimpl

_M = "vibench.evaluation.metrics"


@hookimpl
def register_metrics(register: Any) -> None:
    register(
        "ate",
        f"{_M}:ATE",
        unit="m",
        summary="absolute trajectory error: translation after alignment (default se3)",
    )
    register(
        "are", f"{_M}:ARE", unit="deg", summary="absolute rotation error: angle after alignment (default se3)"
    )
    register(
        "med",
        f"{_M}:MedianAbsolute",
        unit="m, deg",
        summary="paper's e_med,p / e_med,q: median position and orientation error, no alignment",
    )
    register(
        "rel",
        f"{_M}:MedianRelative",
        unit="m, deg",
        summary="paper's Δe_med,p / Δe_med,q: median error of consecutive relative poses",
    )
    register(
        "rpe",
        f"{_M}:RPE",
        unit="m",
        summary="relative pose error, translation (evo_rpe; settings delta, delta_unit, all_pairs)",
    )
    register(
        "rre", f"{_M}:RRE", unit="deg", summary="relative pose error, rotation angle (evo_rpe -r angle_deg)"
    )
    register(
        "atle",
        f"{_M}:ATLE",
        unit="m",
        summary="trajectory RMSE from a common start pose (origin alignment), IMUNet's ATLE",
    )
    register(
        "kitti",
        f"{_M}:KITTI",
        unit="%, deg/100m",
        summary="KITTI odometry protocol: t_rel (%) and r_rel (deg/100 m) over 100-800 m",
    )
