"""The synthetic generator: physics of the IMU, rendering, files in the EuRoC layout, recipes."""

from __future__ import annotations

import types
from pathlib import Path

import cv2
import numpy as np
import pytest

from vibench import geometry
from vibench.data.euroc import load_sequence
from vibench.data.synth import (
    Camera,
    LinearMotion,
    Renderer,
    SynthRecipe,
    build_scene,
    build_world,
    default_recipe,
    generate,
    integrate,
    recipe_from_config,
    writer,
)
from vibench.data.synth import imu as imu_model
from vibench.errors import UnknownNameError, VibenchError
from vibench.trajectory import Trajectory, write_tum


def tiny(**changes) -> SynthRecipe:
    """A recipe that generates in a fraction of a second."""
    base = {"seed": 3, "sequences": {"a": {"seed": 1, "duration_s": 2.0}}, "width": 16, "height": 12}
    base.update(changes)
    return SynthRecipe(**base)


def files_of(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def read_gt(seq_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    path = seq_dir / "mav0" / "state_groundtruth_estimate0" / "data.csv"
    rows = [line.split(",") for line in path.read_text().splitlines() if not line.startswith("#")]
    return np.array([int(r[0]) for r in rows], np.int64), np.array([r[1:] for r in rows], float)


@pytest.fixture(scope="module")
def ten_seconds(tmp_path_factory) -> Path:
    """One 10.5 s MAV pass with a perfect IMU."""
    root = tmp_path_factory.mktemp("synth10")
    recipe = tiny(sequences={"s": {"seed": 7, "duration_s": 10.5}}, imu_noise=False)
    return generate(root, recipe)[0]


# ----------------------------------------------------------------------------- IMU physics


def test_noise_free_imu_integrates_to_groundtruth(ten_seconds):
    seq = load_sequence("synthetic", "s", ten_seconds)
    imu = seq.imu
    gt_ns, gt = read_gt(ten_seconds)
    i0 = int(np.flatnonzero(gt_ns == imu.t_ns[0])[0])  # ground truth has the IMU's first stamp
    p0, q0_wxyz, v0 = gt[i0, 0:3], gt[i0, 3:7], gt[i0, 7:10]
    q0 = q0_wxyz[[1, 2, 3, 0]]
    t = (imu.t_ns - imu.t_ns[0]) / 1e9
    p, _v, q = integrate(t, imu.gyro, imu.accel, p0, v0, q0)
    k = int(np.flatnonzero(t >= 10.0)[0])
    ref = seq.poses_at(imu.t_ns[k : k + 1])
    assert t[k] == pytest.approx(10.0)
    assert np.linalg.norm(p[k] - ref.xyz[0]) < 0.01
    assert np.degrees(geometry.angle_between(q[k], ref.q[0])) < 0.1
    # the ground-truth biases of a perfect IMU are zero
    assert np.all(gt[:, 10:] == 0.0)


def test_accelerometer_reads_plus_g_on_the_up_axis():
    t = np.linspace(0.0, 1.0, 11)
    for v in (None, [0.7, -0.2, 0.1]):
        gyro, accel = imu_model.ideal(LinearMotion([1.0, 2.0, 1.5], v).state(t))
        np.testing.assert_allclose(accel, np.tile([0.0, 0.0, 9.81], (len(t), 1)), atol=1e-12)
        np.testing.assert_allclose(gyro, 0.0)
    # tilted body: the reading is gravity's opposite expressed in the body frame
    q = geometry.normalize(np.array([0.3, -0.2, 0.1, 0.9]))
    _, accel = imu_model.ideal(LinearMotion([1.0, 2.0, 1.5], None, q).state(t))
    np.testing.assert_allclose(geometry.rotate(q, accel[0]), [0.0, 0.0, 9.81], atol=1e-12)


def test_flying_imu_reads_about_g_upwards(ten_seconds):
    imu = load_sequence("synthetic", "s", ten_seconds).imu
    assert np.mean(imu.accel[:, 2]) == pytest.approx(9.81, abs=0.3)  # near-level flight


def test_imu_noise_discretisation():
    rng = np.random.default_rng(0)
    n, rate = 200_000, 200.0
    noise = imu_model.ImuNoise(gyroscope_bias_init=0.0, accelerometer_bias_init=0.0)
    state = LinearMotion([0.0, 0.0, 1.0]).state(np.arange(n) / rate)
    s = imu_model.simulate(state, rate, noise, rng)
    white = np.diff(s.gyro - s.gyro_bias, axis=0)  # differences of white noise: std * sqrt(2)
    assert np.std(white) / np.sqrt(2) == pytest.approx(1.6968e-4 * np.sqrt(rate), rel=0.02)
    steps = np.diff(s.accel_bias, axis=0)
    assert np.std(steps) == pytest.approx(3.0e-3 / np.sqrt(rate), rel=0.02)


def _bias_columns(seq_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    _, cols = read_gt(seq_dir)
    return cols[:, 10:13], cols[:, 13:16]


def test_euroc_imu_bias_magnitudes_come_from_the_real_groundtruth():
    from conftest import shared

    path = shared("euroc/V1_02_medium/V102_groundtruth.csv")
    gt = np.loadtxt(path, delimiter=",", comments="#")
    bg, ba = gt[:, 11:14], gt[:, 14:17]
    np.testing.assert_allclose(bg.mean(0), [-0.0022, 0.0208, 0.0758], atol=1e-4)
    np.testing.assert_allclose(ba.mean(0), [-0.0141, 0.1046, 0.0930], atol=1e-4)
    assert np.linalg.norm(bg.mean(0)) == pytest.approx(imu_model.EUROC_GYRO_BIAS, abs=1e-4)
    assert np.linalg.norm(ba.mean(0)) == pytest.approx(imu_model.EUROC_ACCEL_BIAS, abs=1e-4)
    # nearly constant over the 83 s sequence
    assert np.abs(bg - bg[0]).max() < 1e-4 and np.abs(ba - ba[0]).max() < 3e-3
    # the same device in another sequence: V1_01 at rest reads about the same gyroscope bias
    imu = np.loadtxt(shared("euroc/V1_01_easy_imu/mav0/imu0/data.csv"), delimiter=",", comments="#")
    np.testing.assert_allclose(imu[:200, 1:4].mean(0), bg.mean(0), atol=4e-3)


def test_device_bias_is_shared_by_the_sequences_and_written_to_the_groundtruth(tmp_path):
    recipe = tiny(sequences={"a": {"seed": 1, "duration_s": 3.0}, "b": {"seed": 2, "duration_s": 3.0}})
    device_g, device_a = writer.device_biases(recipe)
    assert np.linalg.norm(device_g) == pytest.approx(0.0786) and np.linalg.norm(device_a) == pytest.approx(
        0.1407
    )
    # drawn from the recipe seed alone: another sequence list keeps it, another seed changes it
    np.testing.assert_array_equal(writer.device_biases(tiny())[0], device_g)
    assert np.abs(writer.device_biases(tiny(seed=4))[0] - device_g).max() > 0.01
    means = {}
    for path in generate(tmp_path, recipe):
        bg, ba = _bias_columns(path)
        means[path.name] = bg.mean(0), ba.mean(0)
        # device bias + turn-on offset (std 2e-3 rad/s, 2e-2 m/s^2 per axis) + a small walk
        assert np.abs(bg.mean(0) - device_g).max() < 8e-3
        assert np.abs(ba.mean(0) - device_a).max() < 8e-2
        assert np.abs(bg - bg[0]).max() < 1e-3  # gyro random walk over 3 s: ~1e-4 rad/s
        # the IMU samples carry exactly that bias (white noise aside)
        world = build_world(recipe)
        tl = writer.timeline(recipe, world, path.name)
        gyro, _ = imu_model.ideal(writer.motion_of(recipe, world, path.name).state(tl.motion_time(tl.imu_ns)))
        seq = load_sequence("synthetic", path.name, path)
        gt_ns, _ = read_gt(path)
        bias_at_imu = np.column_stack(
            [np.interp(seq.imu.t_ns - gt_ns[0], gt_ns - gt_ns[0], bg[:, k]) for k in range(3)]
        )
        residual = seq.imu.gyro - gyro - bias_at_imu
        assert np.abs(residual.mean(0)).max() < 5e-4
        assert residual.std() == pytest.approx(1.6968e-4 * np.sqrt(200.0), rel=0.1)
    offset = means["a"][0] - means["b"][0]  # per-sequence turn-on offsets differ, a little
    assert 1e-5 < np.abs(offset).max() < 1.5e-2
    # a perfect IMU has no bias at all; an explicit vector is used as it is
    assert not np.any(writer.device_biases(tiny(imu_noise=False))[0])
    vector = (-0.0022, 0.0208, 0.0758)
    assert SynthRecipe.from_mapping(tiny(gyro_bias=list(vector)).to_mapping()).gyro_bias == vector
    np.testing.assert_array_equal(writer.device_biases(tiny(gyro_bias=vector))[0], vector)
    for bad in (-0.1, [1.0, 2.0], "big", True):
        with pytest.raises(VibenchError, match="gyro_bias"):
            tiny(gyro_bias=bad)


def test_a_new_generator_version_regenerates_its_own_output_only(tmp_path, monkeypatch):
    recipe = tiny()
    monkeypatch.setattr(writer, "GENERATOR_VERSION", writer.GENERATOR_VERSION - 1)
    generate(tmp_path, recipe)
    old = writer.stored_fingerprint(tmp_path / "a")
    monkeypatch.undo()
    assert writer.stale_sequences(tmp_path, recipe) == ["a"]
    with pytest.raises(VibenchError, match="by this version"):
        generate(tmp_path, recipe)
    generate(tmp_path, recipe, regenerate=True)
    assert writer.stored_fingerprint(tmp_path / "a") == writer.provenance(recipe, "a")["fingerprint"] != old
    assert writer.stale_sequences(tmp_path, recipe) == []
    # a folder the generator did not write is never replaced
    (tmp_path / "a" / "mav0" / "synth.yaml").unlink()
    with pytest.raises(VibenchError, match="not generated from this recipe"):
        generate(tmp_path, recipe.replace(seed=5), regenerate=True)


def test_the_synthetic_loader_regenerates_stale_sequences(tmp_path, monkeypatch):
    from vibench.data.loaders import open_dataset

    root = tmp_path / "synthetic"
    path = tmp_path / "datasets.yaml"
    path.write_text(f"""datasets:
  synthetic:
    loader: synthetic
    root: {root}
    sequences: {{a: a, b: b}}
    splits: {{rpr: {{default: {{train: [a], test: [b]}}}}}}
    recipe: {{seed: 3, width: 16, height: 12, sequences: {{a: {{seed: 1, duration_s: 1.0}},
              b: {{seed: 2, duration_s: 1.0}}}}}}
""")
    monkeypatch.setenv("VIBENCH_DATASETS", str(path))
    monkeypatch.setattr(writer, "GENERATOR_VERSION", writer.GENERATOR_VERSION - 1)
    open_dataset("synthetic").prepare(progress=lambda d, t: None)
    old = writer.stored_fingerprint(root / "a")
    monkeypatch.setattr(writer, "GENERATOR_VERSION", writer.GENERATOR_VERSION + 1)
    open_dataset("synthetic").prepare(progress=lambda d, t: None)
    assert writer.stored_fingerprint(root / "a") != old
    assert writer.stale_sequences(root, open_dataset("synthetic").recipe()) == []


# ----------------------------------------------------------------------------- rendering


@pytest.fixture(scope="module")
def renderer() -> Renderer:
    scene = build_scene(
        0, np.zeros(3), np.array([10.0, 8.0, 4.0]), keep_out=np.array([[5.0, 1.5]]), clearance=0.8
    )
    return Renderer(scene, Camera.from_fov(64, 64))


def _pose(yaw: float, p: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    q = geometry.normalize(np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)]))
    return np.array([p]), q[None]


def test_images_change_with_pose(renderer):
    a = renderer.render_body(*_pose(0.3, (5.0, 1.5, 1.5)))[0].astype(float)
    near = renderer.render_body(*_pose(0.3 + np.radians(0.2), (5.005, 1.503, 1.5)))[0].astype(float)
    far = renderer.render_body(*_pose(2.8, (2.0, 6.0, 1.0)))[0].astype(float)
    d_near, d_far = np.mean(np.abs(a - near)), np.mean(np.abs(a - far))
    assert d_far > 25.0
    assert d_near < 0.15 * d_far


def _reference_render(
    renderer: Renderer, p_wb: np.ndarray, q_wb: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pixel by pixel: the ray against every face rectangle, nearest hit, bilinear texel; also
    returns the face index per pixel."""
    cam, atlas = renderer.camera, renderer.atlas
    surfs = renderer.scene.surfaces
    origin, u, v = (np.array([getattr(s, k) for s in surfs]) for k in ("origin", "u", "v"))
    size = np.array([[s.width_m, s.height_m] for s in surfs])
    normal = np.cross(u, v)
    c, R = renderer.camera_poses(p_wb[None], q_wb[None])
    c = c[0]
    out = np.zeros((cam.height, cam.width), np.float32)
    faces = np.zeros(cam.height * cam.width, int)
    for idx, ray in enumerate(cam.rays()):
        d = R[0] @ ray
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.sum(normal * (origin - c), axis=1) / (normal @ d)
        hit = c + t[:, None] * d
        a, b = np.sum((hit - origin) * u, axis=1), np.sum((hit - origin) * v, axis=1)
        inside = (
            (t > 1e-9) & (a >= -1e-6) & (a <= size[:, 0] + 1e-6) & (b >= -1e-6) & (b <= size[:, 1] + 1e-6)
        )
        f = int(np.argmin(np.where(inside, t, np.inf)))
        faces[idx] = f
        xy = hit[f] @ atlas.affine[f] + atlas.offset[f]
        mx, my = np.float32([[xy[0]]]), np.float32([[xy[1]]])
        out.flat[idx] = cv2.remap(atlas.gray, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)[0, 0]
    return out, faces


def test_vectorised_renderer_matches_per_pixel_reference():
    scene = build_scene(
        5, np.zeros(3), np.array([8.0, 6.0, 3.5]), keep_out=np.array([[1.5, 1.5]]), clearance=0.5, n_boxes=4
    )
    r = Renderer(scene, Camera.from_fov(12, 10, 100.0))
    rng = np.random.default_rng(1)
    seen = set()
    for yaw in (np.pi / 2, 0.2, -2.0):  # towards a box, along the room, back towards a corner
        p = np.array([1.5, 1.5, 1.2]) + rng.uniform(-0.3, 0.3, 3)
        q = geometry.normalize(np.array([*rng.normal(0, 0.1, 2), np.sin(yaw / 2), np.cos(yaw / 2)]))
        fast = r.render_body(p[None], q[None])[0].astype(float)
        slow, faces = _reference_render(r, p, q)
        seen.update(faces.tolist())
        assert np.mean(np.abs(fast - slow)) < 1.0
        assert np.mean(np.abs(fast - slow) > 3) < 0.03  # only a rare edge pixel may differ
    assert {0, 2, 4} & seen and {1, 3, 5} & seen and max(seen) >= 6  # walls, floor/ceiling, a box


def test_textures_are_neither_flat_nor_noise(renderer):
    rng = np.random.default_rng(0)
    for _ in range(12):
        yaw, pos = rng.uniform(-np.pi, np.pi), (rng.uniform(2, 8), rng.uniform(2, 6), rng.uniform(1, 2.5))
        img = renderer.render_body(*_pose(yaw, pos))[0].astype(float)
        gradient = np.mean(np.abs(np.diff(img, axis=1))) + np.mean(np.abs(np.diff(img, axis=0)))
        assert img.std() > 12.0
        assert gradient > 5.0
        # structured, not white noise: neighbouring pixels are strongly correlated
        assert np.corrcoef(img[:, :-1].ravel(), img[:, 1:].ravel())[0, 1] > 0.6


def test_rgb_and_gray_atlas_agree(renderer):
    rgb = Renderer(renderer.scene, renderer.camera, "rgb", atlas=renderer.atlas)
    pose = _pose(1.0, (5.0, 4.0, 1.5))
    color = rgb.render_body(*pose)[0]
    gray = renderer.render_body(*pose)[0]
    assert color.shape == (64, 64, 3)
    assert np.mean(np.abs(cv2.cvtColor(color, cv2.COLOR_RGB2GRAY).astype(float) - gray)) < 2.0


# ----------------------------------------------------------------------------- files


def test_output_loads_through_the_euroc_reader(tmp_path):
    recipe = tiny(sequences={"a": {"seed": 1, "duration_s": 2.0}, "b": 2}, duration_s=1.5)
    paths = generate(tmp_path, recipe)
    assert paths == [tmp_path / "a", tmp_path / "b"]
    seq = load_sequence("synthetic", "a", paths[0])
    cam, imu, gt = seq.camera, seq.imu, seq.groundtruth
    assert len(cam) == 40 and len(imu) == 401 and len(gt) == 401 + 40
    assert (len(load_sequence("synthetic", "b", paths[1]).camera)) == 30
    assert cam.rate_hz == 20.0 and imu.rate_hz == 200.0
    assert np.all(np.diff(cam.t_ns) == 50_000_000) and np.all(np.diff(imu.t_ns) == 5_000_000)
    assert cam.t_ns[0] == imu.t_ns[0] > 1.4e18
    assert gt.t_ns[0] < cam.t_ns[0] and gt.t_ns[-1] > imu.t_ns[-1]  # ground truth spans both
    assert len(seq.frame_index) == len(cam) and len(seq.imu_index) == len(imu)
    camera = writer.camera_of(recipe)
    assert cam.intrinsics == camera.intrinsics and cam.resolution == (16, 12)
    np.testing.assert_array_equal(cam.T_BS, camera.T_BC)
    assert cam.distortion_model == "none" and cam.color == "gray"
    assert imu.noise["gyroscope_noise_density"] == 1.6968e-04
    img = cv2.imread(str(cam.paths[0]), cv2.IMREAD_UNCHANGED)
    assert img.shape == (12, 16) and img.dtype == np.uint8
    # the 17 ground-truth columns round-trip exactly (shortest repr text)
    world = build_world(recipe)
    tl = writer.timeline(recipe, world, "a")
    state = writer.motion_of(recipe, world, "a").state(tl.motion_time(tl.groundtruth_ns))
    ns, cols = read_gt(paths[0])
    assert cols.shape == (len(gt), 16)
    np.testing.assert_array_equal(ns, tl.groundtruth_ns)
    np.testing.assert_array_equal(cols[:, 0:3], state.p)
    np.testing.assert_array_equal(cols[:, 7:10], state.v)
    np.testing.assert_allclose(geometry.angle_between(cols[:, [4, 5, 6, 3]], state.q), 0.0, atol=1e-7)
    np.testing.assert_array_equal(gt.xyz, state.p)
    assert np.all(cols[:, 3] >= 0)  # canonical sign, w first
    # biases in the ground truth are the ones inside the IMU data (noise aside)
    assert np.abs(cols[:, 10:13]).max() > 0 and np.abs(cols[:, 13:16]).max() > 0


def test_same_seed_gives_identical_bytes(tmp_path):
    recipe = tiny(exposure=True, blur=True, blur_samples=2)
    generate(tmp_path / "one", recipe)
    generate(tmp_path / "two", recipe)
    one, two = files_of(tmp_path / "one"), files_of(tmp_path / "two")
    assert one.keys() == two.keys() and len(one) > 40
    assert all(one[k] == two[k] for k in one)
    generate(tmp_path / "three", recipe.replace(seed=4))
    three = files_of(tmp_path / "three")
    assert three["a/mav0/imu0/data.csv"] != one["a/mav0/imu0/data.csv"]


def test_generate_skips_complete_sequences_and_refuses_foreign_ones(tmp_path):
    recipe = tiny()
    calls = []
    generate(tmp_path, recipe, progress=lambda d, t: calls.append((d, t)))
    assert calls[0] == (0, 40) and calls[-1] == (40, 40)
    csv = tmp_path / "a" / "mav0" / "imu0" / "data.csv"
    stamp = csv.stat().st_mtime_ns
    calls.clear()
    generate(tmp_path, recipe, progress=lambda d, t: calls.append((d, t)))
    assert csv.stat().st_mtime_ns == stamp and calls == [(40, 40)]
    with pytest.raises(VibenchError, match="not generated from this recipe"):
        generate(tmp_path, recipe.replace(seed=9))
    generate(tmp_path, recipe.replace(seed=9), overwrite=True)
    assert (
        csv.read_bytes() != b""
        and writer.stored_fingerprint(tmp_path / "a")
        == writer.provenance(recipe.replace(seed=9), "a")["fingerprint"]
    )


def test_interrupted_generation_leaves_nothing_half_written(tmp_path):
    recipe = tiny(sequences={"a": 1, "b": 2}, duration_s=4.0)

    def interrupt(done: int, total: int) -> None:
        if done > 100:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        generate(tmp_path, recipe, progress=interrupt)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]  # b was never renamed into place
    generate(tmp_path, recipe)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]


# ----------------------------------------------------------------------------- trajectory mode


def _curve(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    xyz = np.stack([3.0 + 1.5 * np.cos(0.4 * t), 2.0 + np.sin(0.4 * t), 1.4 + 0.1 * np.sin(1.3 * t)], 1)
    yaw = 0.4 * t + np.pi / 2
    q = np.stack([np.zeros_like(t), np.zeros_like(t), np.sin(yaw / 2), np.cos(yaw / 2)], 1)
    return xyz, q


@pytest.mark.parametrize("t0", [1403636580.0, 0.0])
def test_trajectory_file_drives_the_generator(tmp_path, t0):
    t = np.arange(0, 401) / 100.0
    xyz, q = _curve(t)
    path = tmp_path / "walk.tum"
    write_tum(path, Trajectory(t0 + t, xyz, q))
    recipe = tiny(sequences={"walk": 5}, trajectory=str(path), preset="handheld")
    seq = load_sequence("synthetic", "walk", generate(tmp_path / "out", recipe)[0])
    assert len(seq.camera) == int((4.0 - 0.2) * 20)
    start = 0 if t0 else writer.EPOCH_NS
    file_t = (seq.camera.t_ns - start) / 1e9 - t0  # the file's clock is kept (or put at the epoch)
    want, want_q = _curve(file_t)
    poses = seq.frame_poses
    assert np.abs(poses.xyz - want).max() < 1e-4
    assert np.degrees(geometry.angle_between(poses.q, want_q)).max() < 0.01
    omega = seq.imu.gyro[:, 2] - writer.device_biases(recipe)[0][2]  # the bias (turn-on offset aside)
    assert np.median(omega) == pytest.approx(0.4, abs=0.01)  # yaw rate of the curve


def test_trajectory_mode_needs_every_sequence_to_have_one(tmp_path):
    t = np.arange(0, 401) / 100.0
    write_tum(tmp_path / "w.tum", Trajectory(t, *_curve(t)))
    recipe = tiny(sequences={"a": {"seed": 1, "trajectory": str(tmp_path / "w.tum")}, "b": 2})
    with pytest.raises(VibenchError, match="every sequence"):
        generate(tmp_path / "out", recipe)


# ----------------------------------------------------------------------------- recipes


def test_recipe_mapping_round_trip_and_errors():
    recipe = default_recipe("handheld", "fast")
    assert SynthRecipe.from_mapping(recipe.to_mapping()) == recipe
    assert list(recipe.sequences) == ["train_0", "train_1", "train_2", "train_3", "test_0", "test_1"]
    assert recipe.duration("train_0") == 60.0 and recipe.duration("test_1") == 30.0
    with pytest.raises(UnknownNameError, match="widht"):
        SynthRecipe.from_mapping({"widht": 32})
    with pytest.raises(UnknownNameError):
        SynthRecipe.from_mapping({"preset": "car"})
    with pytest.raises(VibenchError):
        SynthRecipe.from_mapping({"sequences": {"x": "one"}})


def test_recipe_from_dataset_config():
    cfg = types.SimpleNamespace(
        recipe={}, sequences={"train_0": "train_0", "extra": "extra_seq"}, rates={"camera": 10, "imu": 100}
    )
    recipe = recipe_from_config(cfg)
    assert list(recipe.sequences) == ["train_0", "extra_seq"]
    assert recipe.sequences["train_0"] == default_recipe().sequences["train_0"]
    assert recipe.camera_rate_hz == 10.0 and recipe.imu_rate_hz == 100.0
    cfg = types.SimpleNamespace(recipe={"width": 32, "sequences": {"s": 4}}, sequences={}, rates={})
    assert recipe_from_config(cfg).width == 32 and list(recipe_from_config(cfg).sequences) == ["s"]


def test_default_recipe_passes_share_the_route():
    recipe = default_recipe().replace(width=16, height=16)  # the same hall and route, small images
    world = build_world(recipe)
    assert len(world.scene.boxes) >= 3
    samples = world.route.samples(0.1)[:, :2]
    for name in recipe.sequences:
        tl = writer.timeline(recipe, world, name)
        st = writer.motion_of(recipe, world, name).state(tl.motion_time(tl.groundtruth_ns[::20]))
        gap = np.min(np.linalg.norm(st.p[:, None, :2] - samples[None], axis=2), axis=1)
        assert gap.max() < 0.5  # every pass stays near the shared route ...
        speed = np.linalg.norm(st.v, axis=1)
        assert 0.3 < speed.mean() < 1.1  # ... at MAV speeds
        assert world.scene.clearance(st.p).min() > 0.5  # and away from walls and boxes


# ----------------------------------------------------------------------------- back and forth


def _dense_curve_motion(seconds: float = 6.0):
    from vibench.data.synth.motion import TrajectoryMotion

    t = np.arange(0, int(seconds * 200) + 1) / 200.0
    xyz, q = _curve(t)
    return TrajectoryMotion(t, xyz, q)


def test_back_and_forth_turns_smoothly_at_the_ends_of_its_trajectory():
    from vibench.data.synth.back_and_forth import BackAndForth

    inner = _dense_curve_motion(6.0)
    motion = BackAndForth(inner, 30.0, start_s=2.0, turn_s=1.0)
    t = np.arange(0, 30.0, 0.001)
    phi, dphi, ddphi = motion.clock(t)
    reach = 0.5 * (1 - 2 / np.pi)  # a turn of 1 s stops this far from the file's end
    assert phi.min() == pytest.approx(reach, abs=1e-3) and phi.max() == pytest.approx(6 - reach, abs=1e-3)
    assert phi[0] == pytest.approx(2.0)  # start_s: where on the file the sequence starts
    assert np.abs(np.diff(phi)).max() <= 0.001 + 1e-9  # continuous, never faster than the file
    assert (
        np.abs(np.diff(dphi)).max() < 0.0032
    )  # the clock's rate turns (pi / turn_s at most), it never jumps
    assert np.allclose(np.gradient(phi, t)[1:-1], dphi[1:-1], atol=2e-3)
    assert np.abs(ddphi).max() == pytest.approx(np.pi, abs=1e-3)  # pi / turn_s at a turn's middle
    assert np.abs(np.diff(ddphi)).max() < 0.01  # and continuous: no step in the acceleration
    assert ((dphi > 0)[1:] != (dphi > 0)[:-1]).sum() == 5  # 30 s along a 6 s file: 5 turns
    state = motion.state(t)
    # the chain rule keeps velocity, acceleration and angular rate those of the poses
    assert np.abs(np.gradient(state.p, t, axis=0) - state.v)[1:-1].max() < 1e-3
    assert np.abs(np.gradient(state.v, t, axis=0) - state.a)[1:-1].max() < 0.05
    yaw_rate = state.w[:, 2]
    assert np.allclose(yaw_rate, 0.4 * dphi, atol=1e-3)  # the curve turns at 0.4 rad/s
    # a turn adds pi |v| / turn_s at most, |v| the speed near the file's ends
    speed = np.linalg.norm(inner.state(np.array([reach, 0.5, 5.5, 6 - reach])).v, axis=1).max()
    inner_acc = np.linalg.norm(inner.state(np.arange(reach, 6 - reach, 0.001)).a, axis=1).max()
    assert np.linalg.norm(state.a, axis=1).max() < inner_acc + np.pi * speed


def test_a_back_and_forth_imu_integrates_to_its_groundtruth_through_the_turns(tmp_path):
    t = np.arange(0, 801) / 200.0  # a 4 s file, driven for 9 s: two turns
    write_tum(tmp_path / "w.tum", Trajectory(t, *_curve(t)))
    recipe = tiny(
        sequences={"s": {"seed": 2, "duration_s": 9.0, "start_s": 1.0}},
        trajectory=str(tmp_path / "w.tum"),
        back_and_forth=True,
        imu_noise=False,
    )
    seq_dir = generate(tmp_path / "out", recipe)[0]
    seq = load_sequence("synthetic", "s", seq_dir)
    assert len(seq.camera) == 180  # 9 s at 20 Hz: longer than its file
    imu = seq.imu
    gt_ns, gt = read_gt(seq_dir)
    i0 = int(np.flatnonzero(gt_ns == imu.t_ns[0])[0])
    p0, q0, v0 = gt[i0, 0:3], gt[i0, [4, 5, 6, 3]], gt[i0, 7:10]
    ti = (imu.t_ns - imu.t_ns[0]) / 1e9
    p, _v, q = integrate(ti, imu.gyro, imu.accel, p0, v0, q0)
    k = int(np.flatnonzero(ti >= 8.5)[0])
    ref = seq.poses_at(imu.t_ns[k : k + 1])
    assert np.linalg.norm(p[k] - ref.xyz[0]) < 0.01
    assert np.degrees(geometry.angle_between(q[k], ref.q[0])) < 0.1
    file_t = np.arange(1.1, 3.5, 0.05)  # forward from start_s (+ the 0.1 s ground-truth pad) ...
    poses = seq.frame_poses
    assert np.abs(poses.xyz[: len(file_t)] - _curve(file_t)[0]).max() < 1e-3
    assert np.abs(poses.xyz[-1] - poses.xyz[0]).max() < 3.0  # ... and back along the same path


def test_start_s_needs_back_and_forth():
    with pytest.raises(VibenchError, match="start_s needs back_and_forth"):
        tiny(sequences={"a": {"seed": 1, "start_s": 3.0}})
    with pytest.raises(VibenchError, match="must not be negative"):
        tiny(sequences={"a": {"seed": 1, "start_s": -1.0}}, back_and_forth=True)


def test_the_euroc_sized_entry_has_euroc_shape(monkeypatch, tmp_path):
    from vibench.data.registry import get_dataset

    monkeypatch.setenv("VIBENCH_DATA", str(tmp_path))
    entry, euroc = get_dataset("synthetic-euroc"), get_dataset("euroc")
    assert list(entry.sequences) == list(euroc.sequences)
    extra = {"short"}  # experiments/scale.yaml's split: one test sequence, the others EuRoC's
    assert {
        t: {k: v for k, v in s.items() if k not in extra} for t, s in entry.splits.items()
    } == euroc.splits
    short = {t: s["short"] for t, s in entry.splits.items()}
    assert all(set(s.test) <= set(euroc.splits[t]["default"].test) for t, s in short.items())
    recipe = recipe_from_config(entry)
    assert (recipe.width, recipe.height, recipe.color, recipe.camera_rate_hz) == (752, 480, "gray", 20.0)
    assert recipe.imu_rate_hz == 200.0 and recipe.imu_noise and recipe.back_and_forth
    frames = sum(int(np.floor(recipe.duration(n) * 20 + 1e-9)) for n in recipe.sequences)
    assert frames == 27040  # EuRoC's ~27,000 camera frames
    assert recipe.trajectory == str(tmp_path / "euroc/V1_02_medium/mav0/state_groundtruth_estimate0/data.csv")
    with pytest.raises(VibenchError, match="no such file.*vibench data fetch euroc"):
        build_world(recipe)
