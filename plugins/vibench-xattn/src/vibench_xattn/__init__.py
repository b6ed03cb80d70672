"""vibench-xattn: cross-modal attention fusion as a vibench method plugin.

This module only registers the method; it is what vibench imports to list plugins, so it must
stay cheap: torch is imported by the target module ``vibench_xattn.method`` when ``xattn`` is used.
"""

from __future__ import annotations

from typing import Any

from vibench import hookimpl

__version__ = "0.1.0"


@hookimpl
def register_methods(register: Any) -> None:
    register(
        "xattn",
        "vibench_xattn.method:CrossAttention",
        tasks=("apr", "rpr"),
        inputs=("camera", "imu"),
        summary="VI fusion: bidirectional cross-attention between visual cells and IMU "
        "conv features (apr: GoogLeNet, rpr: FlowNetS)",
    )
