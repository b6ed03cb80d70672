"""Training samples, validation carve-out, normalisation statistics and the image cache, on a tiny
EuRoC-layout sequence written to a temporary folder (40 frames of 32x24 PNGs at 20 Hz, IMU and
17-column ground truth at 200 Hz from an analytic trajectory)."""

from __future__ import annotations

import json
import os
import pickle
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from vibench import geometry
from vibench import samples as S
from vibench.data.euroc import load_sequence
from vibench.errors import InputFileError, UnknownNameError, VibenchError
from vibench.samples import cache as cache_mod
from vibench.samples.corruptions import parse_corruption

T0 = 1_403_715_524_000_000_000  # ns; beyond float64 integer precision, as EuRoC stamps
IMU_PERIOD = 5_000_000  # 200 Hz
CAM_PERIOD = 50_000_000  # 20 Hz
IMU_LEAD = 100  # IMU samples before the first frame: windows of the first frames are padded
CAM_OFFSET = 2_500_000  # frames fall between IMU samples
N_FRAMES = 40
IMG_W, IMG_H = 32, 24
SIZE = (16, 12)  # working size (width, height)
VAL_GYRO = 50.0  # IMU value after the last training frame (proves stats ignore it)
VAL_PIXEL = 250  # pixel value of validation frames


@dataclass
class Tiny:
    root: Path
    cam_t: np.ndarray
    imu_t: np.ndarray
    imu: np.ndarray  # (M, 6) gyro, accel as written


