"""The synthetic hall: an axis-aligned room (walls, floor, ceiling) with a few box obstacles.

World frame: ``z`` up, gravity along ``-z``; the floor is the plane ``z = room_lo[2]``. Every
object (the room itself is object 0, the boxes follow) has six faces, numbered
``6 * object + 2 * axis + side`` with ``side = 0`` for the face at the object's lower bound along
``axis`` and ``1`` for the upper one. The renderer sees the room's faces from inside and the
boxes' faces from outside.

Each face carries a texture frame: a top-left ``origin``, a unit ``u`` axis (to the right as a
viewer in front of the face sees it) and a unit ``v`` axis (downwards), so texture text reads
correctly on the walls. Textures are procedural (:mod:`vibench.data.synth.textures`) and drawn at
whatever texel density the camera needs; :class:`Atlas` packs them into one image for
``cv2.remap``.

Scene layout is deterministic by seed. Boxes are placed by rejection sampling so that they stay
``clearance`` metres (horizontally) away from given keep-out points -- the route the camera flies,
so that no pass ever runs into an obstacle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from vibench.data.synth import faces, textures

ATLAS_PAD = 2  # replicated border texels around each face texture (bilinear lookups stay inside)
_MAX_SIDE = 32000  # cv2.remap refuses images with a side >= 32767


@dataclass(frozen=True)
class Box:
    """An axis-aligned box obstacle ``[lo, hi]`` (metres, world frame)."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Euclidean distance of ``points (N, 3)`` to the box (0 inside)."""
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        gap = np.maximum(np.maximum(lo - points, points - hi), 0.0)
        return np.linalg.norm(gap, axis=-1)


@dataclass(frozen=True)
class Surface:
    """One textured face and its texture frame."""

    index: int
    kind: str  # "wall" | "floor" | "ceiling" | "box"
    origin: np.ndarray  # (3,) top-left corner
    u: np.ndarray  # (3,) unit, to the right
    v: np.ndarray  # (3,) unit, downwards
    width_m: float
    height_m: float


