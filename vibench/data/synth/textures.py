"""Procedural textures of the synthetic hall: walls, floor, ceiling and crates.

Every texture is drawn in metric face coordinates (``a`` metres to the right, ``b`` metres down
from the face's top-left corner, as a viewer in front of the face sees it) and rasterised at a
density given in texels per metre. All random choices are drawn in metres from the face's own
generator, so one seed gives the same picture at every density; only the level of detail changes.
Coarse textures (small images) are drawn at up to twice the requested density and reduced with
area averaging, which pre-filters fine patterns (no moire in 64x64 renders); fine ones (large
images) are drawn directly, where aliasing no longer shows.

What the textures are designed for (the challenges absolute pose regression papers discuss):

- *Distinctive* large-scale content: each wall has its own hue and brightness, a brightness
  gradient, posters (graffiti-like colour blobs, checkerboards at various scales, stripes, rings,
  big letters and numbered-tile grids) and spray strokes, so one image tells where it was taken.
- *Repetitive* regions: a brick, panel or diamond band along the lower wall, floor tiles, a grid of
  ceiling lights -- locally ambiguous, disambiguated only by context.
- *Texture-poor* regions: a stretch of every wall is left bare (only a smooth gradient and faint
  grain), and the ceiling is mostly plain.
- Faint multi-scale grain everywhere, so that no region is exactly flat (optical flow has
  something to track), but no region is pure noise either.
"""

from __future__ import annotations

import colorsys
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

MAX_DRAW_DENSITY = 96.0  # texels per metre; finer textures are drawn directly, not supersampled
_FONTS = (cv2.FONT_HERSHEY_SIMPLEX, cv2.FONT_HERSHEY_DUPLEX, cv2.FONT_HERSHEY_TRIPLEX)
_GLYPHS = "ABCDEFGHJKLMNPRSTUVWXYZ0123456789"

Color = tuple[float, float, float]  # RGB in [0, 1]


def hsv(h: float, s: float, v: float) -> Color:
    """An RGB colour in [0, 1] from hue (turns), saturation and value."""
    r, g, b = colorsys.hsv_to_rgb(h % 1.0, float(np.clip(s, 0, 1)), float(np.clip(v, 0, 1)))
    return (r, g, b)


def _c8(color: Color) -> tuple[int, int, int]:
    return tuple(round(255 * float(np.clip(c, 0.0, 1.0))) for c in color)  # type: ignore[return-value]


def _luma(color: Color) -> float:
    return 0.299 * color[0] + 0.587 * color[1] + 0.114 * color[2]


def contrasting(rng: np.random.Generator, color: Color) -> Color:
    """A random colour whose brightness differs clearly from ``color``."""
    v = 0.15 + 0.1 * rng.random() if _luma(color) > 0.5 else 0.8 + 0.2 * rng.random()
    return hsv(rng.random(), 0.3 + 0.6 * rng.random(), v)


