"""Image corruptions for robustness studies (the paper's MMTM mask analysis), deterministic by seed.

Every corruption takes a uint8 image ``(H, W)`` or ``(H, W, C)`` and returns a new uint8 image of
the same shape; the input is never modified. It is applied to the resized image, as loaded for a
sample, so its strength is defined relative to the image size.

Severity: an integer level 1-5, or a float in ``[0, 1]``; level ``s`` means ``s / 5``
(1 -> 0.2, ..., 5 -> 1.0), and 0.0 leaves the image unchanged. In ``NAME[:SEVERITY]`` strings a
severity written with a decimal point (``blur:0.5``, ``blur:1.0``) is a float, one without
(``blur:3``) a level; the default is level 3.

=============== ==========================================================================
``salt_pepper`` a fraction ``0.25 * s`` of the pixels set to 0 or 255 (half each)
``blur``        Gaussian blur, sigma ``0.05 * s * min(H, W)`` pixels (reflected border)
``noise_blur``  ``blur`` then ``salt_pepper``, both at ``s`` (the paper's "noise and blur")
``occlusion``   full occlusion: the whole image covered by black with opacity ``s``
                (``s = 1``: all black)
``patch``       partial occlusion: a black rectangle of the image's aspect covering a fraction
                ``0.5 * s`` of its area, at a random position
``other_image`` the image replaced by a random other image of the same sequence, blended with
                weight ``s`` (``s = 1``: the other image; the paper's "random corresponding image")
=============== ==========================================================================

Randomness: :class:`Corruption` draws from ``numpy.random.default_rng([seed, key, part])`` where
``key`` identifies the image (the datasets pass the camera row), so a frame gets the same
corruption whichever sample, worker or epoch loads it, and levels of one seed are nested (a
stronger salt-and-pepper level adds pixels to a weaker one's).

``parse_corruption("blur:3")`` builds one; ``"blur:3+patch:2"`` chains several, applied left to
right (the paper's combinations).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from vibench.errors import UnknownNameError, VibenchError

Severity = int | float
DEFAULT_SEVERITY = 3
LEVELS = 5
SALT_PEPPER_MAX_FRACTION = 0.25
BLUR_MAX_SIGMA_FRACTION = 0.05
PATCH_MAX_AREA = 0.5


class ImagePool(Protocol):
    """The images ``other_image`` may draw from (an image store of the sequence)."""

    def __len__(self) -> int: ...

    def __getitem__(self, row: int) -> np.ndarray: ...


class ImageCorruption(Protocol):
    """What the datasets accept: a callable of a uint8 image, its key and the sequence's images."""

    def __call__(self, image: np.ndarray, *, key: int = 0, pool: ImagePool | None = None) -> np.ndarray: ...


class CorruptionFn(Protocol):
    def __call__(
        self,
        image: np.ndarray,
        severity: Severity = DEFAULT_SEVERITY,
        rng: np.random.Generator | int | None = None,
        *,
        pool: ImagePool | None = None,
        key: int | None = None,
    ) -> np.ndarray: ...


# ----------------------------------------------------------------------------- severity


def severity_level(severity: Severity) -> float:
    """The strength in ``[0, 1]`` of a level 1-5 (int) or a float in ``[0, 1]``."""
    if isinstance(severity, bool) or not isinstance(severity, int | float | np.integer | np.floating):
        raise VibenchError(
            f"corruption severity must be a level 1-{LEVELS} or a float in [0, 1], got {severity!r}"
        )
    if isinstance(severity, int | np.integer):
        if not 1 <= severity <= LEVELS:
            raise VibenchError(
                f"corruption severity level must be 1-{LEVELS}, got {severity} "
                "(write a float such as 0.5 for a strength in [0, 1])"
            )
        return int(severity) / LEVELS
    value = float(severity)
    if not (math.isfinite(value) and 0.0 <= value <= 1.0):
        raise VibenchError(
            f"corruption severity must be a float in [0, 1] or a level 1-{LEVELS}, got {severity}"
        )
    return value


def _rng(rng: np.random.Generator | int | None) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng or 0)


