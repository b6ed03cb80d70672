"""evo is the oracle: on the same association and alignment, every number equals evo's."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from evo.core import metrics as evo_metrics
from evo.core import sync as evo_sync
from evo.core.sync_method import SyncMethod
from evo.core.trajectory import PoseTrajectory3D
from evo.tools import file_interface

from conftest import SHARED_DATA, perturb, shared, smooth_trajectory, write
from vibench.api import MetricOptions
from vibench.evaluation.evaluate import EvalSettings, evaluate
from vibench.trajectory import Trajectory

STATS = ("rmse", "mean", "median", "std", "min", "max", "sse")
RTOL = 1e-9


def evo_read(path, fmt="tum"):
    if fmt == "euroc":
        return file_interface.read_euroc_csv_trajectory(str(path))
    return file_interface.read_tum_trajectory_file(str(path))


def evo_pipeline(
    ref, est, *, relation="trans", align="se3", n=-1, max_diff=0.01, t_offset=0.0, sync="nearest", rpe=None
):
    """What evo_ape / evo_rpe do, through evo's Python API."""
    method = SyncMethod.interpolation if sync == "interpolate" else SyncMethod.nearest_time
    ref, est = evo_sync.associate_trajectories(
        copy.deepcopy(ref), copy.deepcopy(est), max_diff=max_diff, offset_2=t_offset, sync_method=method
    )
    scale = 1.0
    if align in ("se3", "sim3"):
        _, _, scale = est.align(ref, correct_scale=align == "sim3", n=n)
    elif align == "scale":
        _, _, scale = est.align(ref, correct_only_scale=True, n=n)
    elif align == "origin":
        est.align_origin(ref)
    pr = {
        "trans": evo_metrics.PoseRelation.translation_part,
        "angle": evo_metrics.PoseRelation.rotation_angle_deg,
    }[relation]
    if rpe is None:
        metric = evo_metrics.APE(pr)
    else:
        unit = evo_metrics.Unit.frames if rpe["unit"] == "frames" else evo_metrics.Unit.meters
        metric = evo_metrics.RPE(
            pr,
            delta=rpe["delta"],
            delta_unit=unit,
            rel_delta_tol=rpe.get("tol", 0.1),
            all_pairs=rpe["all_pairs"],
            pairs_from_reference=rpe.get("from_ref", False),
        )
    metric.process_data((ref, est))
    stats = metric.get_all_statistics()
    return stats, ref.num_poses, scale, len(metric.error)


def vibench_record(est_path, ref_path, metric, **kw):
    settings = EvalSettings(metrics=[metric], **kw)
    (res,) = [r for r in evaluate([est_path], ref_path, settings)]
    return res.record


def assert_stats(rec, stats):
    for k in STATS:
        assert rec[k] == pytest.approx(stats[k], rel=RTOL, abs=1e-12), k


@pytest.mark.parametrize("align", ["none", "se3", "sim3", "scale", "origin"])
@pytest.mark.parametrize("metric,relation", [("ate", "trans"), ("are", "angle")])
def test_ape_equals_evo(pair_files, align, metric, relation):
    ref_path, est_path = pair_files
    stats, pairs, scale, _ = evo_pipeline(
        evo_read(ref_path), evo_read(est_path), relation=relation, align=align
    )
    rec = vibench_record(est_path, ref_path, metric, align=align)
    assert rec["pairs"] == pairs
    assert rec["scale"] == pytest.approx(scale, rel=1e-12)
    assert_stats(rec, stats)


@pytest.mark.parametrize("align", ["se3", "sim3", "scale"])
def test_first_n_alignment_equals_evo(pair_files, align):
    ref_path, est_path = pair_files
    stats, _, _, _ = evo_pipeline(evo_read(ref_path), evo_read(est_path), align=align, n=40)
    rec = vibench_record(est_path, ref_path, "ate", align=align, align_frames=40)
    assert rec["align_frames"] == 40
    assert_stats(rec, stats)


@pytest.mark.parametrize("max_diff,t_offset", [(0.01, 0.0), (0.003, 0.0), (0.02, 0.004)])
@pytest.mark.parametrize("sync", ["nearest", "interpolate"])
def test_association_equals_evo(pair_files, max_diff, t_offset, sync):
    ref_path, est_path = pair_files
    stats, pairs, _, _ = evo_pipeline(
        evo_read(ref_path), evo_read(est_path), max_diff=max_diff, t_offset=t_offset, sync=sync
    )
    rec = vibench_record(est_path, ref_path, "ate", max_diff=max_diff, t_offset=t_offset, sync=sync)
    assert rec["pairs"] == pairs
    assert_stats(rec, stats)