@dataclass
class Canvas:
    """An RGB uint8 image of a face ``width_m`` x ``height_m`` at ``density`` texels per metre."""

    img: np.ndarray
    density: float
    width_m: float
    height_m: float

    @classmethod
    def blank(cls, width_m: float, height_m: float, density: float) -> Canvas:
        w = max(2, round(width_m * density))
        h = max(2, round(height_m * density))
        return cls(np.zeros((h, w, 3), np.uint8), density, width_m, height_m)

    @property
    def shape(self) -> tuple[int, int]:
        return self.img.shape[0], self.img.shape[1]

    def px(self, metres: float) -> int:
        return round(metres * self.density)

    def pt(self, a: float, b: float) -> tuple[int, int]:
        return self.px(a), self.px(b)

    def coords(self, a0: float, b0: float, a1: float, b1: float) -> tuple[np.ndarray, np.ndarray]:
        """Metric coordinates (a, b) of the texel centres of a region, as broadcastable grids."""
        x0, y0, x1, y1 = self.px(a0), self.px(b0), self.px(a1), self.px(b1)
        a = (np.arange(x0, x1, dtype=np.float32) + 0.5) / self.density
        b = (np.arange(y0, y1, dtype=np.float32) + 0.5) / self.density
        return a[None, :], b[:, None]

    def region(self, a0: float, b0: float, a1: float, b1: float) -> np.ndarray:
        x0, y0, x1, y1 = self.px(a0), self.px(b0), self.px(a1), self.px(b1)
        return self.img[max(y0, 0) : max(y1, 0), max(x0, 0) : max(x1, 0)]

    def rect(self, a0: float, b0: float, a1: float, b1: float, color: Color, thick_m: float = -1) -> None:
        t = -1 if thick_m < 0 else max(1, self.px(thick_m))
        cv2.rectangle(self.img, self.pt(a0, b0), self.pt(a1, b1), _c8(color), t, cv2.LINE_AA)

    def ellipse(
        self, a: float, b: float, ra: float, rb: float, angle_deg: float, color: Color, thick_m: float = -1
    ) -> None:
        t = -1 if thick_m < 0 else max(1, self.px(thick_m))
        axes = (max(1, self.px(ra)), max(1, self.px(rb)))
        cv2.ellipse(self.img, self.pt(a, b), axes, angle_deg, 0, 360, _c8(color), t, cv2.LINE_AA)

    def polyline(self, pts_m: np.ndarray, color: Color, thick_m: float) -> None:
        pts = np.round(np.asarray(pts_m) * self.density).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(self.img, [pts], False, _c8(color), max(1, self.px(thick_m)), cv2.LINE_AA)

    def text(
        self,
        text: str,
        a0: float,
        b0: float,
        a1: float,
        b1: float,
        color: Color,
        font: int = cv2.FONT_HERSHEY_SIMPLEX,
    ) -> None:
        """``text`` centred in the box, as large as fits."""
        box_w, box_h = self.px(a1 - a0), self.px(b1 - b0)
        (tw, th), base = cv2.getTextSize(text, font, 1.0, 1)
        scale = 0.85 * min(box_w / max(tw, 1), box_h / max(th + base, 1))
        thick = max(1, round(scale * 2.2))
        (tw, th), base = cv2.getTextSize(text, font, scale, thick)
        org = (self.px(a0) + (box_w - tw) // 2, self.px(b0) + (box_h + th) // 2)
        cv2.putText(self.img, text, org, font, scale, _c8(color), thick, cv2.LINE_AA)

    def paint(
        self, a0: float, b0: float, a1: float, b1: float, fn: Callable[[np.ndarray, np.ndarray], np.ndarray]
    ) -> None:
        """Fill a region with ``fn(a, b) -> (h, w, 3)`` float RGB in [0, 1] (metric coordinates)."""
        reg = self.region(a0, b0, a1, b1)
        if reg.size == 0:
            return
        a, b = self.coords(a0, b0, a1, b1)
        a, b = a[:, : reg.shape[1]], b[: reg.shape[0]]
        reg[...] = np.clip(fn(a, b) * 255.0 + 0.5, 0, 255).astype(np.uint8)


def value_noise(rng: np.random.Generator, canvas: Canvas, cell_m: float) -> np.ndarray:
    """Smooth noise ``(h, w)`` float32 with unit-ish amplitude and feature size ``cell_m``.

    The random grid is drawn per metric cell, so the pattern does not depend on the density.
    """
    gh = int(np.ceil(canvas.height_m / cell_m)) + 3
    gw = int(np.ceil(canvas.width_m / cell_m)) + 3
    grid = rng.standard_normal((gh, gw)).astype(np.float32)
    size = (max(1, round(gw * cell_m * canvas.density)), max(1, round(gh * cell_m * canvas.density)))
    big = cv2.resize(grid, size, interpolation=cv2.INTER_CUBIC)
    h, w = canvas.shape
    big = np.pad(big, ((0, max(0, h - big.shape[0])), (0, max(0, w - big.shape[1]))), mode="edge")
    return big[:h, :w] * np.float32(0.5)


def fill_base(
    rng: np.random.Generator,
    canvas: Canvas,
    color: Color,
    gradient: float = 0.25,
    cloud: float = 0.12,
    cloud_m: float = 2.0,
) -> None:
    """Base colour with a linear brightness gradient and large soft clouds."""
    h, w = canvas.shape
    ang = rng.uniform(0, 2 * np.pi)
    a = (np.arange(w, dtype=np.float32) + 0.5) / canvas.density / max(canvas.width_m, 1e-6) - 0.5
    b = (np.arange(h, dtype=np.float32) + 0.5) / canvas.density / max(canvas.height_m, 1e-6) - 0.5
    ramp = np.cos(ang) * a[None, :] + np.sin(ang) * b[:, None]
    shade = 1.0 + gradient * ramp + cloud * value_noise(rng, canvas, cloud_m)
    hue_shift = 0.06 * value_noise(rng, canvas, cloud_m * 1.5)
    base = np.asarray(color, np.float32)
    img = base[None, None, :] * shade[..., None]
    img += hue_shift[..., None] * np.asarray([1.0, -0.5, -0.5], np.float32)
    canvas.img[...] = np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)


