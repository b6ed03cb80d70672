"""Write synthetic sequences in the EuRoC ASL layout that :mod:`vibench.data.euroc` reads.

Per sequence ``<out_root>/<SEQ>/mav0/``:

- ``cam0/data.csv`` + ``cam0/data/<ns>.png`` (8-bit gray, or RGB stored as an ordinary colour
  PNG) + ``cam0/sensor.yaml`` (``T_BS`` camera-to-body, ``rate_hz``, ``resolution``, pinhole
  ``intrinsics``, ``distortion_model: none``, ``color``);
- ``imu0/data.csv`` (gyro first, then accelerometer) + ``imu0/sensor.yaml`` (identity ``T_BS``,
  ``rate_hz``, the noise constants the data was made with);
- ``state_groundtruth_estimate0/data.csv``: 17 columns (t, p, q w-first, v world, gyro bias,
  accelerometer bias) of the body (= IMU) frame;
- ``body.yaml`` and ``synth.yaml`` (the recipe and a fingerprint of everything that shaped the
  files).

Clocks: int64 ns from an EuRoC-like epoch (about 1.4e18 ns; a trajectory file's own clock is
kept when it is already an epoch). IMU and camera samples start together (the camera on every
10th IMU tick at the defaults); ground truth starts 0.1 s before and ends 0.1 s after them, so
every frame and IMU sample lies inside it.

Each sequence is written into a hidden temporary folder and renamed into place at the end, so an
interrupted run never leaves a half-written sequence; :func:`generate` skips sequences already
present with the same fingerprint. Same recipe -> byte-identical files.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from vibench import geometry
from vibench.data.synth import imu as imu_model
from vibench.data.synth.asl_files import BODY_YAML, GT_HEADER, IMU_HEADER, camera_yaml, csv_text, imu_yaml
from vibench.data.synth.back_and_forth import BackAndForth
from vibench.data.synth.motion import (
    Motion,
    MotionState,
    Route,
    RouteMotion,
    Sinusoids,
    TrajectoryMotion,
    make_route,
    max_lateral,
    preset_for,
)
from vibench.data.synth.recipe import SynthRecipe
from vibench.data.synth.render import Camera, Renderer, photometric, vignette
from vibench.data.synth.scene import Scene, build_scene
from vibench.errors import InputFileError, VibenchError

# 2: multirotor attitude (thrust tilt, rotor drag), quintic routes; 3: a device bias of EuRoC's
# magnitude shared by the sequences, plus per-sequence turn-on offsets
GENERATOR_VERSION = 3
EPOCH_NS = 1_400_000_000_000_000_000
GT_PAD_S = 0.1
#: seconds a back-and-forth sequence takes to turn at a trajectory's end
TURN_S = 1.0
_EPOCH_LIKE_NS = 10**17  # clocks starting later than 1973 are kept as they are
MIN_CLEARANCE = 0.15  # the camera never comes closer than this to a wall or box (m)
BOX_MARGIN = 0.7  # obstacles stand this far beyond the widest deviation from the route (m)
PACES = ("slow", "fast")
_BLOCK = 64  # frames rendered and written per step
_PNG = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE]

Progress = Callable[[int, int], None]

# independent random streams of one pass (changing one setting never changes another stream)
_MOTION, _IMU, _EXPOSURE, _PIXELS, _EPOCH = range(1, 6)
_DEVICE = 1  # the device bias: a stream of the recipe seed alone, shared by the sequences


@dataclass
class World:
    """Everything shared by the sequences of one recipe: hall, route, renderer, trajectories."""

    scene: Scene
    renderer: Renderer
    route: Route | None
    trajectories: dict[str, Motion]
    trajectory_t0_ns: dict[str, int]


def _rng(recipe: SynthRecipe, name: str, stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([recipe.seed, recipe.sequences[name].seed, stream]))


def device_biases(recipe: SynthRecipe) -> tuple[np.ndarray, np.ndarray]:
    """The IMU's device biases (gyro rad/s, accel m/s^2), the same for every sequence of
    ``recipe`` (zero for a perfect IMU)."""
    if not recipe.imu_noise:
        return np.zeros(3), np.zeros(3)
    rng = np.random.default_rng(np.random.SeedSequence([recipe.seed, _DEVICE]))
    return imu_model.device_bias(recipe.gyro_bias, rng), imu_model.device_bias(recipe.accel_bias, rng)


def camera_of(recipe: SynthRecipe) -> Camera:
    t_bc = None if recipe.T_BC is None else np.asarray(recipe.T_BC, dtype=float)
    return Camera.from_fov(recipe.width, recipe.height, recipe.hfov_deg, t_bc)


def build_world(recipe: SynthRecipe) -> World:
    """The hall (sized around the trajectories in trajectory mode), route and renderer."""
    from vibench.trajectory import read_trajectory

    named = {n: recipe.trajectory_of(n) for n in recipe.sequences}
    files = {n: f for n, f in named.items() if f}
    if files and len(files) != len(named):
        raise VibenchError(
            "synthetic recipe: either every sequence follows a trajectory file or none "
            f"does (without one: {', '.join(sorted(set(named) - set(files)))})"
        )
    trajectories: dict[str, Motion] = {}
    t0_ns: dict[str, int] = {}
    route = None
    if files:
        points = []
        for name, path in files.items():
            if not Path(path).is_file():
                raise InputFileError(
                    path,
                    "no such file: the ground truth the synthetic recipe drives its sensors along "
                    "(`trajectory`); EuRoC's come with `vibench data fetch euroc -s V1_02`",
                )
            traj = read_trajectory(path)
            motion: Motion = TrajectoryMotion.from_trajectory(traj, recipe.trajectory_smoothing)
            if recipe.back_and_forth:
                assert motion.span is not None
                length = recipe.duration(name, motion.span[1] - motion.span[0] - 2 * GT_PAD_S)
                if recipe.setting(name, "duration_s") is not None:
                    length = float(recipe.setting(name, "duration_s"))
                start = recipe.sequences[name].start_s or 0.0
                motion = BackAndForth(motion, length + 2 * GT_PAD_S, start_s=start, turn_s=TURN_S)
            trajectories[name] = motion
            t0_ns[name] = int(traj.t_ns[0]) if traj.t_ns is not None else round(traj.t[0] * 1e9)
            points.append(traj.xyz)
        pts = np.vstack(points)
        lo = pts.min(axis=0) - np.array([1.5, 1.5, 1.2])
        hi = pts.max(axis=0) + np.array([1.5, 1.5, 1.5])
        grow = np.maximum(np.array([6.0, 6.0, 3.0]) - (hi - lo), 0.0) / 2
        scene = build_scene(
            recipe.seed, lo - grow, hi + grow, keep_out=pts, clearance=0.8, n_boxes=recipe.n_boxes
        )
    else:
        lo, hi = np.zeros(3), np.asarray(recipe.room, dtype=float)
        route = make_route(recipe.seed, lo, hi, preset=recipe.preset)
        # obstacles keep clear of the widest pass the recipe-level settings allow (either pace);
        # a sequence overriding ``deviation`` beyond that is checked frame by frame instead
        worst = max(max_lateral(preset_for(recipe.preset, pace), recipe.deviation) for pace in PACES)
        scene = build_scene(
            recipe.seed,
            lo,
            hi,
            keep_out=route.samples()[:, :2],
            clearance=worst + BOX_MARGIN,
            n_boxes=recipe.n_boxes,
        )
    renderer = Renderer(scene, camera_of(recipe), recipe.color)
    return World(scene, renderer, route, trajectories, t0_ns)


@dataclass
class Timeline:
    """Stamps (int64 ns) of one sequence and the motion clock (s) at ``start_ns``."""

    start_ns: int
    camera_ns: np.ndarray
    imu_ns: np.ndarray
    groundtruth_ns: np.ndarray
    motion_t0: float  # motion time at start_ns

    def motion_time(self, ns: np.ndarray) -> np.ndarray:
        return self.motion_t0 + (np.asarray(ns, dtype=np.int64) - self.start_ns) / 1e9


def _stamps(start_ns: int, rate_hz: float, first: int, count: int) -> np.ndarray:
    k = np.arange(first, first + count, dtype=np.int64)
    if float(rate_hz).is_integer() and 1_000_000_000 % int(rate_hz) == 0:
        return start_ns + k * (1_000_000_000 // int(rate_hz))
    return start_ns + np.round(k * (1e9 / rate_hz)).astype(np.int64)


def timeline(recipe: SynthRecipe, world: World, name: str) -> Timeline:
    if name in world.trajectories:
        span = world.trajectories[name].span
        assert span is not None  # a trajectory's motion is bounded
        duration = recipe.duration(name, span[1] - span[0] - 2 * GT_PAD_S)
        if duration <= 0:
            raise VibenchError(
                f"synthetic sequence '{name}': its trajectory is shorter than {2 * GT_PAD_S:.1f} s"
            )
        t0 = world.trajectory_t0_ns[name]
        motion_t0 = span[0] + GT_PAD_S
        start = t0 + round(motion_t0 * 1e9)
        if t0 < _EPOCH_LIKE_NS:  # a clock from zero (PennCOSYVIO), not an epoch
            start += EPOCH_NS
    else:
        duration = recipe.duration(name)
        motion_t0 = 0.0
        start = EPOCH_NS + int(_rng(recipe, name, _EPOCH).integers(0, 10**8)) * 1_000_000
    n_cam = max(1, int(np.floor(duration * recipe.camera_rate_hz + 1e-9)))
    n_imu = int(np.floor(duration * recipe.imu_rate_hz + 1e-9)) + 1
    pad = int(np.ceil(GT_PAD_S * recipe.groundtruth_rate_hz))
    n_gt = int(np.floor(duration * recipe.groundtruth_rate_hz + 1e-9)) + 1
    return Timeline(
        start_ns=start,
        camera_ns=_stamps(start, recipe.camera_rate_hz, 0, n_cam),
        imu_ns=_stamps(start, recipe.imu_rate_hz, 0, n_imu),
        groundtruth_ns=_stamps(start, recipe.groundtruth_rate_hz, -pad, n_gt + 2 * pad),
        motion_t0=motion_t0,
    )


def motion_of(recipe: SynthRecipe, world: World, name: str) -> Motion:
    if name in world.trajectories:
        return world.trajectories[name]
    assert world.route is not None
    preset = preset_for(recipe.preset, recipe.setting(name, "pace"))
    return RouteMotion(
        world.route,
        preset,
        _rng(recipe, name, _MOTION),
        floor_z=float(world.scene.room_lo[2]),
        deviation=recipe.setting(name, "deviation"),
    )


# ----------------------------------------------------------------------------- fingerprints


def _file_digest(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def provenance(recipe: SynthRecipe, name: str) -> dict[str, Any]:
    """What shaped sequence ``name``: generator version, shared settings, its own spec (and the
    content of every trajectory file: they size the hall). Its hash is the fingerprint."""
    mapping = recipe.to_mapping()
    mapping["sequences"] = {name: mapping["sequences"][name]}
    files = sorted({f for f in (recipe.trajectory_of(n) for n in recipe.sequences) if f})
    info: dict[str, Any] = {
        "generator": "vibench.data.synth",
        "version": GENERATOR_VERSION,
        "sequence": name,
        "recipe": mapping,
    }
    if files:
        info["trajectory_sha256"] = {f: _file_digest(f) for f in files}
    text = json.dumps(info, sort_keys=True, separators=(",", ":"))
    info["fingerprint"] = hashlib.sha256(text.encode()).hexdigest()
    return info


def stored_fingerprint(folder: Path) -> str | None:
    import yaml

    path = folder / "mav0" / "synth.yaml"
    if not path.exists():
        return None
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except yaml.YAMLError:
        return None
    return data.get("fingerprint") if isinstance(data, dict) else None


# ----------------------------------------------------------------------------- one sequence


def _check_clearance(scene: Scene, points: np.ndarray, name: str, what: str) -> None:
    gap = scene.clearance(points)
    worst = int(np.argmin(gap))
    if gap[worst] < MIN_CLEARANCE:
        raise VibenchError(
            f"synthetic sequence '{name}': the {what} comes within {gap[worst]:.2f} m of a wall or "
            f"obstacle at {np.round(points[worst], 2).tolist()} (needs {MIN_CLEARANCE} m); use a "
            "larger room, fewer boxes or a smaller deviation"
        )


def imu_and_groundtruth(
    recipe: SynthRecipe, name: str, motion: Motion, tl: Timeline
) -> tuple[imu_model.ImuSamples, MotionState, np.ndarray, np.ndarray]:
    """IMU samples at ``tl.imu_ns`` and ground-truth states and biases at ``tl.groundtruth_ns``.

    The biases start from the recipe's device biases plus this sequence's turn-on offsets; their
    random walks are drawn on the IMU clock extended over the ground-truth span and interpolated
    to the ground-truth stamps (exact where the clocks coincide).
    """
    noise = imu_model.ImuNoise() if recipe.imu_noise else imu_model.ImuNoise.none()
    rng = _rng(recipe, name, _IMU)
    period = 1e9 / recipe.imu_rate_hz
    first = int(np.floor((tl.groundtruth_ns[0] - tl.start_ns) / period))
    last = int(np.ceil((tl.groundtruth_ns[-1] - tl.start_ns) / period))
    ext_ns = _stamps(tl.start_ns, recipe.imu_rate_hz, first, last - first + 1)
    n = len(ext_ns)
    device_g, device_a = device_biases(recipe)
    bg = imu_model.bias_walk(
        n, recipe.imu_rate_hz, noise.gyroscope_random_walk, noise.gyroscope_bias_init, rng, device_g
    )
    ba = imu_model.bias_walk(
        n, recipe.imu_rate_hz, noise.accelerometer_random_walk, noise.accelerometer_bias_init, rng, device_a
    )
    sel = slice(-first, -first + len(tl.imu_ns))
    state = motion.state(tl.motion_time(tl.imu_ns))
    samples = imu_model.simulate(state, recipe.imu_rate_hz, noise, rng, (bg[sel], ba[sel]))
    gt = motion.state(tl.motion_time(tl.groundtruth_ns))
    x_ext = (ext_ns - tl.start_ns).astype(np.float64)
    x_gt = (tl.groundtruth_ns - tl.start_ns).astype(np.float64)
    gt_bg = np.column_stack([np.interp(x_gt, x_ext, bg[:, k]) for k in range(3)])
    gt_ba = np.column_stack([np.interp(x_gt, x_ext, ba[:, k]) for k in range(3)])
    return samples, gt, gt_bg, gt_ba


def render_frames(
    recipe: SynthRecipe,
    world: World,
    name: str,
    motion: Motion,
    tl: Timeline,
    progress: Callable[[int], None] | None = None,
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Yield ``(stamps, images)`` blocks of the sequence's camera frames, photometric effects applied."""
    renderer, camera = world.renderer, world.renderer.camera
    blur = bool(recipe.setting(name, "blur"))
    exposure = bool(recipe.setting(name, "exposure"))
    offsets = (np.linspace(-0.5, 0.5, recipe.blur_samples) * recipe.exposure_time_s) if blur else np.zeros(1)
    gain_fn = Sinusoids.random(_rng(recipe, name, _EXPOSURE), 0.35, (2.0, 12.0), 4) if exposure else None
    pixel_rng = _rng(recipe, name, _PIXELS)
    vig = vignette(camera, recipe.vignette) if recipe.vignette > 0 else None
    for i in range(0, len(tl.camera_ns), _BLOCK):
        stamps = tl.camera_ns[i : i + _BLOCK]
        t = tl.motion_time(stamps)
        sub_t = (t[:, None] + offsets[None, :]).ravel()
        st = motion.state(sub_t)
        centres, rotations = renderer.camera_poses(st.p, st.q)
        _check_clearance(world.scene, centres, name, "camera")
        raw = renderer.render(centres, rotations)
        if len(offsets) > 1:
            raw = raw.reshape(len(t), len(offsets), *raw.shape[1:]).astype(np.float32).mean(axis=1)
        gain = np.exp(gain_fn(t)[0]) if gain_fn is not None else np.ones(len(t))
        yield stamps, photometric(raw, gain, vig, recipe.image_noise, pixel_rng)
        if progress is not None:
            progress(len(stamps))


