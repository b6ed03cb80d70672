"""Smooth 6-DoF body motion with analytic derivatives (position, velocity, acceleration,
orientation, body angular rate), for rendering and for simulating the IMU.

Frames: world ``z`` up; body = IMU frame, ``x`` forward, ``y`` left, ``z`` up. Orientation is
``R_WB = Rz(yaw) Ry(pitch) Rx(roll)`` (intrinsic ZYX); with Euler rates the body angular rate is
``w_B = [roll' - yaw' sin(pitch), pitch' cos(roll) + yaw' sin(roll) cos(pitch),
-pitch' sin(roll) + yaw' cos(roll) cos(pitch)]``.

Three kinds of motion:

- :class:`RouteMotion` -- one *pass* along a shared closed :class:`Route` (the property that lets
  absolute pose regression learn, see methods.md section 11: test passes revisit the space the
  training passes covered). Each pass starts at its own place on the loop and has its own seeded
  deviations: speed modulation, lateral offset, height, yaw, roll and pitch. Presets:
  ``mav`` (EuRoC-like flight: 0.1-1.7 m/s with slow-downs and surges, varying height, yaw looking
  around, pitched by its acceleration and rotor drag as a multirotor is) and ``handheld`` (walking
  at a ``slow`` or ``fast`` pace, PennCOSYVIO/IndustryVI-like: near-constant height with step
  bobbing and sway, mostly yaw).
- :class:`TrajectoryMotion` -- driven by a ground-truth trajectory file: cubic splines through
  (or smoothing splines near) its positions and sign-continuous quaternions.
- :class:`LinearMotion` -- constant velocity and orientation (rest included), for checks.

All are deterministic; :class:`Sinusoids` and :class:`Route` evaluate derivatives in closed form.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from scipy.interpolate import BSpline, CubicSpline, make_interp_spline
from scipy.spatial.transform import Rotation

from vibench import geometry

_G = 9.81  # m/s^2, as the IMU simulation

if TYPE_CHECKING:
    from vibench.trajectory import Trajectory


@dataclass
class MotionState:
    """Body states at times ``t`` (seconds, motion clock)."""

    t: np.ndarray  # (N,)
    p: np.ndarray  # (N, 3) position, world
    v: np.ndarray  # (N, 3) velocity, world
    a: np.ndarray  # (N, 3) acceleration, world
    q: np.ndarray  # (N, 4) orientation R_WB, xyzw
    w: np.ndarray  # (N, 3) angular rate, body frame


class Motion(Protocol):
    """Anything with an analytic state; ``span`` is the valid time range (None: unbounded)."""

    @property
    def span(self) -> tuple[float, float] | None: ...

    def state(self, t: np.ndarray) -> MotionState: ...


# ----------------------------------------------------------------------------- building blocks


@dataclass(frozen=True)
class Sinusoids:
    """``f(t) = sum_i amp_i sin(omega_i t + phase_i)`` and its first two derivatives."""

    amp: np.ndarray
    omega: np.ndarray
    phase: np.ndarray

    @classmethod
    def random(
        cls, rng: np.random.Generator, amplitude: float, periods: tuple[float, float], n: int = 3
    ) -> Sinusoids:
        """``n`` terms with periods drawn log-uniformly in ``periods`` (s); amplitudes sum to
        ``amplitude`` (so ``|f| <= amplitude``)."""
        w = rng.uniform(0.5, 1.0, n)
        amp = amplitude * w / w.sum()
        period = np.exp(rng.uniform(np.log(periods[0]), np.log(periods[1]), n))
        return cls(amp, 2 * np.pi / period, rng.uniform(0, 2 * np.pi, n))

    @classmethod
    def zero(cls) -> Sinusoids:
        return cls(np.zeros(0), np.zeros(0), np.zeros(0))

    @classmethod
    def tone(cls, amplitude: float, freq_hz: float, phase: float) -> Sinusoids:
        return cls(np.array([amplitude]), np.array([2 * np.pi * freq_hz]), np.array([phase]))

    def __add__(self, other: Sinusoids) -> Sinusoids:
        return Sinusoids(
            np.concatenate([self.amp, other.amp]),
            np.concatenate([self.omega, other.omega]),
            np.concatenate([self.phase, other.phase]),
        )

    def scaled(self, factor: float) -> Sinusoids:
        return Sinusoids(self.amp * factor, self.omega, self.phase)

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        arg = t[..., None] * self.omega + self.phase
        s, c = np.sin(arg), np.cos(arg)
        return (s @ self.amp, c @ (self.amp * self.omega), -(s @ (self.amp * self.omega**2)))

    def third(self, t: np.ndarray) -> np.ndarray:
        """The third derivative."""
        arg = np.asarray(t, dtype=float)[..., None] * self.omega + self.phase
        return -(np.cos(arg) @ (self.amp * self.omega**3))


def euler_zyx(
    yaw: tuple[np.ndarray, np.ndarray],
    pitch: tuple[np.ndarray, np.ndarray],
    roll: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """Quaternions (xyzw, ``w >= 0``) and body angular rates of ZYX Euler angles ``(value, rate)``."""
    (psi, dpsi), (th, dth), (ph, dph) = yaw, pitch, roll
    q = geometry.canonical(Rotation.from_euler("ZYX", np.stack([psi, th, ph], axis=-1)).as_quat())
    sp, cp = np.sin(ph), np.cos(ph)
    st, ct = np.sin(th), np.cos(th)
    w = np.stack([dph - dpsi * st, dth * cp + dpsi * sp * ct, -dth * sp + dpsi * cp * ct], axis=-1)
    return q, w


# ----------------------------------------------------------------------------- routes


@dataclass
class Route:
    """A closed loop parametrised by arc length ``s`` (metres, periodic with ``length``).

    ``spline(s)`` gives ``(x, y, z, yaw_offset)``: the horizontal path, a height profile added to
    the pass's base height, and a yaw offset from the direction of travel (where the body looks
    relative to where it goes) -- all shared by every pass.
    """

    spline: BSpline | CubicSpline
    length: float

    def samples(self, step: float = 0.05) -> np.ndarray:
        """Dense points ``(K, 4)`` along the loop."""
        return self.spline(np.arange(0.0, self.length, step))


def make_route(
    seed: int,
    room_lo: np.ndarray,
    room_hi: np.ndarray,
    *,
    preset: str = "mav",
    wall_margin: float = 1.6,
    n_points: int = 12,
) -> Route:
    """A seeded loop around the middle of the room, ``wall_margin`` metres inside the walls."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5017E]))
    lo, hi = np.asarray(room_lo, float), np.asarray(room_hi, float)
    centre = (lo + hi) / 2
    semi = np.maximum((hi - lo)[:2] / 2 - wall_margin, 0.5)
    theta = 2 * np.pi * np.arange(n_points) / n_points + rng.uniform(-0.12, 0.12, n_points)
    radius = np.clip(1.0 + 0.12 * rng.standard_normal(n_points), 0.8, 1.1)
    xy = centre[:2] + radius[:, None] * semi * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    xy = np.clip(xy, lo[:2] + 1.0, hi[:2] - 1.0)
    if preset == "mav":
        z = rng.uniform(-0.45, 0.45, n_points)
        yaw = rng.uniform(-0.8, 0.8, n_points)
    else:
        z = np.zeros(n_points)
        yaw = rng.uniform(-0.15, 0.15, n_points)
    pts = np.column_stack([xy, z, yaw])
    pts = np.vstack([pts, pts[:1]])
    chord = np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(chord)])
    # quintic: the jerk, and with it a multirotor's angular rate, is continuous along the loop
    return Route(make_interp_spline(s, pts, k=5, bc_type="periodic"), float(s[-1]))


