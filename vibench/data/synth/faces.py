"""The textures of the scene's faces: walls (bands, posters, strokes), floor, ceiling and crates,
drawn at the density their distance from the camera needs."""

from __future__ import annotations

import cv2
import numpy as np

from vibench.data.synth.textures import (
    BANDS,
    MAX_DRAW_DENSITY,
    Canvas,
    Color,
    contrasting,
    fill_base,
    finish,
    hsv,
    poster,
    strokes,
)


def wall(
    rng: np.random.Generator,
    width_m: float,
    height_m: float,
    density: float,
    hue: float,
    value: float,
    shading: float,
) -> np.ndarray:
    """A wall: tinted base, repetitive lower band, posters with a bare stretch, spray strokes."""
    cv = Canvas.blank(width_m, height_m, draw_density(density))
    base = hsv(hue, rng.uniform(0.25, 0.55), value)
    fill_base(rng, cv, base, gradient=0.35, cloud=0.15, cloud_m=rng.uniform(1.5, 3.0))
    band_h = rng.uniform(0.7, 1.2)
    band = BANDS[int(rng.integers(0, len(BANDS)))]
    band(
        rng, cv, height_m - band_h, height_m, hsv(hue + rng.uniform(-0.1, 0.1), 0.5, 0.3 + 0.5 * rng.random())
    )
    cv.rect(0.0, height_m - band_h - 0.06, width_m, height_m - band_h, hsv(hue, 0.2, 0.15), -1)
    # posters along the wall, leaving one bare stretch (texture-poor region)
    bare_w = rng.uniform(0.2, 0.35) * width_m
    bare_a = rng.uniform(0.0, width_m - bare_w)
    a = rng.uniform(0.1, 0.6)
    top_lim, bottom_lim = 0.3, height_m - band_h - 0.25
    while a < width_m - 0.5:
        pw = rng.uniform(0.6, 1.8)
        if a + pw > width_m - 0.1:
            break
        if not (a + pw < bare_a or a > bare_a + bare_w):
            a = bare_a + bare_w + rng.uniform(0.1, 0.4)
            continue
        zone = bottom_lim - top_lim
        if zone > 1.6 and rng.random() < 0.4:  # two smaller posters, one above the other
            ph = rng.uniform(0.5, zone / 2 - 0.15)
            b = rng.uniform(top_lim, top_lim + zone / 2 - ph)
            poster(rng, cv, a, b, a + pw, b + ph)
            b = rng.uniform(top_lim + zone / 2, bottom_lim - ph)
            poster(rng, cv, a, b, a + pw, b + ph)
        elif zone > 0.4:
            ph = min(rng.uniform(0.6, 1.8), zone)
            b = rng.uniform(top_lim, bottom_lim - ph)
            poster(rng, cv, a, b, a + pw, b + ph)
        a += pw + rng.uniform(0.1, 0.7)
    strokes(rng, cv, int(rng.integers(1, 4)), (0.0, 0.2, width_m, height_m - 0.2))
    return _reduce(finish(rng, cv, grain=0.06, shading=shading), density)


