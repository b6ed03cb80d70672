"""The text files of the EuRoC ASL layout the generator writes: sensor csvs and the camera, IMU
and body yaml files."""

from __future__ import annotations

import numpy as np

from vibench.data.synth import imu as imu_model
from vibench.data.synth.recipe import SynthRecipe
from vibench.data.synth.render import Camera

# 2: multirotor attitude (thrust tilt, rotor drag), quintic routes; 3: a device bias of EuRoC's
# magnitude shared by the sequences, plus per-sequence turn-on offsets


def csv_text(header: str, stamps: np.ndarray, values: np.ndarray) -> str:
    """Rows ``ns,v1,v2,...``; floats as their shortest round-trip text (repr)."""
    lines = [header]
    lines += [
        ",".join([str(s), *map(repr, row)]) for s, row in zip(stamps.tolist(), values.tolist(), strict=False)
    ]
    return "\n".join(lines) + "\n"


def matrix_yaml(m: np.ndarray) -> str:
    rows = [", ".join(repr(float(x)) for x in row) for row in np.asarray(m, dtype=float)]
    data = (",\n         ").join(rows)
    return f"T_BS:\n  cols: 4\n  rows: 4\n  data: [{data}]\n"


def camera_yaml(recipe: SynthRecipe, camera: Camera) -> str:
    fx, fy, cx, cy = camera.intrinsics
    return (
        "# General sensor definitions.\n"
        "sensor_type: camera\n"
        "comment: vibench synthetic pinhole camera (ray-cast hall, no lens distortion)\n\n"
        "# Sensor extrinsics wrt. the body-frame.\n"
        f"{matrix_yaml(camera.T_BC)}\n"
        "# Camera specific definitions.\n"
        f"rate_hz: {recipe.camera_rate_hz!r}\n"
        f"resolution: [{camera.width}, {camera.height}]\n"
        "camera_model: pinhole\n"
        f"intrinsics: [{fx!r}, {fy!r}, {cx!r}, {cy!r}] #fu, fv, cu, cv\n"
        "distortion_model: none\n"
        "distortion_coefficients: []\n"
        f"color: {recipe.color}\n"
    )


def imu_yaml(recipe: SynthRecipe, noise: imu_model.ImuNoise) -> str:
    lines = [
        "# General sensor definitions.",
        "sensor_type: imu",
        "comment: vibench synthetic IMU (ADIS16448-like noise)"
        if recipe.imu_noise
        else "comment: vibench synthetic IMU (noise-free)",
        "",
        "# Sensor extrinsics wrt. the body-frame.",
        matrix_yaml(np.eye(4)).rstrip("\n"),
        f"rate_hz: {recipe.imu_rate_hz!r}",
        "",
        "# inertial sensor noise model parameters (static)",
    ]
    lines += [f"{k}: {v!r}" for k, v in noise.sensor_yaml().items()]
    return "\n".join(lines) + "\n"


BODY_YAML = (
    "# vibench synthetic body frame = the IMU frame (x forward, y left, z up).\n"
    "# World frame: z up, gravity (0, 0, -9.81); the floor of the hall is z = 0.\n"
    "comment: body frame = imu0 frame; cam0/sensor.yaml T_BS is the camera-to-body extrinsic\n"
)

IMU_HEADER = (
    "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
    "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]"
)
GT_HEADER = (
    "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
    "q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], "
    "b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], "
    "b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]"
)