RPE_CASES = [
    dict(delta=1, unit="frames", all_pairs=False),
    dict(delta=7, unit="frames", all_pairs=False),
    dict(delta=7, unit="frames", all_pairs=True),
    dict(delta=2.0, unit="m", all_pairs=False),
    dict(delta=2.0, unit="m", all_pairs=True),
    dict(delta=2.0, unit="m", all_pairs=True, from_ref=True, tol=0.2),
    dict(delta=1.5, unit="m", all_pairs=False, from_ref=True),
]


@pytest.mark.parametrize("case", RPE_CASES, ids=lambda c: "-".join(f"{k}{v}" for k, v in c.items()))
@pytest.mark.parametrize("metric,relation", [("rpe", "trans"), ("rre", "angle")])
def test_rpe_equals_evo(pair_files, case, metric, relation):
    ref_path, est_path = pair_files
    stats, _, _, count = evo_pipeline(
        evo_read(ref_path), evo_read(est_path), relation=relation, align="none", rpe=case
    )
    opts = MetricOptions(
        delta=case["delta"],
        delta_unit=case["unit"],
        all_pairs=case["all_pairs"],
        pairs_from_reference=case.get("from_ref", False),
        delta_tol=case.get("tol", 0.1),
    )
    rec = vibench_record(est_path, ref_path, metric, options=opts)
    assert rec["count"] == count
    assert_stats(rec, stats)


def test_rel_is_evo_rpe_delta_one_median(pair_files):
    ref_path, est_path = pair_files
    for relation, quantity in (("trans", "position"), ("angle", "orientation")):
        stats, _, _, _ = evo_pipeline(
            evo_read(ref_path),
            evo_read(est_path),
            relation=relation,
            align="none",
            rpe=dict(delta=1, unit="frames", all_pairs=False),
        )
        recs = evaluate([est_path], ref_path, EvalSettings(metrics=["rel"]))
        rec = next(r.record for r in recs if r.record["quantity"] == quantity)
        assert rec["primary_stat"] == "median"
        assert_stats(rec, stats)


def test_med_is_unaligned_ape_median(pair_files):
    ref_path, est_path = pair_files
    recs = {
        r.record["quantity"]: r.record for r in evaluate([est_path], ref_path, EvalSettings(metrics=["med"]))
    }
    for relation, quantity in (("trans", "position"), ("angle", "orientation")):
        stats, _, _, _ = evo_pipeline(evo_read(ref_path), evo_read(est_path), relation=relation, align="none")
        assert recs[quantity]["align"] == "none"
        assert_stats(recs[quantity], stats)


def test_atle_is_origin_aligned_ape(pair_files):
    ref_path, est_path = pair_files
    stats, _, _, _ = evo_pipeline(evo_read(ref_path), evo_read(est_path), align="origin")
    rec = vibench_record(est_path, ref_path, "atle")
    assert rec["align"] == "origin"
    assert_stats(rec, stats)


def test_atle_of_integrated_prediction_needs_no_alignment(tmp_path):
    """A trajectory integrated from the first ground-truth pose is scored as it is."""
    ref = smooth_trajectory(n=300)
    est = perturb(ref, transform=False)
    est.xyz[0], est.q[0] = ref.xyz[0], ref.q[0]
    ref_p, est_p = write(tmp_path, "ref.txt", ref), write(tmp_path, "est.txt", est)
    rec = vibench_record(est_p, ref_p, "atle")
    direct = np.sqrt(np.mean(np.sum((est.xyz - ref.xyz) ** 2, axis=1)))
    assert rec["rmse"] == pytest.approx(direct, rel=1e-6)


# ----------------------------------------------------------------------------- real files


def _dedup(traj: PoseTrajectory3D) -> PoseTrajectory3D:
    keep = np.concatenate(([True], np.diff(traj.timestamps) != 0))
    traj = copy.deepcopy(traj)
    traj.reduce_to_ids(np.flatnonzero(keep))
    return traj