# ----------------------------------------------------------------------------- presets


@dataclass(frozen=True)
class Preset:
    """Dynamics of one kind of platform (see :data:`PRESETS`); amplitudes before ``deviation``."""

    speed: float  # mean speed along the route, m/s
    speed_mod: float  # relative speed modulation (sum of amplitudes, < 1)
    base_height: float  # height above the floor of the route's mean level, m
    height_jitter: float  # per-pass constant height offset (std), m
    height_dev: float  # per-pass height deviation amplitude, m
    lateral_dev: float  # per-pass sideways deviation from the route, m
    yaw_dev: float  # per-pass yaw deviation amplitude, rad
    pitch_dev: float  # roll and pitch deviation amplitudes, rad
    roll_dev: float
    pitch_bias: float  # per-pass constant pitch (std), rad
    step_hz: float = 0.0  # step frequency (0: no gait)
    bob: float = 0.0  # vertical bob at the step frequency, m
    sway: float = 0.0  # lateral sway at half the step frequency, m
    surge: float = 0.0  # relative speed fluctuation at the step frequency
    gait_tilt: float = 0.0  # roll (half step) and pitch (step) oscillation, rad
    drag: float = 0.0  # rotor drag (1/s); > 0: a multirotor, whose thrust direction sets roll
    # and pitch (the roll/pitch deviations are then unused)