def finish(rng: np.random.Generator, canvas: Canvas, grain: float = 0.05, shading: float = 1.0) -> np.ndarray:
    """Multiply faint two-scale grain and the face's shading; returns float32 RGB in [0, 1]."""
    img = canvas.img.astype(np.float32) / 255.0
    g = 1.0 + grain * (value_noise(rng, canvas, 0.12) + 0.5 * value_noise(rng, canvas, 0.04))
    return np.clip(img * (shading * g)[..., None], 0.0, 1.0)


# ----------------------------------------------------------------------------- posters


def _poster_blobs(
    rng: np.random.Generator, cv: Canvas, a0: float, b0: float, a1: float, b1: float, bg: Color
) -> None:
    cv.rect(a0, b0, a1, b1, bg)
    w, h = a1 - a0, b1 - b0
    for _ in range(int(rng.integers(5, 12))):
        col = hsv(rng.random(), 0.5 + 0.5 * rng.random(), 0.2 + 0.8 * rng.random())
        cv.ellipse(
            a0 + w * rng.uniform(0.1, 0.9),
            b0 + h * rng.uniform(0.1, 0.9),
            w * rng.uniform(0.05, 0.3),
            h * rng.uniform(0.05, 0.3),
            rng.uniform(0, 180),
            col,
        )


def _poster_checker(
    rng: np.random.Generator, cv: Canvas, a0: float, b0: float, a1: float, b1: float, bg: Color
) -> None:
    c1 = np.asarray(bg, np.float32)
    c2 = np.asarray(contrasting(rng, bg), np.float32)
    cell = min(a1 - a0, b1 - b0) / float(rng.integers(3, 10))

    def fn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        odd = ((np.floor((a - a0) / cell) + np.floor((b - b0) / cell)) % 2)[..., None]
        return c1 * (1 - odd) + c2 * odd

    cv.paint(a0, b0, a1, b1, fn)


def _poster_stripes(
    rng: np.random.Generator, cv: Canvas, a0: float, b0: float, a1: float, b1: float, bg: Color
) -> None:
    c1 = np.asarray(bg, np.float32)
    c2 = np.asarray(contrasting(rng, bg), np.float32)
    ang = rng.uniform(0, np.pi)
    period = rng.uniform(0.08, 0.4)
    duty = rng.uniform(0.3, 0.7)

    def fn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        phase = ((np.cos(ang) * a + np.sin(ang) * b) / period) % 1.0
        on = (phase < duty).astype(np.float32)[..., None]
        return c1 * (1 - on) + c2 * on

    cv.paint(a0, b0, a1, b1, fn)


def _poster_rings(
    rng: np.random.Generator, cv: Canvas, a0: float, b0: float, a1: float, b1: float, bg: Color
) -> None:
    c1 = np.asarray(bg, np.float32)
    c2 = np.asarray(contrasting(rng, bg), np.float32)
    ca, cb = rng.uniform(a0, a1), rng.uniform(b0, b1)
    step = rng.uniform(0.06, 0.2)

    def fn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        on = ((np.hypot(a - ca, b - cb) / step) % 1.0 < 0.4).astype(np.float32)[..., None]
        return c1 * (1 - on) + c2 * on

    cv.paint(a0, b0, a1, b1, fn)


def _poster_label(
    rng: np.random.Generator, cv: Canvas, a0: float, b0: float, a1: float, b1: float, bg: Color
) -> None:
    cv.rect(a0, b0, a1, b1, bg)
    n = int(rng.integers(1, 4))
    text = "".join(_GLYPHS[int(i)] for i in rng.integers(0, len(_GLYPHS), n))
    font = _FONTS[int(rng.integers(0, len(_FONTS)))]
    cv.text(text, a0, b0, a1, b1, contrasting(rng, bg), font)


def _poster_tiles(
    rng: np.random.Generator, cv: Canvas, a0: float, b0: float, a1: float, b1: float, bg: Color
) -> None:
    """A grid of numbered tiles (each number appears once in the whole hall, almost surely)."""
    nx, ny = int(rng.integers(2, 4)), int(rng.integers(2, 4))
    w, h = (a1 - a0) / nx, (b1 - b0) / ny
    start = int(rng.integers(10, 90))
    for j in range(ny):
        for i in range(nx):
            col = hsv(rng.random(), 0.4 + 0.5 * rng.random(), 0.3 + 0.6 * rng.random())
            x0, y0 = a0 + i * w, b0 + j * h
            cv.rect(x0, y0, x0 + w, y0 + h, col)
            cv.text(str(start + j * nx + i), x0, y0, x0 + w, y0 + h, contrasting(rng, col))


