"""Vectorised ray casting of the synthetic hall through a pinhole camera.

For every pixel, the ray from the camera centre is intersected with the room (the exit point of
the ray from the room's box, seen from inside) and with each obstacle box (slab test, entry
point); the nearest hit selects a face, and the hit point is mapped affinely to the face's place
in the texture :class:`~vibench.data.synth.scene.Atlas`, which ``cv2.remap`` samples bilinearly.
Frames are rendered in batches (one numpy pass over ``batch x H x W`` rays), which amortises the
per-call overhead (about 3,000 frames/s at 64x64 and 40 at 640x480 on one core of a 2-core
development machine; ``benchmarks/bench_synth.py``). Large frames are cast in bands of rows.

Camera model: pinhole, no distortion, optical frame ``x`` right, ``y`` down, ``z`` forward; pixel
``(u, v)`` has its centre at integer coordinates (OpenCV convention), so the principal point of a
centred camera is ``((W - 1) / 2, (H - 1) / 2)``. ``T_BC`` is the camera-to-body extrinsic (the
EuRoC ``T_BS`` of ``cam0``); the default looks along the body's ``x`` axis (body frame: ``x``
forward, ``y`` left, ``z`` up) from 5 cm in front of the IMU.

Photometric effects (:func:`photometric`) are applied to the rendered radiance: vignetting, a
per-frame exposure gain, and Gaussian read noise; motion blur averages sub-frame renders spread
over the exposure time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from vibench import geometry
from vibench.data.synth.scene import Atlas, Scene

# camera optical axes (x right, y down, z forward) in the body frame (x forward, y left, z up)
R_BC_FORWARD = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
_MAX_RAYS = 1 << 16  # rays per numpy pass (cache-friendly batches)
_MAX_ROWS = 32000  # cv2.remap refuses maps with a side >= 32767


def default_T_BC() -> np.ndarray:
    """Forward-looking camera 5 cm ahead of and 2 cm above the IMU."""
    t = np.eye(4)
    t[:3, :3] = R_BC_FORWARD
    t[:3, 3] = (0.05, 0.0, 0.02)
    return t


@dataclass(frozen=True)
class Camera:
    """Pinhole intrinsics (pixels), image size and camera-to-body extrinsic ``T_BC``."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    T_BC: np.ndarray = field(default_factory=default_T_BC)

    @classmethod
    def from_fov(
        cls, width: int, height: int, hfov_deg: float = 80.0, T_BC: np.ndarray | None = None
    ) -> Camera:
        """Square pixels, centred principal point, horizontal field of view ``hfov_deg``."""
        f = (width / 2.0) / np.tan(np.radians(hfov_deg) / 2.0)
        return cls(
            width,
            height,
            float(f),
            float(f),
            (width - 1) / 2.0,
            (height - 1) / 2.0,
            default_T_BC() if T_BC is None else np.asarray(T_BC, dtype=float),
        )

    @property
    def intrinsics(self) -> tuple[float, float, float, float]:
        return (self.fx, self.fy, self.cx, self.cy)

    def rays(self) -> np.ndarray:
        """Ray directions ``(H * W, 3)`` in the camera frame (``z = 1``), row-major pixels."""
        u, v = np.meshgrid(np.arange(self.width), np.arange(self.height))
        return np.stack(
            [(u.ravel() - self.cx) / self.fx, (v.ravel() - self.cy) / self.fy, np.ones(u.size)], axis=1
        )

    def texture_density(self) -> float:
        """Texels per metre that match one pixel at 1.5 m (clipped to 16..96)."""
        return float(np.clip(max(self.fx, self.fy) / 1.5, 16.0, 96.0))


