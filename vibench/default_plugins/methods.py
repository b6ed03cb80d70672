"""Built-in methods, registered through the public ``register_methods`` hook."""

from __future__ import annotations

from typing import Any

from vibench import hookimpl

_B = "vibench.methods.baselines"


@hookimpl
def register_methods(register: Any) -> None:
    register("posenet", f"{_B}:PoseNet", tasks=("apr",), inputs=("camera",),
             summary="APR_V baseline: GoogLeNet + FC 2048, absolute pose from one image")
    register("imunet", f"{_B}:IMUNet", tasks=("rpr",), inputs=("imu",),
             summary="RPR_I baseline: Conv1d branches + 2 BiLSTM, relative pose from an IMU window")
    register("flownet", f"{_B}:FlowNet", tasks=("rpr",), inputs=("camera",),
             summary="RPR_V baseline: FlowNetS-BN encoder + FC 2048, relative pose from an image pair")