@pytest.mark.parametrize("align", ["se3", "sim3", "none"])
def test_euroc_v102_equals_evo(align):
    """V102.txt repeats 4 timestamps: by default every pose is kept and paired as evo pairs it."""
    gt = shared("euroc/V1_02_medium/V102_groundtruth.csv")
    est = shared("euroc/V1_02_medium/V102.txt")
    for relation, metric in (("trans", "ate"), ("angle", "are")):
        stats, pairs, scale, _ = evo_pipeline(
            evo_read(gt, "euroc"), evo_read(est), relation=relation, align=align
        )
        assert pairs == 798
        with pytest.warns(
            UserWarning,
            match=r"V102.txt: 4 pose\(s\) repeat the previous pose's "
            "timestamp; kept every pose, as evo does",
        ):
            rec = vibench_record(est, gt, metric, align=align)
        assert rec["pairs"] == pairs
        assert rec["scale"] == pytest.approx(scale, rel=1e-12)
        assert_stats(rec, stats)


def test_euroc_v102_default_is_evo_number_and_first_drops_four():
    gt = shared("euroc/V1_02_medium/V102_groundtruth.csv")
    est = shared("euroc/V1_02_medium/V102.txt")
    with pytest.warns(UserWarning):
        rec = vibench_record(est, gt, "ate")
    assert rec["pairs"] == 798
    assert rec["rmse"] == pytest.approx(0.0917271152, abs=5e-11)
    stats, pairs, _, _ = evo_pipeline(evo_read(gt, "euroc"), _dedup(evo_read(est)))
    with pytest.warns(UserWarning, match="dropped 4 pose"):
        first = vibench_record(est, gt, "ate", duplicates="first")
    assert first["pairs"] == pairs == 794
    assert_stats(first, stats)
    from vibench.errors import InputFileError

    with pytest.raises(InputFileError, match="V102.txt:[0-9]+: duplicate timestamp"):
        vibench_record(est, gt, "ate", duplicates="error")


#: The official TUM RGB-D fr2/desk ground truth repeats a timestamp (line 10863).
FR2_DESK = (
    "tum/fr2_desk_groundtruth.txt",
    "tum/freiburg2_desk-groundtruth.txt",
    "tum/rgbd_dataset_freiburg2_desk-groundtruth.txt",
)


def _fr2_desk():
    for name in FR2_DESK:
        if (SHARED_DATA / name).exists():
            return SHARED_DATA / name
    pytest.skip(f"TUM fr2_desk ground truth not present in {SHARED_DATA} (looked for {', '.join(FR2_DESK)})")


@pytest.mark.parametrize("align", ["se3", "none"])
def test_tum_fr2_desk_groundtruth_with_a_repeated_stamp_equals_evo(tmp_path, align):
    gt_path = _fr2_desk()
    gt = evo_read(gt_path)
    assert np.any(np.diff(gt.timestamps) == 0)
    # an estimate at ~10 Hz with the reference's own stamps, perturbed: pairs hit the repeat
    ref = read_tum_plain(gt_path)
    est = perturb(ref.subset(np.arange(0, len(ref), 10)), seed=3)
    est_path = write(tmp_path, "est.txt", est)
    for relation, metric in (("trans", "ate"), ("angle", "are")):
        stats, pairs, _, _ = evo_pipeline(gt, evo_read(est_path), relation=relation, align=align)
        with pytest.warns(UserWarning, match="repeat the previous pose's timestamp"):
            rec = vibench_record(est_path, gt_path, metric, align=align)
        assert rec["pairs"] == pairs
        assert_stats(rec, stats)
    # roles swapped: the ground truth (with its repeat) scored against the sparse file
    stats, pairs, _, _ = evo_pipeline(evo_read(est_path), gt, align=align)
    with pytest.warns(UserWarning, match="repeat the previous pose's timestamp"):
        rec = vibench_record(gt_path, est_path, "ate", align=align)
    assert rec["pairs"] == pairs
    assert_stats(rec, stats)


def read_tum_plain(path):
    import warnings

    from vibench.trajectory import read_trajectory

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_trajectory(path)