def _poster_gradient(
    rng: np.random.Generator, cv: Canvas, a0: float, b0: float, a1: float, b1: float, bg: Color
) -> None:
    c1 = np.asarray(bg, np.float32)
    c2 = np.asarray(contrasting(rng, bg), np.float32)
    ang = rng.uniform(0, 2 * np.pi)
    size = max(a1 - a0, b1 - b0)

    def fn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        s = (np.cos(ang) * (a - (a0 + a1) / 2) + np.sin(ang) * (b - (b0 + b1) / 2)) / size + 0.5
        s = np.clip(s, 0, 1)[..., None]
        return c1 * (1 - s) + c2 * s

    cv.paint(a0, b0, a1, b1, fn)


POSTERS = (
    _poster_blobs,
    _poster_checker,
    _poster_stripes,
    _poster_rings,
    _poster_label,
    _poster_tiles,
    _poster_gradient,
)


def poster(rng: np.random.Generator, cv: Canvas, a0: float, b0: float, a1: float, b1: float) -> None:
    """One framed poster of a random kind."""
    kind = POSTERS[int(rng.integers(0, len(POSTERS)))]
    bg = hsv(rng.random(), 0.2 + 0.7 * rng.random(), 0.25 + 0.7 * rng.random())
    kind(rng, cv, a0, b0, a1, b1, bg)
    frame = rng.uniform(0.02, 0.06)
    cv.rect(a0, b0, a1, b1, hsv(rng.random(), 0.3, 0.1 + 0.2 * rng.random()), frame)


def strokes(rng: np.random.Generator, cv: Canvas, n: int, region: tuple[float, float, float, float]) -> None:
    """Graffiti-like spray strokes: smooth random walks with round ends."""
    a0, b0, a1, b1 = region
    for _ in range(n):
        k = int(rng.integers(4, 9))
        heading = rng.uniform(0, 2 * np.pi)
        turns = np.cumsum(rng.normal(0, 0.7, k))
        step = rng.uniform(0.15, 0.4)
        start = np.array([rng.uniform(a0, a1), rng.uniform(b0, b1)])
        pts = start + np.cumsum(step * np.stack([np.cos(heading + turns), np.sin(heading + turns)], 1), 0)
        col = hsv(rng.random(), 0.7 + 0.3 * rng.random(), 0.3 + 0.7 * rng.random())
        cv.polyline(np.vstack([start, pts]), col, rng.uniform(0.04, 0.12))


# ----------------------------------------------------------------------------- repetitive bands


def _band_bricks(rng: np.random.Generator, cv: Canvas, top: float, bottom: float, color: Color) -> None:
    bw, bh = rng.uniform(0.4, 0.6), rng.uniform(0.15, 0.25)
    mortar = np.asarray(hsv(0.08, 0.1, 0.55 + 0.3 * rng.random()), np.float32)
    brick = np.asarray(color, np.float32)

    def fn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        row = np.floor((b - top) / bh)
        u = ((a / bw + 0.5 * (row % 2)) % 1.0) * bw
        v = (b - top) % bh
        on = ((u > 0.025) & (v > 0.025)).astype(np.float32)[..., None]
        return brick * on + mortar * (1 - on)

    cv.paint(0.0, top, cv.width_m, bottom, fn)


def _band_panels(rng: np.random.Generator, cv: Canvas, top: float, bottom: float, color: Color) -> None:
    period = rng.uniform(0.3, 0.6)
    c = np.asarray(color, np.float32)

    def fn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        u = (a % period) / period
        shade = 0.75 + 0.35 * np.abs(u - 0.5) * 2
        seam = (u < 0.06).astype(np.float32) * 0.5
        return (c * (shade - seam)[..., None]) * np.ones_like(b)[..., None]

    cv.paint(0.0, top, cv.width_m, bottom, fn)


def _band_diamonds(rng: np.random.Generator, cv: Canvas, top: float, bottom: float, color: Color) -> None:
    size = rng.uniform(0.25, 0.45)
    c1 = np.asarray(color, np.float32)
    c2 = np.asarray(contrasting(rng, color), np.float32)

    def fn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        u = (a / size) % 1.0 - 0.5
        v = ((b - top) / size) % 1.0 - 0.5
        on = ((np.abs(u) + np.abs(v)) < 0.35).astype(np.float32)[..., None]
        return c1 * (1 - on) + c2 * on

    cv.paint(0.0, top, cv.width_m, bottom, fn)


BANDS = (_band_bricks, _band_panels, _band_diamonds)