def _check(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim not in (2, 3):
        raise VibenchError(
            f"corruptions apply to uint8 images (H, W[, C]), got {image.dtype} array of shape {image.shape}"
        )
    return image


def _to_uint8(values: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(values), 0, 255).astype(np.uint8)


# ----------------------------------------------------------------------------- corruptions


def salt_pepper(
    image: np.ndarray,
    severity: Severity = DEFAULT_SEVERITY,
    rng: np.random.Generator | int | None = None,
    *,
    pool: ImagePool | None = None,
    key: int | None = None,
) -> np.ndarray:
    """Salt-and-pepper noise: ``0.25 * s`` of the pixels (all channels) set to 0 or 255."""
    image = _check(image)
    fraction = SALT_PEPPER_MAX_FRACTION * severity_level(severity)
    u = _rng(rng).random(image.shape[:2])
    out = image.copy()
    out[u < fraction / 2] = 0
    out[u > 1.0 - fraction / 2] = 255
    return out


def blur(
    image: np.ndarray,
    severity: Severity = DEFAULT_SEVERITY,
    rng: np.random.Generator | int | None = None,
    *,
    pool: ImagePool | None = None,
    key: int | None = None,
) -> np.ndarray:
    """Gaussian blur with sigma ``0.05 * s * min(H, W)`` pixels (deterministic; ``rng`` unused)."""
    import cv2

    image = _check(image)
    sigma = BLUR_MAX_SIGMA_FRACTION * severity_level(severity) * min(image.shape[:2])
    if sigma < 1e-3:
        return image.copy()
    out = cv2.GaussianBlur(image, (0, 0), sigmaX=sigma, sigmaY=sigma, borderType=cv2.BORDER_REFLECT_101)
    return out.reshape(image.shape)


def noise_blur(
    image: np.ndarray,
    severity: Severity = DEFAULT_SEVERITY,
    rng: np.random.Generator | int | None = None,
    *,
    pool: ImagePool | None = None,
    key: int | None = None,
) -> np.ndarray:
    """Blur, then salt-and-pepper noise, both at the same severity."""
    return salt_pepper(blur(image, severity), severity, rng)


def occlusion(
    image: np.ndarray,
    severity: Severity = DEFAULT_SEVERITY,
    rng: np.random.Generator | int | None = None,
    *,
    pool: ImagePool | None = None,
    key: int | None = None,
) -> np.ndarray:
    """Full occlusion: black over the whole image with opacity ``s`` (1: all black)."""
    image = _check(image)
    return _to_uint8(image.astype(np.float32) * (1.0 - severity_level(severity)))


def patch(
    image: np.ndarray,
    severity: Severity = DEFAULT_SEVERITY,
    rng: np.random.Generator | int | None = None,
    *,
    pool: ImagePool | None = None,
    key: int | None = None,
) -> np.ndarray:
    """Partial occlusion: a black rectangle covering ``0.5 * s`` of the area, at a random place."""
    image = _check(image)
    height, width = image.shape[:2]
    side = math.sqrt(PATCH_MAX_AREA * severity_level(severity))
    ph, pw = round(side * height), round(side * width)
    top, left = _rng(rng).random(2)
    y0, x0 = int(top * (height - ph)), int(left * (width - pw))
    out = image.copy()
    out[y0 : y0 + ph, x0 : x0 + pw] = 0
    return out


def other_image(
    image: np.ndarray,
    severity: Severity = DEFAULT_SEVERITY,
    rng: np.random.Generator | int | None = None,
    *,
    pool: ImagePool | None = None,
    key: int | None = None,
) -> np.ndarray:
    """A random other image of ``pool`` (not row ``key``), blended in with weight ``s``."""
    image = _check(image)
    if pool is None:
        raise VibenchError("corruption 'other_image' needs the sequence's images to draw from")
    n = len(pool)
    if n < 2:
        return image.copy()
    draw = int(_rng(rng).integers(n - 1))
    row = (int(key) + 1 + draw) % n if key is not None else draw
    other = np.asarray(pool[row]).reshape(image.shape)
    level = severity_level(severity)
    return _to_uint8((1.0 - level) * image.astype(np.float32) + level * other.astype(np.float32))


CORRUPTIONS: dict[str, CorruptionFn] = {
    "salt_pepper": salt_pepper,
    "blur": blur,
    "noise_blur": noise_blur,
    "occlusion": occlusion,
    "patch": patch,
    "other_image": other_image,
}


# ----------------------------------------------------------------------------- configured


@dataclass(frozen=True)
class Corruption:
    """One named corruption at a fixed severity and seed; call it on images."""

    name: str
    severity: Severity = DEFAULT_SEVERITY
    seed: int = 0

    def __post_init__(self) -> None:
        if self.name not in CORRUPTIONS:
            raise UnknownNameError("corruption", self.name, CORRUPTIONS)
        severity_level(self.severity)

    @property
    def level(self) -> float:
        return severity_level(self.severity)

    @property
    def spec(self) -> str:
        """The ``NAME:SEVERITY`` string this corruption parses from."""
        return f"{self.name}:{self.severity}"

    def __call__(
        self, image: np.ndarray, *, key: int = 0, pool: ImagePool | None = None, part: int = 0
    ) -> np.ndarray:
        rng = np.random.default_rng([self.seed, int(key), part])
        return CORRUPTIONS[self.name](image, self.severity, rng, pool=pool, key=key)


@dataclass(frozen=True)
class CorruptionChain:
    """Corruptions applied left to right (``blur:3+patch:2``)."""

    parts: tuple[Corruption, ...]

    @property
    def spec(self) -> str:
        return "+".join(c.spec for c in self.parts)

    def __call__(self, image: np.ndarray, *, key: int = 0, pool: ImagePool | None = None) -> np.ndarray:
        for i, corruption in enumerate(self.parts):
            image = corruption(image, key=key, pool=pool, part=i)
        return image


def _parse_severity(text: str, spec: str) -> Severity:
    try:
        value: Severity = float(text) if any(c in text for c in ".eE") else int(text)
    except ValueError:
        raise VibenchError(
            f"corruption '{spec}': severity '{text}' is not a level 1-{LEVELS} or a float in [0, 1]"
        ) from None
    try:
        severity_level(value)
    except VibenchError as exc:
        raise VibenchError(f"corruption '{spec}': {exc}") from None
    return value


def _parse_one(spec: str, seed: int) -> Corruption:
    name, sep, severity = spec.strip().partition(":")
    name = name.strip().lower().replace("-", "_")
    if not name:
        raise VibenchError(f"corruption '{spec}': missing name (expected NAME[:SEVERITY])")
    if name not in CORRUPTIONS:
        raise UnknownNameError("corruption", name, CORRUPTIONS)
    if sep and not severity.strip():
        raise VibenchError(f"corruption '{spec}': empty severity after ':'")
    value = _parse_severity(severity.strip(), spec) if sep else DEFAULT_SEVERITY
    return Corruption(name, value, seed)


#: the folder under a run's ``predictions/`` of a corrupted test split: ``corrupt-<slug>``
CORRUPT_PREFIX = "corrupt-"


def corruption_slug(text: str) -> str:
    """A corruption's name in file and folder names: ``blur:3+patch:2`` -> ``blur-3_patch-2``."""
    return text.replace(":", "-").replace("+", "_")


def corrupt_folder_name(text: str) -> str:
    """The folder under ``predictions/`` of the test split predicted under corruption ``text``."""
    return CORRUPT_PREFIX + corruption_slug(text)


def parse_corruption(text: str, *, seed: int = 0) -> Corruption | CorruptionChain:
    """``NAME[:SEVERITY]`` (or several joined by ``+``) as a corruption seeded by ``seed``."""
    parts = [p for p in text.split("+")]
    if not text.strip() or any(not p.strip() for p in parts):
        raise VibenchError(f"corruption '{text}': expected NAME[:SEVERITY][+NAME[:SEVERITY]...]")
    parsed = tuple(_parse_one(p, seed) for p in parts)
    return parsed[0] if len(parsed) == 1 else CorruptionChain(parsed)
