"""Metrics evo lacks: posyaw (vs a brute-force yaw search) and the KITTI protocol (vs the devkit)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import perturb, shared, smooth_trajectory, write
from vibench.errors import VibenchError
from vibench.evaluation import align
from vibench.evaluation.evaluate import EvalSettings, evaluate
from vibench.trajectory import Association, Trajectory


def _assoc(ref: Trajectory, est: Trajectory) -> Association:
    return Association(ref, est, "nearest", 0.01, 0.0)


def _posyaw_cost(yaw, x, y):
    r = Rotation.from_euler("z", yaw).as_matrix()
    xr = x @ r.T
    t = y.mean(0) - xr.mean(0)
    return np.sum((y - xr - t) ** 2)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_posyaw_matches_brute_force_yaw_search(seed):
    ref = smooth_trajectory(n=400, seed=seed)
    rng = np.random.default_rng(seed)
    true_yaw = rng.uniform(-np.pi, np.pi)
    g = Rotation.from_euler("z", true_yaw)
    est = Trajectory(
        ref.t,
        g.apply(ref.xyz) + rng.normal(0, 0.1, ref.xyz.shape) + [3, -1, 2],
        (g * Rotation.from_quat(ref.q)).as_quat(),
    )
    a = align.estimate(_assoc(ref, est), "posyaw")
    yaws = np.linspace(-np.pi, np.pi, 20001)
    costs = np.array([_posyaw_cost(y, est.xyz, ref.xyz) for y in yaws])
    best = yaws[np.argmin(costs)]
    # refine the brute force around its best grid point
    fine = np.linspace(best - 4e-4, best + 4e-4, 2001)
    best = fine[np.argmin([_posyaw_cost(y, est.xyz, ref.xyz) for y in fine])]
    got = math.atan2(a.rotation[1, 0], a.rotation[0, 0])
    assert abs((got - best + np.pi) % (2 * np.pi) - np.pi) < 1e-6
    assert _posyaw_cost(got, est.xyz, ref.xyz) <= _posyaw_cost(best, est.xyz, ref.xyz) + 1e-9
    # the rotation is about gravity only: z axis fixed, scale 1
    assert np.allclose(a.rotation[2], [0, 0, 1]) and a.scale == 1.0
    assert abs((got - (-true_yaw) + np.pi) % (2 * np.pi) - np.pi) < 0.05


def test_posyaw_recovers_exact_4dof_transform():
    ref = smooth_trajectory(n=200)
    g = Rotation.from_euler("z", 0.7)
    est = Trajectory(ref.t, g.apply(ref.xyz) + [1, 2, 3], (g * Rotation.from_quat(ref.q)).as_quat())
    assoc = _assoc(ref, est)
    a = align.estimate(assoc, "posyaw")
    aligned = a.apply(est)
    assert np.abs(aligned.xyz - ref.xyz).max() < 1e-10
    from vibench import geometry

    assert np.degrees(geometry.angle_between(aligned.q, ref.q)).max() < 1e-6


def test_posyaw_leaves_roll_pitch_errors_unaligned():
    """posyaw cannot absorb a tilt, se3 can: a tilted estimate keeps its error under posyaw."""
    ref = smooth_trajectory(n=300)
    tilt = Rotation.from_euler("x", 0.2)
    est = Trajectory(ref.t, tilt.apply(ref.xyz), (tilt * Rotation.from_quat(ref.q)).as_quat())
    assoc = _assoc(ref, est)
    e_posyaw = align.estimate(assoc, "posyaw").apply(est)
    e_se3 = align.estimate(assoc, "se3").apply(est)
    assert np.abs(e_se3.xyz - ref.xyz).max() < 1e-9
    assert np.abs(e_posyaw.xyz - ref.xyz).max() > 0.05


@pytest.mark.parametrize("mode", ["se3", "sim3", "scale", "posyaw"])
def test_degenerate_alignments_are_clear_errors(mode):
    ref = smooth_trajectory(n=50)
    static = Trajectory(ref.t, np.zeros((50, 3)), ref.q)
    with pytest.raises(VibenchError, match="degenerate|static"):
        align.estimate(_assoc(ref, static), mode)
    two = _assoc(ref.subset(slice(0, 2)), ref.subset(slice(0, 2)))
    with pytest.raises(VibenchError, match="at least 3 matched pose pairs, got 2"):
        align.estimate(two, mode)


def test_collinear_points_are_degenerate_for_se3():
    ref = smooth_trajectory(n=50)
    line = np.outer(np.linspace(0, 5, 50), [1.0, 0.5, 0.2])
    traj = Trajectory(ref.t, line, ref.q)
    with pytest.raises(VibenchError, match="collinear"):
        align.estimate(_assoc(traj, traj), "se3")


@pytest.mark.parametrize("shape", ["static", "collinear"])
def test_degenerate_reference_in_a_batch_is_a_nan_record_naming_the_file(tmp_path, shape):
    from vibench.evaluation.evaluate import EvaluationWarning

    ref = smooth_trajectory(n=60)
    if shape == "static":
        bad_xyz = np.zeros((60, 3))
    else:
        bad_xyz = np.outer(np.linspace(0, 5, 60), [1.0, 0.5, 0.2])
    bad_ref = write(tmp_path, "bad_ref.txt", Trajectory(ref.t, bad_xyz, ref.q))
    good_ref = write(tmp_path, "good_ref.txt", ref)
    est = write(tmp_path, "est.txt", perturb(ref, transform=False))
    settings = EvalSettings(metrics=["ate", "rpe"])
    with pytest.warns(
        EvaluationWarning,
        match=r"est.txt: degenerate alignment: the matched "
        r"positions are static or collinear .*its se3-aligned records are NaN",
    ):
        ate, rpe = (r.record for r in evaluate([est], bad_ref, settings))
    assert math.isnan(ate["rmse"]) and "static or collinear" in ate["note"]
    assert rpe["align"] == "none" and math.isfinite(rpe["rmse"])  # rpe aligns nothing: scored
    (ok, _) = (r.record for r in evaluate([est], good_ref, settings))
    assert math.isfinite(ok["rmse"]) and "note" not in ok
    with pytest.raises(VibenchError, match=r"est.txt: degenerate alignment"):
        evaluate([est], bad_ref, EvalSettings(metrics=["ate"], on_degenerate="error"))


# ----------------------------------------------------------------------------- KITTI


def devkit_errors(gt_mats, est_mats):
    """Port of KITTI's evaluate_odometry.cpp calcSequenceErrors, pose by pose (the oracle)."""
    lengths = [100, 200, 300, 400, 500, 600, 700, 800]
    dist = [0.0]
    for i in range(1, len(gt_mats)):
        dist.append(dist[-1] + float(np.linalg.norm(gt_mats[i][:3, 3] - gt_mats[i - 1][:3, 3])))
    errs = []
    for first in range(0, len(gt_mats), 10):
        for length in lengths:
            last = -1
            for i in range(first, len(dist)):
                if dist[i] > dist[first] + length:
                    last = i
                    break
            if last == -1:
                continue
            d_gt = np.linalg.inv(gt_mats[first]) @ gt_mats[last]
            d_est = np.linalg.inv(est_mats[first]) @ est_mats[last]
            e = np.linalg.inv(d_est) @ d_gt
            a, b, c = e[0, 0], e[1, 1], e[2, 2]
            r_err = math.acos(max(min(0.5 * (a + b + c - 1.0), 1.0), -1.0))
            t_err = float(np.linalg.norm(e[:3, 3]))
            errs.append((r_err / length, t_err / length))
    return np.array(errs)


