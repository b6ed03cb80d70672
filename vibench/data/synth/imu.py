"""IMU simulation from analytic motion: specific force and angular rate in the body frame, plus
white noise and biases as a real MEMS IMU has them (EuRoC's ADIS16448 constants by default).

Model, per sample ``k`` at rate ``f`` (Hz):

- accelerometer ``a_k = R_WB^T (a_W - g_W) + b_a,k + n_a``, with ``g_W = (0, 0, -9.81)``: a body at
  rest reads ``+9.81`` on its up axis, as a real accelerometer does;
- gyroscope ``w_k = w_B + b_g,k + n_g``;
- white noise ``n ~ N(0, (density * sqrt(f))^2)`` (a continuous noise density in units/sqrt(Hz)
  sampled at ``f``);
- biases ``b_k+1 = b_k + N(0, (random_walk / sqrt(f))^2)`` (random walk in units*sqrt(Hz), i.e.
  units/s/sqrt(Hz) integrated over ``1/f``), starting from ``b_0 = b_device + N(0, bias_init^2)``:
  the *device* bias, one per IMU and so shared by every sequence recorded with it
  (:func:`device_bias`), plus a small per-sequence turn-on offset.

Real magnitudes. EuRoC's ADIS16448, from the bias columns of the V1_02_medium ground truth
(``state_groundtruth_estimate0``): gyroscope ``(-0.0022, 0.0208, 0.0758)`` rad/s, ``|b| = 0.0786``,
accelerometer ``(-0.0141, 0.1046, 0.0930)`` m/s^2, ``|b| = 0.1407``, nearly constant over the
83 s (drift 1e-5 rad/s and 1.4e-3 m/s^2); V1_01's IMU at rest reads the same gyroscope bias to
within 4e-3 rad/s. The default device bias has these magnitudes (:data:`EUROC_GYRO_BIAS`,
:data:`EUROC_ACCEL_BIAS`); the turn-on offsets are 2e-3 rad/s and 2e-2 m/s^2 per axis.

The EuRoC ``imu0/sensor.yaml`` keys carry the same four constants, so files written with these
values describe themselves correctly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vibench import geometry
from vibench.data.synth.motion import MotionState
from vibench.inertial import rotation_steps

GRAVITY = 9.81
GRAVITY_W = np.array([0.0, 0.0, -GRAVITY])
#: |device bias| of EuRoC's ADIS16448 (V1_02_medium ground truth): gyroscope rad/s, accel m/s^2.
EUROC_GYRO_BIAS = 0.0786
EUROC_ACCEL_BIAS = 0.1407


@dataclass(frozen=True)
class ImuNoise:
    """Noise densities and bias random walks (EuRoC ``sensor.yaml`` names and units)."""

    gyroscope_noise_density: float = 1.6968e-04  # rad/s/sqrt(Hz)
    gyroscope_random_walk: float = 1.9393e-05  # rad/s^2/sqrt(Hz)
    accelerometer_noise_density: float = 2.0e-3  # m/s^2/sqrt(Hz)
    accelerometer_random_walk: float = 3.0e-3  # m/s^3/sqrt(Hz)
    gyroscope_bias_init: float = 2e-3  # std of the per-sequence turn-on offset, rad/s
    accelerometer_bias_init: float = 2e-2  # std of the per-sequence turn-on offset, m/s^2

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


def device_bias(value: float | tuple[float, float, float], rng: np.random.Generator) -> np.ndarray:
    """A device bias ``(3,)``: ``value`` itself when it is a vector, else a vector of length
    ``value`` in a direction drawn uniformly from ``rng``."""
    v = np.asarray(value, dtype=float)
    if v.ndim == 1:
        return v
    direction = rng.standard_normal(3)
    return float(v) * direction / np.linalg.norm(direction)


def bias_walk(
    n: int,
    rate_hz: float,
    random_walk: float,
    init_std: float,
    rng: np.random.Generator,
    device: np.ndarray | None = None,
) -> np.ndarray:
    """``(n, 3)`` bias random walk sampled at ``rate_hz``, starting from the ``device`` bias (zero
    if None) plus a turn-on offset ``N(0, init_std^2)`` per axis."""
    b0 = rng.standard_normal(3) * init_std + (0.0 if device is None else np.asarray(device))
    steps = rng.standard_normal((n, 3)) * (random_walk / np.sqrt(rate_hz))
    steps[0] = 0.0
    return b0 + np.cumsum(steps, axis=0)


def simulate(
    state: MotionState,
    rate_hz: float,
    noise: ImuNoise,
    rng: np.random.Generator,
    biases: tuple[np.ndarray, np.ndarray] | None = None,
) -> ImuSamples:
    """Measurements at the states' times (sampled at ``rate_hz``). ``biases`` (gyro, accel),
    ``(N, 3)`` each, replace the internally drawn random walks (to share them with ground truth)."""
    n = len(state.t)
    gyro, accel = ideal(state)
    if biases is None:
        biases = (
            bias_walk(n, rate_hz, noise.gyroscope_random_walk, noise.gyroscope_bias_init, rng),
            bias_walk(n, rate_hz, noise.accelerometer_random_walk, noise.accelerometer_bias_init, rng),
        )
    bg, ba = biases
    sg = noise.gyroscope_noise_density * np.sqrt(rate_hz)
    sa = noise.accelerometer_noise_density * np.sqrt(rate_hz)
    gyro = gyro + bg + rng.standard_normal((n, 3)) * sg
    accel = accel + ba + rng.standard_normal((n, 3)) * sa
    return ImuSamples(gyro, accel, bg, ba)


def integrate(
    t: np.ndarray, gyro: np.ndarray, accel: np.ndarray, p0: np.ndarray, v0: np.ndarray, q0: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Strapdown integration of bias-free IMU samples from an initial state (world z up).

    Rotation: per step the rotation vector ``(w_k + w_k+1) dt / 2 + (w_k x w_k+1) dt^2 / 12``
    (second-order Magnus expansion, :func:`vibench.inertial.rotation_steps`); velocity and
    position: trapezoid on the world acceleration, ``p += v dt + (2 a_k + a_k+1) dt^2 / 6`` (exact
    for linearly varying acceleration). Returns positions, velocities, quaternions (xyzw).
    """
    from scipy.spatial.transform import Rotation

    t = np.asarray(t, dtype=float)
    dt = np.diff(t)
    steps = Rotation.from_rotvec(rotation_steps(t, gyro)).as_quat()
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