@pytest.mark.parametrize("side", ["estimate", "reference"])
@pytest.mark.parametrize("sync", ["nearest", "interpolate"])
def test_repeated_stamps_equal_evo_on_either_side(tmp_path, side, sync):
    """Repeats in the shorter trajectory (two poses, one partner) and in the longer one (evo takes
    the last repeat from above and the first from below): every number is evo's."""
    ref = smooth_trajectory(n=2000, rate=200.0)
    est = perturb(ref).subset(np.arange(1, 2000, 20))
    rng = np.random.default_rng(2)
    est = Trajectory(est.t + rng.uniform(-0.003, 0.003, len(est)), est.xyz, est.q)
    if side == "estimate":
        rep = np.sort(np.concatenate([np.arange(len(est)), [5, 5, 17, 40, 41]]))
        est = est.subset(rep)
        est = Trajectory(est.t, est.xyz + rng.normal(0, 0.01, est.xyz.shape), est.q)
    else:
        rep = np.sort(np.concatenate([np.arange(len(ref)), [100, 101, 400, 400, 1500]]))
        ref = ref.subset(rep)
        ref = Trajectory(ref.t, ref.xyz + rng.normal(0, 0.01, ref.xyz.shape), ref.q)
    ref_path, est_path = write(tmp_path, "ref.txt", ref), write(tmp_path, "est.txt", est)
    for relation, metric in (("trans", "ate"), ("angle", "are")):
        stats, pairs, _, _ = evo_pipeline(
            evo_read(ref_path), evo_read(est_path), relation=relation, sync=sync
        )
        with pytest.warns(UserWarning, match="repeat the previous pose's timestamp"):
            rec = vibench_record(est_path, ref_path, metric, sync=sync)
        assert rec["pairs"] == pairs
        assert_stats(rec, stats)


def test_euroc_v102_known_values_from_evo_association():
    """vibench's alignment and ATE on evo's own association reproduce the published numbers."""
    from vibench.api import AlignedPair
    from vibench.evaluation import align as al
    from vibench.evaluation.metrics import ATE
    from vibench.trajectory import Association

    gt = evo_read(shared("euroc/V1_02_medium/V102_groundtruth.csv"), "euroc")
    est = evo_read(shared("euroc/V1_02_medium/V102.txt"))
    ref_m, est_m = evo_sync.associate_trajectories(gt, est, max_diff=0.01)
    assert ref_m.num_poses == 798

    def to_vb(t):
        return Trajectory(t.timestamps, t.positions_xyz, np.roll(t.orientations_quat_wxyz, -1, 1))

    assoc = Association(to_vb(ref_m), to_vb(est_m), "nearest", 0.01, 0.0)
    for mode, rmse, scale in (("se3", 0.091727, 1.0), ("sim3", 0.083841, 0.97970)):
        a = al.estimate(assoc, mode)
        from dataclasses import replace

        pair = AlignedPair(replace(assoc, est=a.apply(assoc.est)), a)
        err = ATE().compute(pair, MetricOptions())[0].errors
        assert np.sqrt(np.mean(err**2)) == pytest.approx(rmse, abs=5e-7)
        assert a.scale == pytest.approx(scale, abs=5e-6)


def test_monocular_keyframes_need_sim3():
    gt = shared("tum/freiburg1_xyz-groundtruth.txt")
    est = shared("tum/freiburg1_xyz-ORB_kf_mono.txt")
    rec = vibench_record(est, gt, "ate", align="sim3")
    assert rec["pairs"] == 32
    assert rec["rmse"] == pytest.approx(0.009755, abs=5e-7)
    assert rec["scale"] == pytest.approx(1.10562, abs=5e-6)
    stats, _, _, _ = evo_pipeline(evo_read(gt), evo_read(est), align="sim3")
    assert_stats(rec, stats)


@pytest.mark.parametrize("sync", ["nearest", "interpolate"])
def test_tum_rgbdslam_equals_evo(sync):
    gt = shared("tum/freiburg1_xyz-groundtruth.txt")
    est = shared("tum/freiburg1_xyz-rgbdslam.txt")
    for relation, metric in (("trans", "ate"), ("angle", "are")):
        stats, pairs, _, _ = evo_pipeline(evo_read(gt), evo_read(est), relation=relation, sync=sync)
        rec = vibench_record(est, gt, metric, sync=sync)
        assert rec["pairs"] == pairs
        assert_stats(rec, stats)


def test_kitti_ape_equals_evo():
    from evo.core.trajectory import PosePath3D  # noqa: F401  (index association, as evo_ape kitti)

    gt_p = shared("kitti/KITTI_00_gt.txt")
    est_p = shared("kitti/KITTI_00_ORB.txt")
    ref = file_interface.read_kitti_poses_file(str(gt_p))
    est = file_interface.read_kitti_poses_file(str(est_p))
    est.align(ref)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    rec = vibench_record(est_p, gt_p, "ate")
    assert rec["sync"] == "index"
    assert rec["pairs"] == 4541
    for k in STATS:
        # evo rotates matrices pose by pose; vibench goes through quaternions: 1e-7 relative
        assert rec[k] == pytest.approx(ape.get_all_statistics()[k], rel=1e-7), k
