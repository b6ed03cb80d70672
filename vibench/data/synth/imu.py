"""IMU simulation from analytic motion: specific force and angular rate in the body frame, plus
white noise and random-walk biases (EuRoC's ADIS16448 constants by default).

Model, per sample ``k`` at rate ``f`` (Hz):

- accelerometer ``a_k = R_WB^T (a_W - g_W) + b_a,k + n_a``, with ``g_W = (0, 0, -9.81)``: a body at
  rest reads ``+9.81`` on its up axis, as a real accelerometer does;
- gyroscope ``w_k = w_B + b_g,k + n_g``;
- white noise ``n ~ N(0, (density * sqrt(f))^2)`` (a continuous noise density in units/sqrt(Hz)
  sampled at ``f``);
- biases ``b_k+1 = b_k + N(0, (random_walk / sqrt(f))^2)`` (random walk in units*sqrt(Hz), i.e.
  units/s/sqrt(Hz) integrated over ``1/f``), starting from ``N(0, bias_init^2)``.

The EuRoC ``imu0/sensor.yaml`` keys carry the same four constants, so files written with these
values describe themselves correctly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vibench import geometry
from vibench.data.synth.motion import MotionState

GRAVITY = 9.81
GRAVITY_W = np.array([0.0, 0.0, -GRAVITY])


@dataclass(frozen=True)
class ImuNoise:
    """Noise densities and bias random walks (EuRoC ``sensor.yaml`` names and units)."""

    gyroscope_noise_density: float = 1.6968e-04  # rad/s/sqrt(Hz)
    gyroscope_random_walk: float = 1.9393e-05  # rad/s^2/sqrt(Hz)
    accelerometer_noise_density: float = 2.0e-3  # m/s^2/sqrt(Hz)
    accelerometer_random_walk: float = 3.0e-3  # m/s^3/sqrt(Hz)
    gyroscope_bias_init: float = 2e-3  # std of the initial gyro bias, rad/s
    accelerometer_bias_init: float = 2e-2  # std of the initial accelerometer bias, m/s^2

    @classmethod
    def none(cls) -> ImuNoise:
        """A perfect IMU (no noise, no bias)."""
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def sensor_yaml(self) -> dict[str, float]:
        return {
            "gyroscope_noise_density": self.gyroscope_noise_density,
            "gyroscope_random_walk": self.gyroscope_random_walk,
            "accelerometer_noise_density": self.accelerometer_noise_density,
            "accelerometer_random_walk": self.accelerometer_random_walk,
        }


@dataclass
class ImuSamples:
    gyro: np.ndarray  # (N, 3) rad/s
    accel: np.ndarray  # (N, 3) m/s^2
    gyro_bias: np.ndarray  # (N, 3) the bias contained in ``gyro``
    accel_bias: np.ndarray  # (N, 3)


def ideal(state: MotionState) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free ``(gyro, accel)`` of a body state: body angular rate and specific force."""
    accel = geometry.rotate(geometry.conj(state.q), state.a - GRAVITY_W)
    return state.w.copy(), accel


def bias_walk(n: int, rate_hz: float, random_walk: float, init_std: float,
              rng: np.random.Generator) -> np.ndarray:
    """``(n, 3)`` bias random walk sampled at ``rate_hz``."""
    b0 = rng.standard_normal(3) * init_std
    steps = rng.standard_normal((n, 3)) * (random_walk / np.sqrt(rate_hz))
    steps[0] = 0.0
    return b0 + np.cumsum(steps, axis=0)


def simulate(state: MotionState, rate_hz: float, noise: ImuNoise, rng: np.random.Generator,
             biases: tuple[np.ndarray, np.ndarray] | None = None) -> ImuSamples:
    """Measurements at the states' times (sampled at ``rate_hz``). ``biases`` (gyro, accel),
    ``(N, 3)`` each, replace the internally drawn random walks (to share them with ground truth)."""
    n = len(state.t)
    gyro, accel = ideal(state)
    if biases is None:
        biases = (bias_walk(n, rate_hz, noise.gyroscope_random_walk, noise.gyroscope_bias_init, rng),
                  bias_walk(n, rate_hz, noise.accelerometer_random_walk, noise.accelerometer_bias_init, rng))
    bg, ba = biases
    sg = noise.gyroscope_noise_density * np.sqrt(rate_hz)
    sa = noise.accelerometer_noise_density * np.sqrt(rate_hz)
    gyro = gyro + bg + rng.standard_normal((n, 3)) * sg
    accel = accel + ba + rng.standard_normal((n, 3)) * sa
    return ImuSamples(gyro, accel, bg, ba)


def integrate(t: np.ndarray, gyro: np.ndarray, accel: np.ndarray, p0: np.ndarray, v0: np.ndarray,
              q0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Strapdown integration of bias-free IMU samples from an initial state (world z up).

    Rotation: per step the rotation vector ``(w_k + w_k+1) dt / 2 + (w_k x w_k+1) dt^2 / 12``
    (second-order Magnus expansion, exact to O(dt^4) for linearly varying rates); velocity and
    position: trapezoid on the world acceleration, ``p += v dt + (2 a_k + a_k+1) dt^2 / 6`` (exact
    for linearly varying acceleration). Returns positions, velocities, quaternions (xyzw).
    """
    from scipy.spatial.transform import Rotation

    t = np.asarray(t, dtype=float)
    dt = np.diff(t)
    theta = (gyro[:-1] + gyro[1:]) * (dt[:, None] / 2) + np.cross(gyro[:-1], gyro[1:]) * (dt[:, None] ** 2 / 12)
    steps = Rotation.from_rotvec(theta).as_quat()
    q = np.empty((len(t), 4))
    q[0] = geometry.normalize(q0)
    for k in range(len(dt)):  # sequential product; cheap compared to everything else
        q[k + 1] = geometry.normalize(geometry.mul(q[k], steps[k]))
    a_w = geometry.rotate(q, accel) + GRAVITY_W
    v = np.empty((len(t), 3))
    p = np.empty((len(t), 3))
    v[0], p[0] = v0, p0
    dv = (a_w[:-1] + a_w[1:]) * (dt[:, None] / 2)
    v[1:] = v0 + np.cumsum(dv, axis=0)
    dp = v[:-1] * dt[:, None] + (2 * a_w[:-1] + a_w[1:]) * (dt[:, None] ** 2 / 6)
    p[1:] = p0 + np.cumsum(dp, axis=0)
    return p, v, q
