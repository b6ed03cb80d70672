"""Built-in methods, registered through the public ``register_methods`` hook."""

from __future__ import annotations

from typing import Any

from vibench import hookimpl

_B = "vibench.methods.baselines"
_R = "vibench.methods.references"
_F = "vibench.methods.fusion"
_M = "vibench.methods.mapnet"
_I = "vibench.methods.inertial"
_VI = ("camera", "imu")


@hookimpl
def register_methods(register: Any) -> None:
    register(
        "posenet",
        f"{_B}:PoseNet",
        tasks=("apr",),
        inputs=("camera",),
        summary="APR_V baseline: GoogLeNet + FC 2048, absolute pose from one image",
    )
    register(
        "imunet",
        f"{_B}:IMUNet",
        tasks=("rpr",),
        inputs=("imu",),
        summary="RPR_I baseline: Conv1d branches + 2 BiLSTM, relative pose from an IMU window",
    )
    register(
        "imunet-residual",
        f"{_I}:IMUNetResidual",
        tasks=("rpr",),
        inputs=("imu",),
        summary="RPR_I on the physics: IMUNet's Δp; Δq the integrated gyroscope with a learned "
        "bias and residual rotation (untrained: gyro integration; not the paper's)",
    )
    register(
        "flownet",
        f"{_B}:FlowNet",
        tasks=("rpr",),
        inputs=("camera",),
        summary="RPR_V baseline: FlowNetS-BN encoder + FC 2048, relative pose from an image pair",
    )
    register(
        "mean-pose",
        f"{_R}:MeanPose",
        tasks=("apr",),
        inputs=("camera",),
        summary="trivial reference: the training split's mean pose for every frame",
    )
    register(
        "zero-motion",
        f"{_R}:ZeroMotion",
        tasks=("rpr",),
        inputs=("imu",),
        summary="trivial reference: no motion between frames",
    )
    register(
        "constant-velocity",
        f"{_R}:ConstantVelocity",
        tasks=("rpr",),
        inputs=("imu",),
        summary="trivial reference: the training split's mean relative pose per frame",
    )
    register(
        "gyro-integration",
        f"{_R}:GyroIntegration",
        tasks=("rpr",),
        inputs=("imu",),
        summary="physics reference: Δq from the integrated raw gyroscope, Δp constant velocity",
    )
    register(
        "gyro-calibrated",
        f"{_R}:GyroCalibrated",
        tasks=("rpr",),
        inputs=("imu",),
        summary="physics reference: Δq from the gyroscope minus its bias fitted on the training "
        "split's ground truth, Δp constant velocity",
    )
    register(
        "mapnet",
        f"{_M}:MapNet",
        tasks=("apr",),
        inputs=("camera",),
        summary="time-distributed PoseNet with MapNet's relative-pose loss",
    )
    register(
        "mapnet-pgo",
        f"{_M}:MapNetPGO",
        tasks=("apr",),
        inputs=("camera",),
        summary="MapNet + jointly trained VO head, pose graph optimisation at inference",
    )
    register(
        "apr-rpr-pgo",
        f"{_F}:AprRprPGO",
        tasks=("apr",),
        inputs=_VI,
        summary="APR_V + RPR_I fused (concat + BiLSTM), absolute + relative heads, PGO",
    )
    register(
        "concat",
        f"{_F}:Concat",
        tasks=("apr", "rpr"),
        inputs=_VI,
        summary="late fusion: concatenated visual and inertial features",
    )
    register(
        "concat-bilstm",
        f"{_F}:ConcatBiLSTM",
        tasks=("apr", "rpr"),
        inputs=_VI,
        summary="late fusion: concatenation + 2-layer BiLSTM(128) over the tuple",
    )
    register(
        "ssf",
        f"{_F}:SSF",
        tasks=("apr", "rpr"),
        inputs=_VI,
        summary="selective sensor fusion: soft sigmoid mask (option hard=true: Gumbel mask)",
    )
    register(
        "ssf-bilstm",
        f"{_F}:SSFBiLSTM",
        tasks=("apr", "rpr"),
        inputs=_VI,
        summary="selective sensor fusion + 2-layer BiLSTM(128)",
    )
    register(
        "mmtm",
        f"{_F}:MMTMFusion",
        tasks=("apr", "rpr"),
        inputs=_VI,
        summary="intermediate fusion: MMTM modules at 3 insertion points (option modules=FFF)",
    )
    register(
        "auxilearn",
        "vibench.methods.auxilearn:AuxiLearn",
        tasks=("apr",),
        inputs=_VI,
        summary="APR_V main task, RPR_I auxiliary task, learned auxiliary loss (bi-level)",
    )
    register(
        "bnn",
        "vibench.methods.bnn:BNN",
        tasks=("apr", "rpr"),
        inputs=_VI,
        summary="Bayesian late fusion: SSF + BiLSTM, aleatoric + MC-dropout variance",
    )
