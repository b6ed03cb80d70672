from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vibench.trajectory import Trajectory, write_tum

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def shared(relpath: str) -> Path:
    """A file of ../shared/data, or skip the test when the shared data is absent."""
    path = SHARED_DATA / relpath
    if not path.exists():
        pytest.skip(f"shared data file {relpath} not present at {SHARED_DATA}")
    return path


@pytest.fixture(autouse=True)
def _isolate_plugins(monkeypatch):
    """Installed third-party plugins never leak into tests; every test gets a fresh manager."""
    from vibench import plugins

    monkeypatch.setenv("VIBENCH_LOAD_PLUGINS", "")
    monkeypatch.delenv("VIBENCH_STRICT_PLUGINS", raising=False)
    monkeypatch.setenv("TERMINAL_WIDTH", "200")
    plugins.reset()
    yield
    plugins.reset()


def smooth_trajectory(n: int = 500, rate: float = 20.0, t0: float = 1403715524.0,
                      seed: int = 0, scale: float = 3.0) -> Trajectory:
    """A smooth 6-DoF trajectory: a wandering 3-D curve with varying orientation."""
    rng = np.random.default_rng(seed)
    t = t0 + np.arange(n) / rate
    s = np.linspace(0.0, 1.0, n)
    freqs = rng.uniform(0.5, 2.0, size=3)
    phases = rng.uniform(0, 2 * np.pi, size=3)
    xyz = scale * np.stack([np.sin(2 * np.pi * f * s + p) for f, p in zip(freqs, phases)], axis=1)
    xyz[:, 2] *= 0.3
    rotvec = np.stack([0.4 * np.sin(3 * s + 1), 0.3 * np.cos(2 * s), 2.5 * np.sin(1.3 * s + 0.2)], 1)
    q = Rotation.from_rotvec(rotvec).as_quat()
    return Trajectory(t, xyz, q)


def perturb(traj: Trajectory, seed: int = 1, pos_noise: float = 0.05, rot_noise: float = 0.02,
            transform: bool = True, scale: float = 1.0) -> Trajectory:
    """A noisy estimate of ``traj``, optionally in another frame and scale."""
    rng = np.random.default_rng(seed)
    xyz = traj.xyz + rng.normal(0, pos_noise, traj.xyz.shape)
    noise = Rotation.from_rotvec(rng.normal(0, rot_noise, (len(traj), 3)))
    rot = noise * Rotation.from_quat(traj.q)
    if transform:
        g = Rotation.from_rotvec([0.2, -0.1, 1.1])
        xyz = scale * g.apply(xyz) + np.array([1.0, -2.0, 0.5])
        rot = g * rot
    return Trajectory(traj.t.copy(), xyz, rot.as_quat())


def write(tmp_path: Path, name: str, traj: Trajectory, meta: dict | None = None) -> Path:
    path = tmp_path / name
    write_tum(path, traj, meta)
    return path


@pytest.fixture
def pair_files(tmp_path):
    """A reference (200 Hz) and a noisy, transformed estimate (20 Hz, jittered stamps)."""
    ref = smooth_trajectory(n=4000, rate=200.0)
    est_full = perturb(ref)
    idx = np.arange(3, 4000, 10)
    est = est_full.subset(idx)
    jitter = np.random.default_rng(5).uniform(-0.002, 0.002, len(idx))
    est = Trajectory(est.t + jitter, est.xyz, est.q)
    return write(tmp_path, "ref.txt", ref), write(tmp_path, "est.txt", est)




def write_euroc_sequence(root, name, *, seconds=4.0, cam_rate=20.0, imu_rate=200.0, gt_offset=0.0,
                         images=True, drop_image=None):
    import cv2

    mav0 = root / name / "mav0"
    t0 = 1403715273262142976
    gt = smooth_trajectory(n=int(seconds * 200) + 40, rate=200.0)
    gt_ns = t0 - 100_000_000 + int(gt_offset * 1e9) + np.arange(len(gt)) * 5_000_000
    (mav0 / "state_groundtruth_estimate0").mkdir(parents=True)
    rows = ["#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
            "q_RS_z [], v_x, v_y, v_z, bw_x, bw_y, bw_z, ba_x, ba_y, ba_z"]
    for ns, p, q in zip(gt_ns.tolist(), gt.xyz.tolist(), gt.q.tolist()):
        rows.append(",".join([str(ns), *map(repr, p), repr(q[3]), *map(repr, q[:3])] + ["0"] * 9))
    (mav0 / "state_groundtruth_estimate0" / "data.csv").write_text("\n".join(rows) + "\n")
    imu_dir = mav0 / "imu0"
    imu_dir.mkdir()
    n_imu = int(seconds * imu_rate)
    imu_ns = t0 + np.round(np.arange(n_imu) * 1e9 / imu_rate).astype(np.int64)
    lines = ["#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z"]
    lines += [f"{ns},0.1,0.2,0.3,0.0,0.0,9.81" for ns in imu_ns]
    (imu_dir / "data.csv").write_text("\n".join(lines) + "\n")
    (imu_dir / "sensor.yaml").write_text("%YAML:1.0\nsensor_type: imu\nrate_hz: 200\n")
    cam = mav0 / "cam0"
    (cam / "data").mkdir(parents=True)
    cam_ns = t0 + np.round(np.arange(int(seconds * cam_rate)) * 1e9 / cam_rate).astype(np.int64)
    lines = ["#timestamp [ns],filename"]
    rng = np.random.default_rng(0)
    for k, ns in enumerate(cam_ns):
        lines.append(f"{ns},{ns}.png")
        if images and k != drop_image:
            cv2.imwrite(str(cam / "data" / f"{ns}.png"), rng.integers(0, 255, (8, 8), dtype=np.uint8))
    (cam / "data.csv").write_text("\n".join(lines) + "\n")
    (cam / "sensor.yaml").write_text("%YAML:1.0\nrate_hz: 20\nresolution: [8, 8]\n"
                                     "intrinsics: [8.0, 8.0, 4.0, 4.0]\n")
    return mav0


def write_tiny_dataset(tmp_path, name: str = "tiny", sequences=("s1", "s2"), **kw) -> Path:
    """A tiny EuRoC-layout dataset and a datasets.yaml naming it; returns the yaml path."""
    root = tmp_path / name
    for seq in sequences:
        write_euroc_sequence(root, seq, **kw)
    train, test = list(sequences[:-1]), [sequences[-1]]
    path = tmp_path / f"{name}.yaml"
    path.write_text(
        f"datasets:\n  {name}:\n    loader: euroc\n    root: {root}\n"
        "    rates: {camera: 20, imu: 200, groundtruth: 200}\n"
        f"    sequences: {list(sequences)}\n"
        f"    splits:\n      apr: {{default: {{train: {train}, test: {test}}}}}\n"
        f"      rpr: {{default: {{train: {train}, test: {test}}}}}\n")
    return path


os.environ.setdefault("VIBENCH_LOAD_PLUGINS", "")
