"""Built-in methods, registered through the public ``register_methods`` hook."""

from __future__ import annotations

from typing import Any

from vibench import hookimpl

_B = "vibench.methods.baselines"
_R = "vibench.methods.references"


@hookimpl
def register_methods(register: Any) -> None:
    register("posenet", f"{_B}:PoseNet", tasks=("apr",), inputs=("camera",),
             summary="APR_V baseline: GoogLeNet + FC 2048, absolute pose from one image")
    register("imunet", f"{_B}:IMUNet", tasks=("rpr",), inputs=("imu",),
             summary="RPR_I baseline: Conv1d branches + 2 BiLSTM, relative pose from an IMU window")
    register("flownet", f"{_B}:FlowNet", tasks=("rpr",), inputs=("camera",),
             summary="RPR_V baseline: FlowNetS-BN encoder + FC 2048, relative pose from an image pair")
    register("mean-pose", f"{_R}:MeanPose", tasks=("apr",), inputs=("camera",),
             summary="trivial reference: the training split's mean pose for every frame")
    register("zero-motion", f"{_R}:ZeroMotion", tasks=("rpr",), inputs=("imu",),
             summary="trivial reference: no motion between frames")
    register("constant-velocity", f"{_R}:ConstantVelocity", tasks=("rpr",), inputs=("imu",),
             summary="trivial reference: the training split's mean relative pose per frame")