def write_sequence(
    folder: Path, recipe: SynthRecipe, world: World, name: str, progress: Callable[[int], None] | None = None
) -> None:
    """Write sequence ``name`` into ``folder`` (which must not exist yet)."""
    import yaml

    motion = motion_of(recipe, world, name)
    tl = timeline(recipe, world, name)
    mav0 = folder / "mav0"
    cam_dir, imu_dir, gt_dir = mav0 / "cam0", mav0 / "imu0", mav0 / "state_groundtruth_estimate0"
    for d in (cam_dir / "data", imu_dir, gt_dir):
        d.mkdir(parents=True)
    samples, gt, gt_bg, gt_ba = imu_and_groundtruth(recipe, name, motion, tl)
    _check_clearance(world.scene, gt.p, name, "body")
    noise = imu_model.ImuNoise() if recipe.imu_noise else imu_model.ImuNoise.none()
    q_wfirst = geometry.canonical(gt.q)[:, [3, 0, 1, 2]]
    (gt_dir / "data.csv").write_text(
        csv_text(GT_HEADER, tl.groundtruth_ns, np.column_stack([gt.p, q_wfirst, gt.v, gt_bg, gt_ba])),
        encoding="utf-8",
    )
    (imu_dir / "data.csv").write_text(
        csv_text(IMU_HEADER, tl.imu_ns, np.column_stack([samples.gyro, samples.accel])), encoding="utf-8"
    )
    (imu_dir / "sensor.yaml").write_text(imu_yaml(recipe, noise), encoding="utf-8")
    (cam_dir / "sensor.yaml").write_text(camera_yaml(recipe, world.renderer.camera), encoding="utf-8")
    rows = ["#timestamp [ns],filename"]
    for stamps, images in render_frames(recipe, world, name, motion, tl, progress):
        for ns, img in zip(stamps.tolist(), images, strict=False):
            if img.ndim == 3:
                img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
            ok, buf = cv2.imencode(".png", img, _PNG)
            if not ok:
                raise VibenchError(f"could not encode frame {ns} of synthetic sequence '{name}'")
            (cam_dir / "data" / f"{ns}.png").write_bytes(buf.tobytes())
            rows.append(f"{ns},{ns}.png")
    (cam_dir / "data.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    (mav0 / "body.yaml").write_text(BODY_YAML, encoding="utf-8")
    (mav0 / "synth.yaml").write_text(
        "# Generated by vibench's synthetic generator; the fingerprint covers everything that\n"
        "# shaped these files (same fingerprint -> same bytes).\n"
        + yaml.safe_dump(provenance(recipe, name), sort_keys=True),
        encoding="utf-8",
    )


def frame_count(recipe: SynthRecipe, name: str, world: World | None) -> int:
    """Camera frames sequence ``name`` will have (trajectory mode needs the world)."""
    if world is not None:
        return len(timeline(recipe, world, name).camera_ns)
    if recipe.trajectory_of(name):
        raise ValueError("frame counts of trajectory-driven sequences need the world")
    return max(1, int(np.floor(recipe.duration(name) * recipe.camera_rate_hz + 1e-9)))


def _written_frames(folder: Path) -> int:
    csv = folder / "mav0" / "cam0" / "data.csv"
    with open(csv, encoding="utf-8") as fh:
        return sum(1 for line in fh if line.strip() and not line.startswith("#"))


# ----------------------------------------------------------------------------- all sequences


def stale_sequences(out_root: str | Path, recipe: SynthRecipe) -> list[str]:
    """Sequences of ``recipe`` present under ``out_root`` that this generator wrote from another
    recipe or by another version (a ``synth.yaml`` with another fingerprint)."""
    out = []
    for name in recipe.sequences:
        stored = stored_fingerprint(Path(out_root) / name)
        if stored is not None and stored != provenance(recipe, name)["fingerprint"]:
            out.append(name)
    return out


def generate(
    out_root: str | Path,
    recipe: SynthRecipe,
    progress: Progress | None = None,
    *,
    overwrite: bool = False,
    regenerate: bool = False,
) -> list[Path]:
    """Write every sequence of ``recipe`` under ``out_root``; returns their folders in recipe order.

    Sequences already present with the same fingerprint are skipped (and counted as done in
    ``progress(done, total)``, whose unit is camera frames). A present sequence made from another
    recipe is an error unless ``overwrite``; ``regenerate`` replaces only the :func:`stale_sequences`
    (the generator's own output, e.g. after a version bump) and still refuses foreign folders.
    """
    out_root = Path(out_root)
    todo: list[str] = []
    stale = set(stale_sequences(out_root, recipe)) if regenerate else set()
    for name in recipe.sequences:
        target = out_root / name
        if not target.exists():
            todo.append(name)
            continue
        if stored_fingerprint(target) == provenance(recipe, name)["fingerprint"]:
            continue
        if not overwrite and name not in stale:
            raise VibenchError(
                f"{target} exists but was not generated from this recipe (or by this version of "
                "the generator); delete it, or regenerate it with `overwrite`"
            )
        todo.append(name)
    world = build_world(recipe) if todo else None  # reads --trajectory: fails before any write
    out_root.mkdir(parents=True, exist_ok=True)
    counts = {
        n: frame_count(recipe, n, world) if n in todo else _written_frames(out_root / n)
        for n in recipe.sequences
    }
    total = sum(counts.values())
    done = total - sum(counts[n] for n in todo)
    if progress is not None:
        progress(done, total)

    def step(k: int) -> None:
        nonlocal done
        done += k
        if progress is not None:
            progress(done, total)

    for name in todo:
        assert world is not None
        target = out_root / name
        for leftover in out_root.glob(f".{name}.partial-*"):
            shutil.rmtree(leftover, ignore_errors=True)
        tmp = out_root / f".{name}.partial-{os.getpid()}"
        try:
            write_sequence(tmp, recipe, world, name, step)
            if target.exists():
                shutil.rmtree(target)
            os.replace(tmp, target)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return [out_root / name for name in recipe.sequences]