PRESETS: dict[str, Preset] = {
    "mav": Preset(
        speed=0.9,
        speed_mod=0.9,
        base_height=1.55,
        height_jitter=0.1,
        height_dev=0.25,
        lateral_dev=0.3,
        yaw_dev=0.3,
        pitch_dev=0.0,
        roll_dev=0.0,
        pitch_bias=0.0,
        drag=0.35,
    ),
    "handheld-slow": Preset(
        speed=0.8,
        speed_mod=0.15,
        base_height=1.45,
        height_jitter=0.05,
        height_dev=0.03,
        lateral_dev=0.25,
        yaw_dev=0.2,
        pitch_dev=0.04,
        roll_dev=0.025,
        pitch_bias=0.05,
        step_hz=1.7,
        bob=0.012,
        sway=0.015,
        surge=0.06,
        gait_tilt=0.012,
    ),
    "handheld-fast": Preset(
        speed=1.4,
        speed_mod=0.12,
        base_height=1.45,
        height_jitter=0.05,
        height_dev=0.03,
        lateral_dev=0.25,
        yaw_dev=0.15,
        pitch_dev=0.04,
        roll_dev=0.03,
        pitch_bias=0.05,
        step_hz=2.1,
        bob=0.02,
        sway=0.02,
        surge=0.08,
        gait_tilt=0.02,
    ),
}


def preset_for(preset: str, pace: str = "slow") -> Preset:
    """``mav``, or ``handheld`` at ``pace`` ``slow`` / ``fast``."""
    key = preset if preset == "mav" else f"{preset}-{pace}"
    if key not in PRESETS:
        from vibench.errors import UnknownNameError

        raise UnknownNameError("motion preset", key, PRESETS)
    return PRESETS[key]


def max_lateral(preset: Preset, deviation: float = 1.0) -> float:
    """The largest horizontal distance a pass can stray from the route (metres)."""
    return deviation * preset.lateral_dev + preset.sway


# ----------------------------------------------------------------------------- motions