def floor(rng: np.random.Generator, width_m: float, height_m: float, density: float) -> np.ndarray:
    """A tiled hall floor with painted lanes, hatched zones, painted numbers and stains."""
    cv = Canvas.blank(width_m, height_m, draw_density(density))
    fill_base(rng, cv, hsv(rng.random(), 0.1, 0.45), gradient=0.2, cloud=0.2, cloud_m=1.5)
    tile = rng.uniform(0.5, 0.8)
    tints = rng.uniform(0.9, 1.1, (int(height_m / tile) + 2, int(width_m / tile) + 2)).astype(np.float32)
    base = cv.img.astype(np.float32)

    def tiled(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        i, j = np.floor(b / tile).astype(int), np.floor(a / tile).astype(int)
        grout = (((a % tile) < 0.025) | ((b % tile) < 0.025)).astype(np.float32)
        f = tints[i, j] * (1.0 - 0.45 * grout)
        return base[: f.shape[0], : f.shape[1]] / 255.0 * f[..., None]

    cv.paint(0.0, 0.0, width_m, height_m, tiled)
    for _ in range(int(rng.integers(2, 4))):  # painted lanes
        col = hsv(rng.choice([0.14, 0.0, 0.6]), 0.8, 0.85) if rng.random() < 0.7 else (0.9, 0.9, 0.9)
        if rng.random() < 0.5:
            x = rng.uniform(0.5, width_m - 0.5)
            cv.rect(x, 0.0, x + 0.1, height_m, col)
        else:
            y = rng.uniform(0.5, height_m - 0.5)
            cv.rect(0.0, y, width_m, y + 0.1, col)
    for _ in range(int(rng.integers(1, 3))):  # hatched zones
        w, h = rng.uniform(1.0, 2.5), rng.uniform(1.0, 2.5)
        x, y = rng.uniform(0, width_m - w), rng.uniform(0, height_m - h)
        col = hsv(0.13, 0.9, 0.85)
        cv.rect(x, y, x + w, y + h, col, 0.08)
        for k in np.arange(0.0, w + h, 0.3):
            p0 = np.array([x + min(k, w), y + max(0.0, k - w)])
            p1 = np.array([x + max(0.0, k - h), y + min(k, h)])
            cv.polyline(np.stack([p0, p1]), col, 0.06)
    for _ in range(int(rng.integers(2, 5))):  # painted numbers
        s = rng.uniform(0.6, 1.2)
        x, y = rng.uniform(0, width_m - s), rng.uniform(0, height_m - s)
        cv.text(str(int(rng.integers(1, 100))), x, y, x + s, y + s, (0.92, 0.92, 0.9))
    for _ in range(int(rng.integers(3, 8))):  # stains
        cv.ellipse(
            rng.uniform(0, width_m),
            rng.uniform(0, height_m),
            rng.uniform(0.1, 0.5),
            rng.uniform(0.1, 0.4),
            rng.uniform(0, 180),
            hsv(0.08, 0.4, 0.2),
        )
    return _reduce(finish(rng, cv, grain=0.08, shading=0.85), density)


def ceiling(rng: np.random.Generator, width_m: float, height_m: float, density: float) -> np.ndarray:
    """A mostly plain ceiling with beams and a regular grid of light panels (repetitive)."""
    cv = Canvas.blank(width_m, height_m, draw_density(density))
    fill_base(rng, cv, hsv(rng.random(), 0.05, 0.75), gradient=0.3, cloud=0.06, cloud_m=3.0)
    beam = rng.uniform(2.0, 3.0)
    for x in np.arange(beam / 2, width_m, beam):
        cv.rect(x - 0.12, 0.0, x + 0.12, height_m, hsv(0.6, 0.1, 0.45))
    pitch_a, pitch_b = rng.uniform(1.5, 2.5), rng.uniform(1.5, 2.5)
    for a in np.arange(pitch_a / 2 + 0.5, width_m - 0.5, pitch_a):
        for b in np.arange(pitch_b / 2, height_m - 0.3, pitch_b):
            cv.rect(a - 0.5, b - 0.2, a + 0.5, b + 0.2, (1.0, 1.0, 0.97))
            cv.rect(a - 0.5, b - 0.2, a + 0.5, b + 0.2, (0.5, 0.5, 0.5), 0.03)
    return _reduce(finish(rng, cv, grain=0.03, shading=1.0), density)


def crate(
    rng: np.random.Generator, width_m: float, height_m: float, density: float, color: Color, label: str
) -> np.ndarray:
    """A face of an obstacle: planks or metal panels, a frame and a stencilled label."""
    cv = Canvas.blank(width_m, height_m, draw_density(density))
    fill_base(rng, cv, color, gradient=0.2, cloud=0.1, cloud_m=0.8)
    c = np.asarray(color, np.float32)
    if rng.random() < 0.5:  # planks with grain
        plank = rng.uniform(0.12, 0.25)
        freq = rng.uniform(8, 20)

        def fn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            row = np.floor(b / plank)
            grain = 0.12 * np.sin(freq * a + 3.0 * np.sin(row * 1.7 + 2 * b)) * np.ones_like(b)
            seam = ((b % plank) < 0.015).astype(np.float32)
            return c * (1.0 + grain - 0.5 * seam)[..., None]
    else:  # metal panels with vents
        period = rng.uniform(0.05, 0.1)

        def fn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            vent = (
                (b > 0.1)
                & (b < 0.1 + 6 * period)
                & ((b % period) < period / 2)
                & (a > 0.1)
                & (a < width_m - 0.1)
            ).astype(np.float32)
            return c * (1.0 - 0.5 * vent + 0.05 * np.cos(a * 3))[..., None]

    cv.paint(0.0, 0.0, width_m, height_m, fn)
    cv.rect(0.0, 0.0, width_m, height_m, hsv(0.1, 0.3, 0.15), 0.05)
    s = 0.6 * min(width_m, height_m)
    cv.text(
        label,
        (width_m - s) / 2,
        (height_m - s) / 2,
        (width_m + s) / 2,
        (height_m + s) / 2,
        contrasting(rng, color),
        cv2.FONT_HERSHEY_DUPLEX,
    )
    return _reduce(finish(rng, cv, grain=0.06, shading=rng.uniform(0.8, 1.1)), density)


def draw_density(density: float) -> float:
    """Density textures are drawn at before being reduced to ``density`` (supersampling)."""
    return max(density, min(2.0 * density, MAX_DRAW_DENSITY))


def _reduce(img: np.ndarray, density: float) -> np.ndarray:
    """Area-average the float image drawn at :func:`draw_density` down to ``density``."""
    factor = draw_density(density) / density
    if factor == 1.0:
        return img
    h = max(2, round(img.shape[0] / factor))
    w = max(2, round(img.shape[1] / factor))
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
