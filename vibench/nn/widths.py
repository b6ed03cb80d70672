"""The encoders' width multiplier (option ``width``): MobileNet's channel multiplier, applied to
every convolution of an encoder (and the IMU encoder's LSTMs); 1 is the paper's network. Kept
free of torch so that settings are checked before any model is built."""

from __future__ import annotations

from vibench.errors import VibenchError

#: the widest multiplier accepted (4x the paper's channels is already ~16x its parameters)
MAX_WIDTH = 4.0


def check_width(width: object) -> float:
    """A width multiplier in (0, MAX_WIDTH]; an error naming the option otherwise."""
    if isinstance(width, bool) or not isinstance(width, (int, float)) or not 0.0 < width <= MAX_WIDTH:
        raise VibenchError(
            f"option `width` must be a number in (0, {MAX_WIDTH:g}] (1: the paper's network), got {width!r}"
        )
    return float(width)


def scaled(channels: int, width: float) -> int:
    """``channels`` times the width multiplier, rounded, at least 1."""
    return max(1, round(channels * width))
