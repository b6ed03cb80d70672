"""IMU perturbations for robustness runs (``vibench predict --perturb``), as TLIO sweeps them: a
gyroscope or accelerometer bias added to every sample of the test sequences' IMU, so that a table
shows how each inertial method degrades as the bias drifts from the one it was trained with.

``gyro_bias=B`` adds ``B`` rad/s to each gyroscope axis, ``accel_bias=A`` adds ``A`` m/s^2 to each
accelerometer axis (a bias of norm ``sqrt(3) B``); ``gravity_tilt=D`` rotates every accelerometer
sample by ``D`` degrees about the sensor's x axis, so that gravity (and every acceleration)
appears tilted by ``D`` -- an accelerometer mounted or calibrated off by that angle, the
sensor-frame counterpart of TLIO's gravity-direction perturbation (applied after the bias).
Several perturbations combine. The images and the ground truth are unchanged."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable

import numpy as np

from vibench.errors import UnknownNameError, VibenchError
from vibench.trajectory.sequence import ImuStream, Sequence

#: the perturbations, fields of :class:`ImuPerturbation`
KINDS = ("gyro_bias", "accel_bias", "gravity_tilt")


@dataclasses.dataclass(frozen=True)
class ImuPerturbation:
    """Per-axis offsets added to the IMU samples (rad/s, m/s^2) and the accelerometer's tilt (deg)."""

    gyro_bias: float = 0.0
    accel_bias: float = 0.0
    gravity_tilt: float = 0.0

    @property
    def active(self) -> bool:
        return any(getattr(self, k) for k in KINDS)

    @property
    def label(self) -> str:
        """``gyro_bias-0.05`` (the folder name part), the non-zero offsets in order."""
        parts = [f"{k}-{getattr(self, k):g}" for k in KINDS if getattr(self, k)]
        return "_".join(parts) or "none"


def parse_perturbations(items: Iterable[str]) -> ImuPerturbation:
    """``["gyro_bias=0.05", "accel_bias=0.1"]`` -> one :class:`ImuPerturbation`; a clear error
    naming the item otherwise."""
    values: dict[str, float] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep:
            raise VibenchError(f"a perturbation is NAME=VALUE (e.g. gyro_bias=0.05), got '{item}'")
        if key not in KINDS:
            raise UnknownNameError("perturbation", key, KINDS)
        try:
            value = float(raw)
        except ValueError:
            raise VibenchError(f"perturbation '{key}' must be a number, got '{raw}'") from None
        if not math.isfinite(value):
            raise VibenchError(f"perturbation '{key}' must be finite, got '{raw}'")
        values[key] = value
    return ImuPerturbation(**values)


def perturb_sequence(seq: Sequence, perturbation: ImuPerturbation) -> Sequence:
    """``seq`` with ``perturbation`` added to its IMU samples (read when first used); a sequence
    without IMU is refused."""
    if not perturbation.active:
        return seq

    def load_imu() -> ImuStream:
        imu = seq.imu
        if imu is None:
            raise VibenchError(f"sequence '{seq.name}' of dataset '{seq.dataset}' has no IMU to perturb")
        accel = np.asarray(imu.accel, dtype=np.float64) + perturbation.accel_bias
        if perturbation.gravity_tilt:
            a = math.radians(perturbation.gravity_tilt)
            rot = np.array(
                [[1.0, 0.0, 0.0], [0.0, math.cos(a), -math.sin(a)], [0.0, math.sin(a), math.cos(a)]]
            )
            accel = accel @ rot.T
        return dataclasses.replace(
            imu, gyro=np.asarray(imu.gyro, dtype=np.float64) + perturbation.gyro_bias, accel=accel
        )

    meta = {**seq.meta, "perturbation": perturbation.label}
    return dataclasses.replace(seq, load_imu=load_imu, meta=meta)