class Renderer:
    """Renders a :class:`Scene` through a :class:`Camera`, in gray (``H, W``) or RGB (``H, W, 3``)."""

    def __init__(self, scene: Scene, camera: Camera, color: str = "gray", atlas: Atlas | None = None) -> None:
        if color not in ("gray", "rgb"):
            raise ValueError(f"color must be 'gray' or 'rgb', not {color!r}")
        self.scene, self.camera, self.color = scene, camera, color
        self.atlas = atlas or Atlas.build(scene, camera.texture_density())
        self._texture = self.atlas.gray if color == "gray" else self.atlas.rgb
        rays = camera.rays().reshape(camera.height, camera.width, 3).astype(np.float32)
        self._rx = rays[None, :1, :, 0]  # (1, 1, W): x / z of each column
        self._ry = rays[None, :, :1, 1]  # (1, H, 1): y / z of each row
        lo, hi = scene.bounds
        self._room_lo, self._room_hi = lo[0].astype(np.float32), hi[0].astype(np.float32)
        self._box_lo, self._box_hi = lo[1:].astype(np.float32), hi[1:].astype(np.float32)
        aff = self.atlas.affine.astype(np.float32)  # (S, 3, 2)
        self._affine_col = [np.ascontiguousarray(aff[:, k, 0]) for k in range(3)]
        self._affine_row = [np.ascontiguousarray(aff[:, k, 1]) for k in range(3)]
        self._offset_col = np.ascontiguousarray(self.atlas.offset[:, 0], dtype=np.float32)
        self._offset_row = np.ascontiguousarray(self.atlas.offset[:, 1], dtype=np.float32)
        self._R_BC = camera.T_BC[:3, :3]
        self._t_BC = camera.T_BC[:3, 3]

    @property
    def channels(self) -> int:
        return 1 if self.color == "gray" else 3

    def frame_shape(self) -> tuple[int, ...]:
        h, w = self.camera.height, self.camera.width
        return (h, w) if self.color == "gray" else (h, w, 3)

    def camera_poses(self, p_WB: np.ndarray, q_WB: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Camera centres ``(N, 3)`` and rotations ``R_WC (N, 3, 3)`` of body poses (xyzw)."""
        R_WB = geometry.to_matrix(q_WB)
        return np.asarray(p_WB) + R_WB @ self._t_BC, R_WB @ self._R_BC

    def render_body(self, p_WB: np.ndarray, q_WB: np.ndarray) -> np.ndarray:
        """Images ``(N, H, W[, 3])`` uint8 seen from body poses ``T_WB``."""
        c, R = self.camera_poses(p_WB, q_WB)
        return self.render(c, R)

    def render(self, centres: np.ndarray, R_WC: np.ndarray) -> np.ndarray:
        """Images ``(N, H, W[, 3])`` uint8 for camera centres ``(N, 3)`` and rotations ``(N, 3, 3)``."""
        centres = np.asarray(centres, dtype=np.float32).reshape(-1, 3)
        R_WC = np.asarray(R_WC, dtype=np.float32).reshape(-1, 3, 3)
        n = len(centres)
        out = np.empty((n, *self.frame_shape()), np.uint8)
        h, w = self.camera.height, self.camera.width
        # batches of whole frames, or bands of rows of one frame, of at most _MAX_RAYS rays
        step = max(1, min(_MAX_RAYS // (w * h), _MAX_ROWS // h))
        band = h if step > 1 else max(1, _MAX_RAYS // w)
        for i in range(0, n, step):
            for r0 in range(0, h, band):
                rows = slice(r0, min(r0 + band, h))
                out[i : i + step, rows] = self._render_batch(centres[i : i + step], R_WC[i : i + step], rows)
        return out

    def _render_batch(self, c: np.ndarray, R: np.ndarray, rows: slice) -> np.ndarray:
        n = len(c)
        ry = self._ry[:, rows]
        h, w = ry.shape[1], self.camera.width
        # World ray directions, one (n, h, W) array per axis. A camera ray is (rx[u], ry[v], 1),
        # so d_k = R[k, 0] rx[u] + R[k, 1] ry[v] + R[k, 2] is one broadcast add per axis.
        d = [
            (
                R[:, k, 0, None, None] * self._rx + (R[:, k, 1, None, None] * ry + R[:, k, 2, None, None])
            ).reshape(n, -1)
            for k in range(3)
        ]
        for dk in d:
            np.copyto(dk, np.float32(1e-7), where=np.abs(dk) < 1e-7)
        inv = [np.float32(1.0) / dk for dk in d]
        cc = [c[:, k, None] for k in range(3)]  # (n, 1) per axis
        # Room: the camera is inside; the ray leaves through the nearest of the far planes.
        t_axis = [
            np.maximum((self._room_lo[k] - cc[k]) * inv[k], (self._room_hi[k] - cc[k]) * inv[k])
            for k in range(3)
        ]
        t_best = np.minimum(np.minimum(t_axis[0], t_axis[1]), t_axis[2])
        is_x = t_axis[0] == t_best
        is_y = (t_axis[1] == t_best) & ~is_x
        is_z = ~(is_x | is_y)
        upper = (is_x & (d[0] > 0)) | (is_y & (d[1] > 0)) | (is_z & (d[2] > 0))
        face = is_y.astype(np.int16) * 2 + is_z.astype(np.int16) * 4 + upper
        # Boxes: slab test, branch-free; remember which box (1-based, 0 = none) is hit first.
        obj = np.zeros(t_best.shape, np.int16)
        big = np.float32(1e30)
        for b in range(len(self._box_lo)):
            t1 = (self._box_lo[b, 0] - cc[0]) * inv[0]
            t2 = (self._box_hi[b, 0] - cc[0]) * inv[0]
            near, far = np.minimum(t1, t2), np.maximum(t1, t2)
            for k in (1, 2):
                np.multiply(self._box_lo[b, k] - cc[k], inv[k], out=t1)
                np.multiply(self._box_hi[b, k] - cc[k], inv[k], out=t2)
                np.maximum(near, np.minimum(t1, t2), out=near)
                np.minimum(far, np.maximum(t1, t2), out=far)
            miss = (near >= far) | (near <= 0)
            near += miss * big
            closer = near < t_best
            np.minimum(t_best, near, out=t_best)
            obj += closer * (np.int16(b + 1) - obj)
        p = [cc[k] + t_best * d[k] for k in range(3)]  # hit points, per axis
        if len(self._box_lo):
            face = self._box_faces(face, obj, cc, d)
        f = face.astype(np.intp)
        col = np.take(self._offset_col, f)
        row = np.take(self._offset_row, f)
        for k in range(3):
            col += np.take(self._affine_col[k], f) * p[k]
            row += np.take(self._affine_row[k], f) * p[k]
        img = cv2.remap(
            self._texture,
            col.reshape(n * h, w),
            row.reshape(n * h, w),
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )
        return img.reshape(n, h, *self.frame_shape()[1:])

    def _box_faces(
        self, face: np.ndarray, obj: np.ndarray, cc: list[np.ndarray], d: list[np.ndarray]
    ) -> np.ndarray:
        """Face index of the rays that hit a box: the slab whose entry is the latest."""
        frame, pix = np.nonzero(obj)
        if len(frame) == 0:
            return face
        b = obj[frame, pix] - 1
        dd = np.stack([d[k][frame, pix] for k in range(3)], axis=1)  # (m, 3)
        cm = np.stack([cc[k][frame, 0] for k in range(3)], axis=1)
        t1 = (self._box_lo[b] - cm) / dd
        t2 = (self._box_hi[b] - cm) / dd
        k = np.minimum(t1, t2).argmax(axis=1)
        side = dd[np.arange(len(k)), k] < 0  # entering against the axis: the upper face
        face = face.copy()
        face[frame, pix] = 6 * (b + 1) + 2 * k + side
        return face


def vignette(camera: Camera, strength: float) -> np.ndarray:
    """Multiplicative ``cos^4``-like fall-off ``(H, W)``: 1 at the centre, ``1 - strength`` far out."""
    r = np.linalg.norm(camera.rays()[:, :2], axis=1).reshape(camera.height, camera.width)
    falloff = 1.0 / (1.0 + r**2) ** 2
    return (1.0 - strength * (1.0 - falloff) / max(1.0 - falloff.min(), 1e-9)).astype(np.float32)


def photometric(
    frames: np.ndarray,
    gain: np.ndarray,
    vig: np.ndarray | None,
    noise_std: float,
    rng: np.random.Generator | None,
) -> np.ndarray:
    """Radiance ``(N, H, W[, C])`` (uint8 or float) times ``gain (N,)`` and vignette, plus read
    noise of ``noise_std`` grey levels; rounded to uint8."""
    img = frames.astype(np.float32)
    scale = np.asarray(gain, np.float32).reshape(-1, *([1] * (img.ndim - 1)))
    if vig is not None:
        scale = scale * (vig if img.ndim == 3 else vig[..., None])
    img *= scale
    if noise_std > 0 and rng is not None:
        img += rng.standard_normal(img.shape, dtype=np.float32) * np.float32(noise_std)
    return np.clip(img + 0.5, 0, 255).astype(np.uint8)