@dataclass
class Scene:
    """Room bounds, obstacles and the seed of their textures."""

    seed: int
    room_lo: np.ndarray
    room_hi: np.ndarray
    boxes: list[Box] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.room_lo = np.asarray(self.room_lo, dtype=float)
        self.room_hi = np.asarray(self.room_hi, dtype=float)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` of every object, ``(O, 3)`` each; object 0 is the room."""
        lo = np.vstack([self.room_lo] + [np.asarray(b.lo, float) for b in self.boxes])
        hi = np.vstack([self.room_hi] + [np.asarray(b.hi, float) for b in self.boxes])
        return lo, hi

    @property
    def surfaces(self) -> list[Surface]:
        lo, hi = self.bounds
        out = []
        for obj in range(len(lo)):
            for axis in range(3):
                for side in range(2):
                    out.append(_surface(obj, axis, side, lo[obj], hi[obj]))
        return out

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance of ``points (N, 3)`` to the nearest wall, floor, ceiling or box (negative outside
        the room)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        d = np.minimum(points - self.room_lo, self.room_hi - points).min(axis=1)
        for box in self.boxes:
            d = np.minimum(d, box.distance(points))
        return d

    def textures(self, density: float) -> list[np.ndarray]:
        """Float32 RGB textures ``(h, w, 3)`` of every surface at ``density`` texels per metre."""
        surfaces = self.surfaces
        children = np.random.SeedSequence([self.seed, 0x7E47]).spawn(len(surfaces) + 1)
        style = np.random.default_rng(children[0])
        n_walls = 4
        hues = (style.random() + np.arange(n_walls) / n_walls) % 1.0
        values = np.array([0.42, 0.58, 0.72, 0.88])
        style.shuffle(hues)
        style.shuffle(values)
        box_hues = style.random(len(self.boxes))
        out: list[np.ndarray] = []
        wall_no = 0
        for surf, seq in zip(surfaces, children[1:], strict=False):
            rng = np.random.default_rng(seq)
            if surf.kind == "wall":
                out.append(
                    faces.wall(
                        rng,
                        surf.width_m,
                        surf.height_m,
                        density,
                        hues[wall_no],
                        values[wall_no],
                        rng.uniform(0.85, 1.05),
                    )
                )
                wall_no += 1
            elif surf.kind == "floor":
                out.append(faces.floor(rng, surf.width_m, surf.height_m, density))
            elif surf.kind == "ceiling":
                out.append(faces.ceiling(rng, surf.width_m, surf.height_m, density))
            else:
                b = surf.index // 6 - 1
                color = textures.hsv(box_hues[b], 0.5, 0.45 + 0.4 * ((b * 0.37) % 1.0))
                label = f"{chr(ord('A') + b % 26)}{surf.index % 6 + 1}"
                out.append(faces.crate(rng, surf.width_m, surf.height_m, density, color, label))
        return out


def _surface(obj: int, axis: int, side: int, lo: np.ndarray, hi: np.ndarray) -> Surface:
    """Texture frame of one face: ``n`` points towards the viewer (into the room for the room)."""
    e = np.eye(3)
    outward = e[axis] if side == 1 else -e[axis]
    n = -outward if obj == 0 else outward
    if axis < 2:
        v = -e[2]
        u = np.cross(-n, e[2])
    else:
        u = e[0].copy()
        v = -e[1] if n[2] > 0 else e[1].copy()
    origin = np.where(np.arange(3) == axis, hi if side else lo, 0.0)
    for j in range(3):
        if j != axis:
            origin[j] = lo[j] if (u[j] + v[j]) > 0 else hi[j]
    ju, jv = int(np.argmax(np.abs(u))), int(np.argmax(np.abs(v)))
    if obj == 0:
        kind = "wall" if axis < 2 else ("floor" if side == 0 else "ceiling")
    else:
        kind = "box"
    return Surface(
        6 * obj + 2 * axis + side, kind, origin, u, v, float(hi[ju] - lo[ju]), float(hi[jv] - lo[jv])
    )


def build_scene(
    seed: int,
    room_lo: np.ndarray,
    room_hi: np.ndarray,
    *,
    keep_out: np.ndarray | None = None,
    clearance: float = 1.0,
    n_boxes: int = 5,
    attempts: int = 400,
) -> Scene:
    """A room with up to ``n_boxes`` boxes standing on the floor, none within ``clearance`` metres
    (horizontally) of any ``keep_out`` point ``(N, 2 or 3)``, none overlapping another. Half of
    them are tried near the middle of the room first (the island a loop route goes around)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xB0C5]))
    lo, hi = np.asarray(room_lo, float), np.asarray(room_hi, float)
    pts = None if keep_out is None or len(keep_out) == 0 else np.asarray(keep_out, float)[:, :2]
    boxes: list[Box] = []
    for _ in range(attempts):
        if len(boxes) >= n_boxes:
            break
        size = np.array(
            [rng.uniform(0.5, 1.6), rng.uniform(0.5, 1.6), rng.uniform(0.5, min(2.2, 0.6 * (hi[2] - lo[2])))]
        )
        if np.any(size[:2] > hi[:2] - lo[:2]):
            continue
        if len(boxes) < n_boxes // 2:  # the first ones near the middle (inside a loop route)
            mid, half = (lo + hi)[:2] / 2, (hi - lo)[:2] * 0.2
            xy = rng.uniform(mid - half, mid + half) - size[:2] / 2
        else:
            xy = rng.uniform(lo[:2], hi[:2] - size[:2])
        corner = np.array([xy[0], xy[1], lo[2]])
        if np.any(corner[:2] < lo[:2]) or np.any(corner[:2] + size[:2] > hi[:2]):
            continue
        x0, y0, z0 = (float(v) for v in corner)
        x1, y1, z1 = (float(v) for v in corner + size)
        box = Box((x0, y0, z0), (x1, y1, z1))
        if pts is not None:
            gap = np.maximum(np.maximum(corner[:2] - pts, pts - (corner + size)[:2]), 0.0)
            if np.linalg.norm(gap, axis=1).min() < clearance:
                continue
        if any(_overlap(box, other, 0.3) for other in boxes):
            continue
        boxes.append(box)
    return Scene(seed, lo, hi, boxes)


def _overlap(a: Box, b: Box, margin: float) -> bool:
    return all(a.lo[j] - margin < b.hi[j] and b.lo[j] - margin < a.hi[j] for j in range(2))


@dataclass
class Atlas:
    """Every face texture packed into one image, with per-face affine maps world point -> texel.

    ``coords = p @ affine[s] + offset[s]`` gives the (column, row) in ``rgb``/``gray`` of world
    point ``p`` on face ``s``, in ``cv2.remap`` convention (integer = texel centre).
    """

    rgb: np.ndarray  # (H, W, 3) uint8
    gray: np.ndarray  # (H, W) uint8
    affine: np.ndarray  # (S, 3, 2) float32
    offset: np.ndarray  # (S, 2) float32
    density: float

    @classmethod
    def build(cls, scene: Scene, density: float) -> Atlas:
        texs = scene.textures(density)
        surfs = scene.surfaces
        padded = [
            cv2.copyMakeBorder(
                np.clip(t * 255.0 + 0.5, 0, 255).astype(np.uint8),
                ATLAS_PAD,
                ATLAS_PAD,
                ATLAS_PAD,
                ATLAS_PAD,
                cv2.BORDER_REPLICATE,
            )
            for t in texs
        ]
        places = _pack([p.shape[:2] for p in padded])
        height = max(y + p.shape[0] for (x, y), p in zip(places, padded, strict=False))
        width = max(x + p.shape[1] for (x, y), p in zip(places, padded, strict=False))
        if max(height, width) >= _MAX_SIDE:
            raise ValueError(f"texture atlas {width}x{height} too large for cv2.remap; lower the density")
        rgb = np.zeros((height, width, 3), np.uint8)
        affine = np.zeros((len(surfs), 3, 2), np.float32)
        offset = np.zeros((len(surfs), 2), np.float32)
        for s, ((x, y), img, tex, surf) in enumerate(zip(places, padded, texs, surfs, strict=False)):
            rgb[y : y + img.shape[0], x : x + img.shape[1]] = img
            du = tex.shape[1] / surf.width_m
            dv = tex.shape[0] / surf.height_m
            affine[s, :, 0] = surf.u * du
            affine[s, :, 1] = surf.v * dv
            offset[s, 0] = -float(surf.origin @ surf.u) * du - 0.5 + x + ATLAS_PAD
            offset[s, 1] = -float(surf.origin @ surf.v) * dv - 0.5 + y + ATLAS_PAD
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        return cls(rgb, gray, affine, offset, density)


def _pack(shapes: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Shelf packing of ``(h, w)`` rectangles; returns the ``(x, y)`` of each, in input order."""
    area = sum(h * w for h, w in shapes)
    limit = min(_MAX_SIDE - 1, max(max(w for _, w in shapes), int(np.sqrt(area) * 1.3)))
    order = sorted(range(len(shapes)), key=lambda i: (-shapes[i][0], i))
    places: list[tuple[int, int]] = [(0, 0)] * len(shapes)
    x = y = shelf = 0
    for i in order:
        h, w = shapes[i]
        if x + w > limit:
            x, y, shelf = 0, y + shelf, 0
        places[i] = (x, y)
        x += w
        shelf = max(shelf, h)
    return places