def _pose(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    xyz = np.stack([np.sin(0.5 * t), np.cos(0.3 * t), 0.1 * t], axis=1)
    rotvec = np.stack([0.2 * np.sin(t), 0.1 * np.cos(0.5 * t), 2.0 * t], axis=1)
    return xyz, Rotation.from_rotvec(rotvec).as_quat()  # xyzw, some with w < 0


def _image(k: int, n_train: int) -> np.ndarray:
    if k >= n_train:
        return np.full((IMG_H, IMG_W), VAL_PIXEL, dtype=np.uint8)
    y, x = np.mgrid[0:IMG_H, 0:IMG_W]
    return ((x * 5 + y * 3 + k * 7) % 180).astype(np.uint8)


def write_tiny(root: Path, n_frames: int = N_FRAMES, camera: bool = True) -> Tiny:
    """A EuRoC-layout sequence under ``root`` (``root/mav0/...``)."""
    n_train = n_frames - round(0.1 * n_frames)
    mav0 = root / "mav0"
    cam_t = T0 + IMU_LEAD * IMU_PERIOD + CAM_OFFSET + CAM_PERIOD * np.arange(n_frames, dtype=np.int64)
    n_imu = IMU_LEAD + n_frames * 10 + 100
    imu_t = T0 + IMU_PERIOD * np.arange(n_imu, dtype=np.int64)
    m = np.arange(n_imu, dtype=np.float64)
    imu = np.stack([1e-3 * m, 2e-3 * m, -1e-3 * m, 9.81 + 0 * m, 1e-2 * m, -1e-2 * m], axis=1)
    imu[imu_t > cam_t[n_train - 1], :3] = VAL_GYRO
    (mav0 / "imu0").mkdir(parents=True)
    with open(mav0 / "imu0" / "data.csv", "w") as fh:
        fh.write("#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z\n")
        fh.writelines(
            f"{t}," + ",".join(f"{v:.9g}" for v in row) + "\n" for t, row in zip(imu_t, imu, strict=False)
        )
    gt_t = imu_t[:-1] + 1_000_000
    xyz, q = _pose((gt_t - T0) / 1e9)
    (mav0 / "state_groundtruth_estimate0").mkdir()
    with open(mav0 / "state_groundtruth_estimate0" / "data.csv", "w") as fh:
        fh.write("#timestamp, p_x, p_y, p_z, q_w, q_x, q_y, q_z, v(3), b_w(3), b_a(3)\n")
        for t, p, qq in zip(gt_t, xyz, q, strict=False):
            vals = [*p, qq[3], qq[0], qq[1], qq[2]] + [0.0] * 9
            fh.write(f"{t}," + ",".join(f"{v:.12g}" for v in vals) + "\n")
    if camera:
        (mav0 / "cam0" / "data").mkdir(parents=True)
        with open(mav0 / "cam0" / "data.csv", "w") as fh:
            fh.write("#timestamp [ns],filename\n")
            for k, t in enumerate(cam_t):
                cv2.imwrite(str(mav0 / "cam0" / "data" / f"{t}.png"), _image(k, n_train))
                fh.write(f"{t},{t}.png\n")
    return Tiny(root, cam_t, imu_t, np.loadtxt(mav0 / "imu0" / "data.csv", delimiter=",")[:, 1:])


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("VIBENCH_CACHE", str(folder))
    return folder


@pytest.fixture
def tiny(tmp_path, cache_dir) -> Tiny:
    return write_tiny(tmp_path / "SEQ")


def seq_of(tiny: Tiny, name: str = "SEQ"):
    return load_sequence("tiny", name, tiny.root)


def data_of(tiny: Tiny, **kw) -> S.SequenceData:
    return S.SequenceData(seq_of(tiny), images=S.ImageOptions(size=SIZE, **kw))


def decoded(tiny: Tiny, k: int, size=SIZE) -> np.ndarray:
    path = tiny.root / "mav0" / "cam0" / "data" / f"{tiny.cam_t[k]}.png"
    return cv2.resize(cv2.imread(str(path), cv2.IMREAD_GRAYSCALE), size, interpolation=cv2.INTER_AREA)


IDENTITY = S.NormStats.identity(1)


def relative_labels(p, q, a, b):
    dp, dq = geometry.relative(p[a], q[a], p[b], q[b])
    return dp, geometry.canonical(dq)


# ----------------------------------------------------------------------------- frames and labels


def test_frame_clock_is_the_camera_frames_with_canonical_gt(tiny):
    seq = seq_of(tiny)
    clock = S.frame_clock(seq)
    np.testing.assert_array_equal(clock.t_ns, tiny.cam_t)
    np.testing.assert_array_equal(clock.image_rows, np.arange(N_FRAMES))
    np.testing.assert_allclose(clock.p, seq.frame_poses.xyz)
    assert (clock.q[:, 3] >= 0).all()
    assert (seq.frame_poses.q[:, 3] < 0).any()  # the fixture does exercise the sign
    np.testing.assert_allclose(geometry.angle_between(clock.q, seq.frame_poses.q), 0, atol=1e-7)


def test_rpr_v_pairs_images_and_labels(tiny):
    data = data_of(tiny)
    ds = S.RprVisualSamples(data, stats=IDENTITY)
    assert len(ds) == N_FRAMES - 1
    seq = seq_of(tiny)
    p, q = seq.frame_poses.xyz, seq.frame_poses.q
    for i in (0, 7, N_FRAMES - 2):
        item = ds[i]
        assert item["images"].shape == (2, 1, SIZE[1], SIZE[0]) and item["images"].dtype == torch.float32
        np.testing.assert_array_equal(item["index"].numpy(), [i, i + 1])
        np.testing.assert_array_equal(item["t_ns"].numpy(), tiny.cam_t[[i, i + 1]])
        dp, dq = relative_labels(p, q, i, i + 1)
        assert item["dp"].dtype == torch.float32 and item["dq"].shape == (4,)
        np.testing.assert_allclose(item["dp"].numpy(), dp, atol=1e-6)
        np.testing.assert_allclose(item["dq"].numpy(), dq, atol=1e-6)
        assert item["dq"][3] >= 0
        for j, k in enumerate((i, i + 1)):
            np.testing.assert_allclose(item["images"][j, 0].numpy(), decoded(tiny, k) / 255.0, atol=1e-6)


def test_images_are_normalised_with_the_given_stats(tiny):
    data = data_of(tiny)
    stats = S.NormStats((0.25,), (0.5,), position_mean=(0.0,) * 3, position_std=(1.0,) * 3)
    item = S.AprSamples(data, stats=stats)[3]
    np.testing.assert_allclose(item["image"][0].numpy(), (decoded(tiny, 3) / 255.0 - 0.25) / 0.5, atol=1e-5)


def mapnet_indices(c: int, steps: int, gap: int, lo: int, hi: int) -> list[int]:
    """MF.get_indices written out: offsets 0, k, 2k, ... re-centred on the middle, clamped."""
    offsets = [j * gap for j in range(steps)]
    mid = offsets[steps // 2]
    return [min(max(c + o - mid, lo), hi - 1) for o in offsets]


@pytest.mark.parametrize("steps,gap", [(3, 2), (4, 3), (2, 1), (1, 5)])
def test_apr_tuples_follow_mapnet_indices_clamped_to_the_range(tiny, steps, gap):
    data = data_of(tiny)
    frames = range(5, 30)
    ds = S.AprSamples(data, frames, stats=IDENTITY, steps=steps, gap=gap)
    assert len(ds) == len(frames)
    for idx in range(len(ds)):
        item = ds[idx]
        want = mapnet_indices(frames.start + idx, steps, gap, frames.start, frames.stop)
        assert item["index"].tolist() == want
        assert item["images"].shape == (steps, 1, SIZE[1], SIZE[0])
        np.testing.assert_allclose(item["p"].numpy(), data.clock.p[want], atol=1e-6)
        np.testing.assert_allclose(item["q"].numpy(), data.clock.q[want], atol=1e-6)
    assert ds[0]["index"].min() == frames.start and ds[len(ds) - 1]["index"].max() == frames.stop - 1


def test_apr_single_image(tiny):
    ds = S.AprSamples(data_of(tiny), stats=IDENTITY)
    item = ds[-1]
    assert item["image"].shape == (1, SIZE[1], SIZE[0])
    assert item["p"].shape == (3,) and item["q"].shape == (4,) and item["index"].item() == N_FRAMES - 1
    assert item["t_ns"].item() == tiny.cam_t[-1]
    with pytest.raises(IndexError):
        ds[N_FRAMES]


def test_causal_imu_window_ends_at_the_later_frame_and_matches_the_csv(tiny):
    data = S.SequenceData(seq_of(tiny), images=None)
    ds = S.RprInertialSamples(data, stats=IDENTITY, imu_window="causal")
    assert len(ds) == N_FRAMES - 1
    for i in range(len(ds)):
        item = ds[i]
        t_b = tiny.cam_t[i + 1]
        e = int(np.flatnonzero(tiny.imu_t <= t_b)[-1])
        assert tiny.imu_t[e] <= t_b < tiny.imu_t[e + 1]
        assert item["gyro"].shape == (200, 3) and item["accel"].shape == (200, 3)
        idx = np.arange(e - 199, e + 1)
        valid = idx >= 0
        np.testing.assert_array_equal(item["imu_valid"].numpy(), valid)
        src = tiny.imu[np.maximum(idx, 0)]
        np.testing.assert_allclose(item["gyro"].numpy(), src[:, :3], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(item["accel"].numpy(), src[:, 3:], rtol=1e-6, atol=1e-7)
    first = ds[0]  # frame 1 ends at IMU sample 110: 89 samples padded with sample 0
    assert int((~first["imu_valid"]).sum()) == 89
    np.testing.assert_allclose(first["gyro"][:90].numpy(), np.repeat(tiny.imu[:1, :3], 90, 0), atol=1e-7)
    assert ds[20]["imu_valid"].all()


def test_centred_imu_window_is_the_default_and_surrounds_the_interval(tiny):
    data = S.SequenceData(seq_of(tiny), images=None)
    ds = S.RprInertialSamples(data, stats=IDENTITY)
    assert ds.imu_window == "centred" == S.DEFAULT_IMU_WINDOW
    for i in range(len(ds)):
        item = ds[i]
        t_a, t_b = tiny.cam_t[i], tiny.cam_t[i + 1]
        c = int(np.flatnonzero(tiny.imu_t <= (t_a + t_b) // 2)[-1])
        idx = np.arange(c - 99, c + 101)
        # the interval lies in the middle: past and future readings around it
        stamps = tiny.imu_t[idx]
        assert np.flatnonzero((stamps > t_a) & (stamps <= t_b)).tolist() == list(range(95, 105))
        assert item["imu_valid"].all()
        np.testing.assert_allclose(item["gyro"].numpy(), tiny.imu[idx, :3], rtol=1e-6, atol=1e-7)
    # frames 0 and 1 lie at samples 100.5 and 110.5: the midpoint sample 105 sits at position 99
    assert ds[0]["imu_valid"].all()
    np.testing.assert_allclose(ds[0]["gyro"].numpy(), tiny.imu[6:206, :3], rtol=1e-6, atol=1e-7)
    with pytest.raises(UnknownNameError, match="imu_window"):
        S.RprInertialSamples(data, stats=IDENTITY, imu_window="centered")


def test_centred_window_is_the_imunet_reference_window():
    # jpsml/6-DOF-Inertial-Odometry load_dataset_6d_quat: x = samples [idx+1, idx+201) for the
    # label pair (idx+95, idx+105), frames on the 200 Hz IMU grid 10 samples apart
    imu_t = T0 + IMU_PERIOD * np.arange(2000, dtype=np.int64)
    idx = np.arange(0, 1700, 10)
    starts = S.imu_window_starts(imu_t, imu_t[idx + 95], imu_t[idx + 105])
    np.testing.assert_array_equal(starts, idx + 1)
    causal = S.imu_window_starts(imu_t, imu_t[idx + 95], imu_t[idx + 105], mode="causal")
    np.testing.assert_array_equal(causal, idx + 105 - 199)
    # at the end of the stream indices are clamped to the last sample and marked invalid
    got, valid = S.window_indices(1900, 200, 2000)
    assert got[-1] == 1999 and got[99] == 1999 and got[98] == 1998
    assert valid.tolist() == [True] * 100 + [False] * 100


def test_rpr_i_labels_and_imu_normalisation(tiny):
    seq = seq_of(tiny)
    data = S.SequenceData(seq, images=None)
    stats = S.NormStats(
        gyro_mean=(1.0, 2.0, 3.0),
        gyro_std=(2.0, 2.0, 4.0),
        accel_mean=(9.0, 0.0, 0.0),
        accel_std=(1.0, 0.5, 0.5),
    )
    item = S.RprInertialSamples(data, stats=stats, imu_window="causal")[25]
    e = int(np.flatnonzero(tiny.imu_t <= tiny.cam_t[26])[-1])
    raw = tiny.imu[e - 199 : e + 1]
    np.testing.assert_allclose(item["gyro"].numpy(), (raw[:, :3] - [1, 2, 3]) / [2, 2, 4], atol=1e-5)
    np.testing.assert_allclose(item["accel"].numpy(), (raw[:, 3:] - [9, 0, 0]) / [1, 0.5, 0.5], atol=1e-5)
    dp, dq = relative_labels(seq.frame_poses.xyz, seq.frame_poses.q, 25, 26)
    np.testing.assert_allclose(item["dp"].numpy(), dp, atol=1e-6)
    np.testing.assert_allclose(item["dq"].numpy(), dq, atol=1e-6)


def test_inertial_only_sequence_uses_a_virtual_frame_clock(tmp_path, cache_dir):
    tiny = write_tiny(tmp_path / "IO", camera=False)
    seq = seq_of(tiny, "IO")
    assert not seq.has_camera
    gt_t = seq.groundtruth.t_ns
    for rate, period in ((20.0, CAM_PERIOD), (10.0, 100_000_000)):
        data = S.SequenceData(seq, images=S.ImageOptions(size=SIZE), virtual_rate_hz=rate)
        assert data.clock.virtual and not data.has_images
        t = data.clock.t_ns
        assert t[0] == gt_t[0] and t[-1] <= gt_t[-1] < t[-1] + period
        assert (np.diff(t) == period).all()
        ds = S.RprInertialSamples(data, stats=IDENTITY, imu_window="causal")
        assert len(ds) == len(t) - 1
        truth = seq.poses_at(t)
        item = ds[len(ds) // 2]
        a, b = item["index"].tolist()
        dp, dq = relative_labels(truth.xyz, truth.q, a, b)
        np.testing.assert_allclose(item["dp"].numpy(), dp, atol=1e-6)
        np.testing.assert_allclose(item["dq"].numpy(), dq, atol=1e-6)
        e = int(np.flatnonzero(tiny.imu_t <= t[b])[-1])
        np.testing.assert_allclose(item["gyro"][-1].numpy(), tiny.imu[e, :3], atol=1e-7)
    with pytest.raises(VibenchError, match="need camera images"):
        S.AprSamples(data, stats=IDENTITY)


def test_fusion_samples_hold_frames_windows_and_both_labels(tiny):
    data = data_of(tiny)
    ds = S.FusionSamples(data, stats=IDENTITY, steps=3, gap=2)
    rpr_i = S.RprInertialSamples(data, stats=IDENTITY, imu_window="causal")
    causal = S.FusionSamples(data, stats=IDENTITY, steps=3, gap=2, imu_window="causal")[10]
    assert len(ds) == N_FRAMES
    item = ds[10]
    ks = item["index"].numpy()
    assert ks.tolist() == [8, 10, 12]
    assert item["images"].shape == (3, 1, SIZE[1], SIZE[0])
    assert item["p"].shape == (3, 3) and item["q"].shape == (3, 4)
    assert item["dp"].shape == (2, 3) and item["dq"].shape == (2, 4)
    assert item["gyro"].shape == (2, 200, 3) and item["imu_valid"].shape == (2, 200)
    for j in range(2):
        dp, dq = relative_labels(data.clock.p, data.clock.q, ks[j], ks[j + 1])
        np.testing.assert_allclose(item["dp"][j].numpy(), dp, atol=1e-6)
        np.testing.assert_allclose(item["dq"][j].numpy(), dq, atol=1e-6)
        # the window of (a, b) is centred on the middle of (a, b) (here two frames apart)
        c = int(np.flatnonzero(tiny.imu_t <= (tiny.cam_t[ks[j]] + tiny.cam_t[ks[j + 1]]) // 2)[-1])
        np.testing.assert_allclose(item["gyro"][j].numpy(), tiny.imu[c - 99 : c + 101, :3], atol=1e-7)
        # causal: it ends at b's stamp, the same as the causal RPR_I window ending at b
        np.testing.assert_array_equal(causal["gyro"][j].numpy(), rpr_i[ks[j + 1] - 1]["gyro"].numpy())
    per_frame = S.FusionSamples(data, stats=IDENTITY, steps=3, gap=2, imu_per_frame=True)[10]
    for j, k in enumerate(ks):  # one window per frame, centred on the frame's stamp
        c = int(np.flatnonzero(tiny.imu_t <= tiny.cam_t[k])[-1])
        np.testing.assert_allclose(per_frame["gyro"][j].numpy(), tiny.imu[c - 99 : c + 101, :3], atol=1e-7)
    np.testing.assert_allclose(item["p"].numpy(), data.clock.p[ks], atol=1e-6)
    edge = ds[0]  # clamped tuple (0, 0, 2): a repeated frame has identity relative pose
    assert edge["index"].tolist() == [0, 0, 2]
    np.testing.assert_allclose(edge["dp"][0].numpy(), 0, atol=1e-7)
    np.testing.assert_allclose(edge["dq"][0].numpy(), [0, 0, 0, 1], atol=1e-7)
    with pytest.raises(VibenchError, match="steps >= 2"):
        S.FusionSamples(data, stats=IDENTITY, steps=1)


def test_rpr_v_with_imu_adds_the_interval_window(tiny):
    data = data_of(tiny)
    item = S.RprVisualSamples(data, stats=IDENTITY, with_imu=True)[12]
    ref = S.RprInertialSamples(data, stats=IDENTITY)[12]
    for key in ("gyro", "accel", "imu_valid", "dp", "dq"):
        assert torch.equal(item[key], ref[key])


# ----------------------------------------------------------------------------- split and stats


@pytest.mark.parametrize("n", [40, 25, 11, 3])
def test_validation_is_the_last_tenth_contiguous_and_disjoint(n):
    train, val = S.carve_validation(n)
    assert train.start == 0 and train.stop == val.start and val.stop == n
    assert set(train).isdisjoint(val)
    assert len(val) == max(1, int(np.floor(0.1 * n + 0.5)))
    assert S.carve_validation(n, 0.0) == (range(n), range(n, n))
    with pytest.raises(VibenchError, match="nothing left to train"):
        S.carve_validation(1)


def test_training_datasets_carve_each_sequence(tmp_path, cache_dir):
    a = write_tiny(tmp_path / "A")
    b = write_tiny(tmp_path / "B", n_frames=30)
    seqs = [seq_of(a, "A"), seq_of(b, "B")]
    splits = S.split_validation(seqs)
    assert [(s.train, s.val) for s in splits] == [(range(36), range(36, 40)), (range(27), range(27, 30))]
    out = S.training_datasets("rpr_v", seqs, image=S.ImageOptions(size=SIZE))
    assert len(out.train) == 35 + 26 and len(out.val) == 3 + 2
    train_idx = [out.train[i]["index"] for i in range(len(out.train))]
    val_idx = [out.val[i]["index"] for i in range(len(out.val))]
    assert max(int(t.max()) for t in train_idx[:35]) == 35  # sequence A's last training frame
    assert sorted({int(v) for t in val_idx[:3] for v in t}) == [36, 37, 38, 39]
    assert sorted({int(v) for t in val_idx[3:] for v in t}) == [27, 28, 29]
    apr = S.training_datasets("apr", seqs, image=S.ImageOptions(size=SIZE), steps=3, gap=5)
    assert max(int(apr.train[i]["index"].max()) for i in range(36)) == 35


def test_stats_come_from_the_training_split_only(tiny):
    data = data_of(tiny)
    train, _ = S.carve_validation(len(data))
    stats = S.compute_stats([data], [train], imu_window="causal")
    pixels = np.stack([decoded(tiny, k) for k in train]) / 255.0
    np.testing.assert_allclose(stats.image_mean, [pixels.mean()], rtol=1e-9)
    np.testing.assert_allclose(stats.image_std, [pixels.std()], rtol=1e-9)
    everything = np.stack([decoded(tiny, k) for k in range(len(data))]) / 255.0
    assert abs(everything.mean() - pixels.mean()) > 0.05  # val frames (all 250) would show
    # IMU: exactly the samples the causal training windows read, none after the last training frame
    first = int(np.flatnonzero(tiny.imu_t <= tiny.cam_t[1])[-1]) - 199
    last = int(np.flatnonzero(tiny.imu_t <= tiny.cam_t[train.stop - 1])[-1])
    used = tiny.imu[max(first, 0) : last + 1]
    assert (used[:, :3] != VAL_GYRO).all() and (tiny.imu[last + 1 :, :3] == VAL_GYRO).all()
    np.testing.assert_allclose(stats.gyro_mean, used[:, :3].mean(0), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(stats.gyro_std, used[:, :3].std(0), rtol=1e-7)
    np.testing.assert_allclose(stats.accel_mean, used[:, 3:].mean(0), rtol=1e-9, atol=1e-12)
    std_a = used[:, 3:].std(0)
    np.testing.assert_allclose(stats.accel_std, np.where(std_a < 1e-8, 1.0, std_a), rtol=1e-6)
    np.testing.assert_allclose(stats.position_mean, data.clock.p[train].mean(0), rtol=1e-9)
    np.testing.assert_allclose(stats.position_std, data.clock.p[train].std(0), rtol=1e-7)
    assert (stats.n_images, stats.n_imu, stats.n_frames) == (len(train), len(used), len(train))
    # training_datasets computes exactly these
    out = S.training_datasets("apr", [seq_of(tiny)], image=S.ImageOptions(size=SIZE), imu_window="causal")
    assert out.stats == stats
    # centred windows read half a window past each end of the training intervals
    centred = S.compute_stats([data], [train])
    c_first = int(np.flatnonzero(tiny.imu_t <= (tiny.cam_t[0] + tiny.cam_t[1]) // 2)[-1]) - 99
    c_last = (
        int(np.flatnonzero(tiny.imu_t <= (tiny.cam_t[train.stop - 2] + tiny.cam_t[train.stop - 1]) // 2)[-1])
        + 100
    )
    used = tiny.imu[c_first : c_last + 1]
    assert (used[:, :3] == VAL_GYRO).sum() > 0  # the centred windows read into the validation span
    np.testing.assert_allclose(centred.gyro_mean, used[:, :3].mean(0), rtol=1e-9, atol=1e-12)
    assert centred.n_imu == len(used)
    assert S.training_datasets("apr", [seq_of(tiny)], image=S.ImageOptions(size=SIZE)).stats == centred


def test_stats_round_trip_through_json():
    stats = S.NormStats(
        (0.5,),
        (0.2,),
        (0.1, 0.2, 0.3),
        (1.0, 1.0, 2.0),
        (0.0, 0.0, 9.8),
        (1.0, 1.0, 1.0),
        (1.0, 2.0, 3.0),
        (4.0, 5.0, 6.0),
        10,
        2000,
        10,
    )
    assert S.NormStats.from_dict(json.loads(json.dumps(stats.to_dict()))) == stats
    with pytest.raises(VibenchError, match="unknown keys"):
        S.NormStats.from_dict({"image_mean": [0.1], "bogus": 1})
    np.testing.assert_allclose(
        stats.denormalize_position(stats.normalize_position([1.0, 7.0, 3.0])), [1.0, 7.0, 3.0]
    )
    with pytest.raises(VibenchError, match="no IMU statistics"):
        S.NormStats((0.5,), (0.2,)).normalize_imu(np.zeros((2, 3)), np.zeros((2, 3)))


# ----------------------------------------------------------------------------- building


def test_concat_over_sequences_and_dataloader(tmp_path, cache_dir):
    a, b = write_tiny(tmp_path / "A"), write_tiny(tmp_path / "B", n_frames=20)
    data = [S.SequenceData(seq_of(t, n), images=S.ImageOptions(size=SIZE)) for t, n in ((a, "A"), (b, "B"))]
    ds = S.concat([S.make_dataset("rpr_v", d, stats=IDENTITY) for d in data])
    assert len(ds) == 39 + 19
    assert ds[39]["index"].tolist() == [0, 1] and ds[39]["t_ns"][0] == b.cam_t[0]
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=8, shuffle=False)))
    assert batch["images"].shape == (8, 2, 1, SIZE[1], SIZE[0]) and batch["dp"].shape == (8, 3)
    with pytest.raises(UnknownNameError, match="did you mean 'rpr_v'"):
        S.make_dataset("rpr-v", data[0], stats=IDENTITY)


def test_sequence_datasets_cover_whole_sequences_with_run_stats(tiny):
    stats = S.training_datasets("fusion", [seq_of(tiny)], image=S.ImageOptions(size=SIZE)).stats
    (ds,) = S.sequence_datasets(
        "fusion", [seq_of(tiny)], stats=stats, image=S.ImageOptions(size=SIZE), steps=3, corruption="blur:3"
    )
    assert len(ds) == N_FRAMES and ds.frames == range(N_FRAMES) and ds.stats is stats
    assert ds[N_FRAMES - 1]["index"].tolist() == [N_FRAMES - 2, N_FRAMES - 1, N_FRAMES - 1]
    clean = S.make_dataset("fusion", ds.data, stats=stats, steps=3)[5]
    assert not torch.equal(ds[5]["images"], clean["images"])
    assert torch.equal(ds[5]["gyro"], clean["gyro"])


def test_cache_build_reports_progress(tiny):
    seen = []
    S.SequenceData(seq_of(tiny), images=S.ImageOptions(size=SIZE), progress=lambda i, n: seen.append((i, n)))
    assert seen[0] == (1, N_FRAMES) and seen[-1] == (N_FRAMES, N_FRAMES)


def test_datasets_pickle_for_dataloader_workers(tiny):
    ds = S.FusionSamples(data_of(tiny), stats=IDENTITY, steps=3)
    ds[0]  # memmap opened; pickling must not copy it
    blob = pickle.dumps(ds)
    assert len(blob) < 200_000
    again = pickle.loads(blob)
    for key, value in ds[5].items():
        assert torch.equal(value, again[5][key])


def test_decoding_path_gives_the_cached_samples(tiny):
    cached = S.AprSamples(data_of(tiny), stats=IDENTITY, steps=3)
    plain = S.AprSamples(data_of(tiny, cache=False), stats=IDENTITY, steps=3)
    assert isinstance(plain.data.images, cache_mod.DecodedImages)
    assert torch.equal(cached[4]["images"], plain[4]["images"])


def test_corruption_at_load_time_is_deterministic(tiny):
    data = data_of(tiny)
    clean = S.RprVisualSamples(data, stats=IDENTITY)[6]["images"]
    one = S.RprVisualSamples(data, stats=IDENTITY, corruption="salt_pepper:4")[6]["images"]
    parsed = parse_corruption("salt_pepper:4")
    two = S.RprVisualSamples(data, stats=IDENTITY, corruption=parsed)[6]["images"]
    assert torch.equal(one, two) and not torch.equal(one[0], clean[0])
    last = S.RprVisualSamples(data, stats=IDENTITY, corruption="occlusion:5", corrupt="last")[6]["images"]
    assert torch.equal(last[0], clean[0]) and float(last[1].abs().max()) == 0.0
    other = S.AprSamples(data, stats=IDENTITY, corruption="other_image:1.0")[6]["image"]
    matches = [k for k in range(N_FRAMES) if np.allclose(other[0].numpy(), decoded(tiny, k) / 255.0)]
    assert matches and 6 not in matches


def test_each_frame_is_corrupted_once_and_as_a_direct_call_would(tiny):
    """Neighbouring samples share frames (a fusion window of 3 shares 2 with the next one): the
    corruption runs once per camera row, and every sample equals the uncached corruption's."""
    data = data_of(tiny)
    parsed = parse_corruption("blur:3")
    calls: list[int] = []

    def counting(image, *, key=0, pool=None):
        calls.append(key)
        return parsed(image, key=key, pool=pool)

    ds = S.FusionSamples(data, stats=IDENTITY, steps=3, gap=1, corruption=counting)
    items = [ds[i] for i in range(len(ds))]
    assert sorted(calls) == sorted(set(calls)) and len(set(calls)) == N_FRAMES  # once per frame
    from vibench.samples.datasets import CorruptedFrames
    from vibench.samples.normalization import normalize_image

    for i in (0, 5, N_FRAMES - 1):
        rows = [int(ds._rows[int(k)]) for k in items[i]["index"].numpy()]
        direct = [parsed(ds._store[r], key=r, pool=ds._store) for r in rows]
        expected = np.stack([normalize_image(im, ds._scale, ds._offset) for im in direct])
        np.testing.assert_array_equal(items[i]["images"].numpy(), expected)
    tight = CorruptedFrames(counting, None, budget=1)  # a budget below one frame keeps one
    image = ds._store[0]
    tight(0, image), tight(1, image), tight(0, image)
    assert len(tight.frames) == 1 and tight.misses == 3


# ----------------------------------------------------------------------------- cache


def paths_of(tiny: Tiny) -> list[Path]:
    return seq_of(tiny).camera.paths


def test_cache_is_built_once_and_reused(tiny, cache_dir, monkeypatch):
    first = cache_mod.cached_images(paths_of(tiny), key="tiny/SEQ", size=SIZE)
    assert first.path.parent == cache_dir and first.path.suffix == ".npy"
    arr = np.load(first.path, mmap_mode="r")
    assert isinstance(arr, np.memmap) and arr.shape == (N_FRAMES, SIZE[1], SIZE[0], 1)
    np.testing.assert_array_equal(arr[3, :, :, 0], decoded(tiny, 3))

    def boom(*args, **kwargs):
        raise AssertionError("decoded although cached")

    monkeypatch.setattr(cv2, "imread", boom)
    again = cache_mod.cached_images(paths_of(tiny), key="tiny/SEQ", size=SIZE)
    assert again.path == first.path
    np.testing.assert_array_equal(again[3], arr[3])
    S.AprSamples(data_of(tiny), stats=IDENTITY)[0]  # the datasets reuse it too


def test_cache_rebuilds_when_a_source_image_changes(tiny, cache_dir):
    first = cache_mod.cached_images(paths_of(tiny), key="tiny/SEQ", size=SIZE)
    path = paths_of(tiny)[5]
    cv2.imwrite(str(path), np.full((IMG_H, IMG_W), 17, np.uint8))
    st = os.stat(path)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    second = cache_mod.cached_images(paths_of(tiny), key="tiny/SEQ", size=SIZE)
    assert second.path != first.path and not first.path.exists()  # superseded cache removed
    assert (second[5] == 17).all()
    np.testing.assert_array_equal(second[4][:, :, 0], decoded(tiny, 4))


def test_cache_is_keyed_by_size_and_colour(tiny, cache_dir):
    gray = cache_mod.cached_images(paths_of(tiny), key="tiny/SEQ", size=SIZE)
    big = cache_mod.cached_images(paths_of(tiny), key="tiny/SEQ", size=(24, 20))
    rgb = cache_mod.cached_images(paths_of(tiny), key="tiny/SEQ", size=SIZE, color="rgb")
    assert len({gray.path, big.path, rgb.path}) == 3 and gray.path.exists() and big.path.exists()
    assert rgb.frame_shape == (SIZE[1], SIZE[0], 3) and big.frame_shape == (20, 24, 1)
    np.testing.assert_array_equal(rgb[2][:, :, 0], rgb[2][:, :, 2])  # gray PNG decoded as colour


def test_cache_dir_parameter_and_environment(tiny, tmp_path, monkeypatch):
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "env"))
    assert cache_mod.resolve_cache_dir() == tmp_path / "env"
    assert cache_mod.resolve_cache_dir(tmp_path / "arg") == tmp_path / "arg"
    store = cache_mod.cached_images(paths_of(tiny), key="k", size=SIZE, cache_dir=tmp_path / "arg")
    assert store.path.parent == tmp_path / "arg"
    monkeypatch.delenv("VIBENCH_CACHE")
    assert cache_mod.resolve_cache_dir() == Path("~/.cache/vibench/images").expanduser()


def test_interrupted_build_leaves_no_cache(tiny, cache_dir, monkeypatch):
    real = cache_mod.decode_image
    calls = {"n": 0}

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 7:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(cache_mod, "decode_image", flaky)
    with pytest.raises(KeyboardInterrupt):
        cache_mod.cached_images(paths_of(tiny), key="tiny/SEQ", size=SIZE, workers=1)
    assert list(cache_dir.iterdir()) == []
    monkeypatch.setattr(cache_mod, "decode_image", real)
    store = cache_mod.cached_images(paths_of(tiny), key="tiny/SEQ", size=SIZE)
    assert [p.name for p in cache_dir.iterdir()] == [store.path.name]


def test_truncated_cache_file_is_rebuilt(tiny, cache_dir):
    store = cache_mod.cached_images(paths_of(tiny), key="tiny/SEQ", size=SIZE)
    store.path.write_bytes(store.path.read_bytes()[:300])
    again = cache_mod.cached_images(paths_of(tiny), key="tiny/SEQ", size=SIZE)
    np.testing.assert_array_equal(again[1][:, :, 0], decoded(tiny, 1))


@pytest.mark.parametrize("cache", [True, False])
def test_missing_image_is_a_clear_error(tiny, cache):
    missing = paths_of(tiny)[3]
    missing.unlink()
    csv = tiny.root / "mav0" / "cam0" / "data.csv"
    with pytest.raises(InputFileError) as err:
        data_of(tiny, cache=cache)
    assert str(err.value) == f"{missing}: image listed in {csv} is missing"


def test_undecodable_image_is_a_clear_error(tiny):
    paths_of(tiny)[2].write_bytes(b"not a png")
    with pytest.raises(InputFileError, match="cannot be decoded as an image"):
        data_of(tiny)


def test_imu_window_option_reaches_imunet_samples_end_to_end(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from conftest import TINY_SETS
    from vibench.cli import app
    from vibench.testing import write_tiny_dataset

    monkeypatch.setenv("VIBENCH_DATASETS", str(write_tiny_dataset(tmp_path)))
    monkeypatch.setenv("VIBENCH_CACHE", str(tmp_path / "cache"))
    base = [
        "train",
        "-m",
        "imunet",
        "-d",
        "tiny",
        "--epochs",
        "1",
        "-q",
        "--batch-size",
        "4",
        *sum((["--set", s] for s in TINY_SETS), []),
    ]
    for window in ("centred", "causal"):
        out = tmp_path / window
        sets = [] if window == "centred" else ["--set", "imu_window=causal"]
        res = CliRunner().invoke(app, [*base, "--out", str(out), *sets])
        assert res.exit_code == 0, res.output
        run = out / "tiny" / "default" / "rpr" / "imunet" / "seed-0"
        config = json.loads((run / "config.json").read_text())
        assert config["samples"]["options"]["imu_window"] == window
        assert config["options"]["imu_window"] == window
    bad = CliRunner().invoke(app, [*base, "--out", str(tmp_path / "bad"), "--set", "imu_window=center"])
    assert bad.exit_code == 1 and "imu_window" in bad.stderr and "centred" in bad.stderr
    assert "Traceback" not in bad.output
    assert not list((tmp_path / "bad").rglob("*.pt"))
