"""Driving a sequence back and forth along a bounded motion (a trajectory file) for as long as it
lasts: :class:`BackAndForth`, the recipe's ``back_and_forth``."""

from __future__ import annotations

import numpy as np

from vibench.data.synth.motion import Motion, MotionState


class BackAndForth:
    """A bounded motion driven back and forth along its span for as long as a sequence needs:
    forward to the end, back to the start, forward again. Each turn takes ``turn_s`` seconds, the
    clock's rate going from 1 to -1 along a half sine, so the body slows to rest and turns with a
    continuous acceleration: a turn adds at most ``pi |v| / turn_s``, ``|v|`` the speed near the
    file's ends (small where a trajectory starts and ends near rest, as EuRoC's do). ``start_s`` is
    where on this clock the sequence starts (sequences along one file then differ), ``length_s``
    how long the motion must last. Positions, velocities and accelerations follow the chain rule
    through the clock map, so the IMU the generator derives stays consistent with the poses.
    """

    def __init__(self, inner: Motion, length_s: float, start_s: float = 0.0, turn_s: float = 1.0) -> None:
        if inner.span is None:
            raise ValueError("back-and-forth needs a motion with a bounded span")
        self._lo, self._hi = (float(x) for x in inner.span)
        if self._hi - self._lo <= 2 * turn_s:
            raise ValueError(
                f"a trajectory of {self._hi - self._lo:.1f} s is too short to turn within {turn_s} s"
            )
        self.inner, self.turn_s, self.start_s = inner, float(turn_s), float(start_s)
        self.span: tuple[float, float] = (0.0, float(length_s))

    def clock(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(inner time, its first and second derivative) at times ``t``: a triangle wave of slope
        +-1 between the span's ends whose corners turn over ``turn_s`` seconds, the rate following
        a half sine from 1 to -1 (so the second derivative, and with it the acceleration, stays
        continuous; the turn comes within 0.18 ``turn_s`` of the file's end)."""
        h = self.turn_s / 2
        leg = self._hi - self._lo
        u = np.mod(np.asarray(t, dtype=float) + self.start_s, 2 * leg)
        forward = u < leg
        phi = self._lo + np.where(forward, u, 2 * leg - u)
        dphi = np.where(forward, 1.0, -1.0)
        ddphi = np.zeros_like(u)
        k = np.pi / (2 * h)
        d = u - leg  # the high corner (the file's end)
        high = np.abs(d) < h
        phi = np.where(high, self._hi - h + np.cos(k * d) / k, phi)
        dphi = np.where(high, -np.sin(k * d), dphi)
        ddphi = np.where(high, -k * np.cos(k * d), ddphi)
        d = np.where(u < leg, u, u - 2 * leg)  # the low corner (the file's start)
        low = np.abs(d) < h
        phi = np.where(low, self._lo + h - np.cos(k * d) / k, phi)
        dphi = np.where(low, np.sin(k * d), dphi)
        ddphi = np.where(low, k * np.cos(k * d), ddphi)
        return phi, dphi, ddphi

    def state(self, t: np.ndarray) -> MotionState:
        t = np.asarray(t, dtype=float)
        phi, dphi, ddphi = self.clock(t)
        s = self.inner.state(phi)
        return MotionState(
            t,
            s.p,
            s.v * dphi[:, None],
            s.a * (dphi * dphi)[:, None] + s.v * ddphi[:, None],
            s.q,
            s.w * dphi[:, None],
        )