class RouteMotion:
    """One pass along a :class:`Route` with seeded per-pass deviations (scaled by ``deviation``)."""

    span: tuple[float, float] | None = None

    def __init__(
        self,
        route: Route,
        preset: Preset,
        rng: np.random.Generator,
        *,
        floor_z: float = 0.0,
        deviation: float = 1.0,
    ) -> None:
        self.route, self.preset = route, preset
        k = deviation
        self.s0 = rng.uniform(0.0, route.length)
        # s(t) = s0 + speed (t + M(t)); M' is the relative speed modulation
        mod = Sinusoids.random(rng, k * preset.speed_mod, (4.0, 15.0))
        if preset.step_hz:
            mod = mod + Sinusoids.tone(preset.surge, preset.step_hz, rng.uniform(0, 2 * np.pi))
        self.modulation = Sinusoids(mod.amp / mod.omega, mod.omega, mod.phase)  # integral
        self.height = floor_z + preset.base_height + k * preset.height_jitter * rng.standard_normal()
        step_phase = rng.uniform(0, 2 * np.pi)
        self.z_dev = Sinusoids.random(rng, k * preset.height_dev, (5.0, 20.0))
        self.lateral = Sinusoids.random(rng, k * preset.lateral_dev, (8.0, 30.0))
        self.yaw_dev = Sinusoids.random(rng, k * preset.yaw_dev, (4.0, 15.0))
        self.pitch = Sinusoids.random(rng, k * preset.pitch_dev, (1.5, 6.0))
        self.roll = Sinusoids.random(rng, k * preset.roll_dev, (1.5, 6.0))
        self.pitch0 = k * preset.pitch_bias * rng.standard_normal()
        if preset.step_hz:
            f = preset.step_hz
            self.z_dev = self.z_dev + Sinusoids.tone(preset.bob, f, step_phase)
            self.lateral = self.lateral + Sinusoids.tone(preset.sway, f / 2, step_phase / 2)
            self.pitch = self.pitch + Sinusoids.tone(preset.gait_tilt * 0.5, f, step_phase + 0.5)
            self.roll = self.roll + Sinusoids.tone(preset.gait_tilt, f / 2, step_phase / 2 + 0.3)
            self.yaw_dev = self.yaw_dev + Sinusoids.tone(preset.gait_tilt, f / 2, step_phase / 2 + 1.0)

    def _kinematics(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Position, velocity, acceleration (world) and the Euler angles with their rates."""
        t = np.asarray(t, dtype=float)
        v0 = self.preset.speed
        m, dm, ddm = self.modulation(t)
        s = self.s0 + v0 * (t + m)
        ds = v0 * (1.0 + dm)
        dds = v0 * ddm
        sp = self.route.spline
        r, r1, r2, r3 = sp(s), sp(s, 1), sp(s, 2), sp(s, 3)
        # heading of the horizontal route and its curvature (derivatives w.r.t. s)
        x1, y1, x2, y2, x3, y3 = r1[:, 0], r1[:, 1], r2[:, 0], r2[:, 1], r3[:, 0], r3[:, 1]
        den = x1**2 + y1**2
        num = x1 * y2 - y1 * x2
        kappa = num / den
        dkappa = ((x1 * y3 - y1 * x3) * den - num * 2 * (x1 * x2 + y1 * y2)) / den**2
        heading = np.arctan2(y1, x1)
        dh = kappa * ds  # heading rate
        ddh = dkappa * ds**2 + kappa * dds
        tangent = np.stack([np.cos(heading), np.sin(heading)], axis=1)
        normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
        lat, dlat, ddlat = self.lateral(t)
        # horizontal: route point plus a lateral offset along the route's normal
        p_xy = r[:, :2] + lat[:, None] * normal
        v_xy = r1[:, :2] * ds[:, None] + dlat[:, None] * normal - (lat * dh)[:, None] * tangent
        a_xy = (
            r2[:, :2] * (ds**2)[:, None]
            + r1[:, :2] * dds[:, None]
            + ddlat[:, None] * normal
            - (2 * dlat * dh + lat * ddh)[:, None] * tangent
            - (lat * dh**2)[:, None] * normal
        )
        z, dz, ddz = self.z_dev(t)
        p_z = self.height + r[:, 2] + z
        v_z = r1[:, 2] * ds + dz
        a_z = r2[:, 2] * ds**2 + r1[:, 2] * dds + ddz
        yd, dyd, _ = self.yaw_dev(t)
        pitch, dpitch, _ = self.pitch(t)
        roll, droll, _ = self.roll(t)
        return {
            "t": t,
            "p": np.column_stack([p_xy, p_z]),
            "v": np.column_stack([v_xy, v_z]),
            "a": np.column_stack([a_xy, a_z]),
            "yaw": heading + r[:, 3] + yd,
            "dyaw": dh + r1[:, 3] * ds + dyd,
            "pitch": self.pitch0 + pitch,
            "dpitch": dpitch,
            "roll": roll,
            "droll": droll,
        }

    def _thrust_attitude(self, k: dict[str, np.ndarray]) -> np.ndarray:
        """Multirotor attitude (xyzw): body z along the thrust, which supplies the acceleration
        against gravity and rotor drag ``-drag v`` (horizontal), heading ``yaw``."""
        f = k["a"] + np.array([0.0, 0.0, _G])
        f[:, :2] += self.preset.drag * k["v"][:, :2]
        z_b = f / np.linalg.norm(f, axis=1, keepdims=True)
        x_c = np.stack([np.cos(k["yaw"]), np.sin(k["yaw"]), np.zeros_like(k["yaw"])], axis=1)
        y_b = np.cross(z_b, x_c)
        y_b /= np.linalg.norm(y_b, axis=1, keepdims=True)
        x_b = np.cross(y_b, z_b)
        rot = np.stack([x_b, y_b, z_b], axis=2)  # columns: body axes in the world
        return geometry.canonical(Rotation.from_matrix(rot).as_quat())

    def state(self, t: np.ndarray) -> MotionState:
        k = self._kinematics(t)
        if self.preset.drag <= 0:
            q, w = euler_zyx((k["yaw"], k["dyaw"]), (k["pitch"], k["dpitch"]), (k["roll"], k["droll"]))
            return MotionState(k["t"], k["p"], k["v"], k["a"], q, w)
        # A multirotor accelerates by tilting its thrust (differential flatness): its attitude
        # follows from the acceleration, the rotor drag and the heading, so the accelerometer
        # reads about -drag v across the rotor plane (Leishman et al. 2014) -- the speed is in
        # the IMU data, as on a real MAV. The body rate is the central difference of the
        # attitude over +-h (h = 1e-4 s; error ~1e-9 rad/s, far below any IMU's noise).
        h = 1e-4
        q = self._thrust_attitude(k)
        q_minus = self._thrust_attitude(self._kinematics(k["t"] - h))
        q_plus = self._thrust_attitude(self._kinematics(k["t"] + h))
        step = geometry.mul(geometry.conj(q_minus), q_plus)
        step = np.where(step[:, 3:4] < 0, -step, step)
        w = Rotation.from_quat(step).as_rotvec() / (2 * h)
        return MotionState(k["t"], k["p"], k["v"], k["a"], q, w)


class TrajectoryMotion:
    """Motion through a given trajectory: cubic splines of positions and of sign-continuous
    quaternions (normalised after evaluation), on the trajectory's own clock shifted to start at 0.

    ``smoothing`` (None: interpolate exactly) is the ``lam`` of
    :func:`scipy.interpolate.make_smoothing_spline`, for noisy motion capture.
    """

    def __init__(self, t: np.ndarray, xyz: np.ndarray, q: np.ndarray, smoothing: float | None = None) -> None:
        t = np.asarray(t, dtype=float)
        if len(t) < 4:
            raise ValueError("a trajectory needs at least 4 poses to drive the generator")
        q = geometry.normalize(np.asarray(q, dtype=float))
        flips = np.cumsum(np.concatenate([[0], (np.sum(q[1:] * q[:-1], axis=1) < 0).astype(int)])) % 2
        q = np.where(flips[:, None] == 1, -q, q)
        if smoothing is None:
            pos, rot = CubicSpline(t, xyz), CubicSpline(t, q)
        else:
            from scipy.interpolate import make_smoothing_spline

            pos = make_smoothing_spline(t, np.asarray(xyz, float), lam=smoothing)
            rot = make_smoothing_spline(t, q, lam=smoothing)
        self._pos = (pos, pos.derivative(1), pos.derivative(2))
        self._rot = (rot, rot.derivative(1))
        self.span: tuple[float, float] = (float(t[0]), float(t[-1]))

    @classmethod
    def from_trajectory(cls, traj: Trajectory, smoothing: float | None = None) -> TrajectoryMotion:
        """From a :class:`vibench.trajectory.Trajectory`; its clock is shifted to start at 0."""
        if traj.t_ns is not None:
            t = (traj.t_ns - traj.t_ns[0]) / 1e9
        else:
            t = traj.t - traj.t[0]
        return cls(t, traj.xyz, traj.q, smoothing)

    def state(self, t: np.ndarray) -> MotionState:
        t = np.asarray(t, dtype=float)
        p, v, a = (f(t) for f in self._pos)
        u, du = (f(t) for f in self._rot)
        norm = np.linalg.norm(u, axis=1, keepdims=True)
        q = u / norm
        dq = (du - q * np.sum(q * du, axis=1, keepdims=True)) / norm
        w = 2.0 * geometry.mul(geometry.conj(q), dq)[:, :3]
        return MotionState(t, p, v, a, geometry.canonical(q), w)


class LinearMotion:
    """Constant velocity ``v`` from ``p0`` at a fixed orientation ``q`` (xyzw); ``v = 0``: at rest."""

    span: tuple[float, float] | None = None

    def __init__(self, p0: np.ndarray, v: np.ndarray | None = None, q: np.ndarray | None = None) -> None:
        self.p0 = np.asarray(p0, dtype=float)
        self.v = np.zeros(3) if v is None else np.asarray(v, dtype=float)
        self.q = np.array([0.0, 0.0, 0.0, 1.0]) if q is None else geometry.normalize(q)

    def state(self, t: np.ndarray) -> MotionState:
        t = np.asarray(t, dtype=float)
        n = len(t)
        return MotionState(
            t,
            self.p0 + t[:, None] * self.v,
            np.tile(self.v, (n, 1)),
            np.zeros((n, 3)),
            np.tile(self.q, (n, 1)),
            np.zeros((n, 3)),
        )