def _mats(traj):
    from vibench import geometry

    m = np.tile(np.eye(4), (len(traj), 1, 1))
    m[:, :3, :3] = geometry.to_matrix(traj.q)
    m[:, :3, 3] = traj.xyz
    return m


def test_kitti_metric_equals_devkit_on_kitti_00():
    gt_p = shared("kitti/KITTI_00_gt.txt")
    est_p = shared("kitti/KITTI_00_ORB.txt")
    results = evaluate([est_p], gt_p, EvalSettings(metrics=["kitti"]))
    rec = {r.record["quantity"]: r.record for r in results}
    from vibench.trajectory import read_trajectory

    ref, est = read_trajectory(gt_p), read_trajectory(est_p)
    errs = devkit_errors(_mats(ref), _mats(est))
    assert rec["translation"]["count"] == len(errs)
    assert rec["translation"]["mean"] == pytest.approx(100 * errs[:, 1].mean(), rel=1e-9)
    # the devkit's acos(trace) loses precision for small angles; vibench uses atan2
    assert rec["rotation"]["mean"] == pytest.approx(np.degrees(errs[:, 0].mean()) * 100, rel=1e-5)
    # ORB-SLAM2 stereo on KITTI 00: 0.70 % and 0.25 deg/100 m in its paper
    assert rec["translation"]["mean"] == pytest.approx(0.70, abs=0.01)
    assert rec["rotation"]["mean"] == pytest.approx(0.25, abs=0.01)
    assert rec["translation"]["unit"] == "%" and rec["rotation"]["unit"] == "deg/100m"


def test_kitti_on_generated_long_trajectory(tmp_path):
    ref = smooth_trajectory(n=3000, rate=10.0, scale=300.0, seed=3)
    est = perturb(ref, pos_noise=0.3, rot_noise=0.001, transform=False)
    ref_p, est_p = write(tmp_path, "ref.txt", ref), write(tmp_path, "est.txt", est)
    rec = {r.record["quantity"]: r.record for r in evaluate([est_p], ref_p, EvalSettings(metrics=["kitti"]))}
    from vibench.trajectory import read_trajectory

    # compare on what the files hold (positions are written with 9 significant digits)
    errs = devkit_errors(_mats(read_trajectory(ref_p)), _mats(read_trajectory(est_p)))
    assert rec["translation"]["mean"] == pytest.approx(100 * errs[:, 1].mean(), rel=1e-9)
    assert rec["rotation"]["mean"] == pytest.approx(np.degrees(errs[:, 0].mean()) * 100, rel=1e-5)


def test_kitti_short_path_is_a_clear_error(pair_files):
    ref_p, est_p = pair_files
    with pytest.raises(VibenchError, match="longer than 100 m"):
        evaluate([est_p], ref_p, EvalSettings(metrics=["kitti"]))
