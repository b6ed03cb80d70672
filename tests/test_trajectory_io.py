"""Readers, writer and bad input, on real files of ../shared/data and on crafted ones."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from conftest import shared, smooth_trajectory, write
from vibench import geometry
from vibench.errors import InputFileError, UnknownNameError
from vibench.trajectory import (
    Trajectory,
    TrajectoryWarning,
    associate,
    detect_format,
    read_trajectory,
    write_tum,
)


def test_euroc_groundtruth_is_read_exactly():
    path = shared("euroc/V1_02_medium/V102_groundtruth.csv")
    traj = read_trajectory(path)
    assert detect_format(path) == "euroc"
    assert len(traj) == 16702
    assert traj.t_ns.dtype == np.int64
    assert traj.t_ns[0] == 1403715524907143168  # not representable as float64 seconds
    assert traj.t_ns[1] == 1403715524912143104
    # first row: p = 0.515356,1.996773,0.971104; q (w,x,y,z) = 0.161996,0.789985,-0.205376,0.554528
    np.testing.assert_allclose(traj.xyz[0], [0.515356, 1.996773, 0.971104])
    q = np.array([0.789985, -0.205376, 0.554528, 0.161996])
    np.testing.assert_allclose(traj.q[0], q / np.linalg.norm(q), rtol=1e-12)


def test_euroc_ns_written_back_exactly(tmp_path):
    traj = read_trajectory(shared("euroc/V1_02_medium/V102_groundtruth.csv"))
    out = tmp_path / "gt.tum"
    write_tum(out, traj.subset(slice(0, 100)), {"sequence": "V1_02_medium"})
    text = out.read_text()
    assert "# sequence: V1_02_medium" in text
    assert "\n1403715524.907143168 " in text
    back = read_trajectory(out)
    assert back.meta["sequence"] == "V1_02_medium"
    np.testing.assert_array_equal(back.t_ns, traj.t_ns[:100])


def test_euroc_8_column_variant(tmp_path):
    path = tmp_path / "orb.csv"
    path.write_text(
        "#timestamp,x,y,z,qw,qx,qy,qz\n"
        "1403636580838555136,1.0,2.0,3.0,1.0,0.0,0.0,0.0\n"
        "1403636580888555136,1.1,2.0,3.0,0.0,1.0,0.0,0.0\n"
    )
    traj = read_trajectory(path)
    assert traj.t_ns.tolist() == [1403636580838555136, 1403636580888555136]
    np.testing.assert_allclose(traj.q, [[0, 0, 0, 1], [1, 0, 0, 0]])


def test_euroc_imu_file_is_not_a_trajectory():
    path = shared("euroc/V1_01_easy_imu/mav0/imu0/data.csv")
    with pytest.raises(InputFileError, match=r"data.csv:2: expected 17 or 8 columns .*found 7"):
        read_trajectory(path)


def test_penncosyvio_pose_txt():
    path = shared("penncosyvio/af/pose.txt")
    traj = read_trajectory(path)
    assert detect_format(path) == "penncosyvio"
    assert len(traj) == 2885
    assert traj.t[0] == pytest.approx(0.018278)
    np.testing.assert_allclose(traj.xyz[0], [44.06245, 1.14887, -0.01198])
    r = np.array(
        [
            [0.816794696, -0.048082913, 0.574921262],
            [-0.574331985, 0.026669167, 0.818187953],
            [-0.054673531, -0.998487250, -0.005832320],
        ]
    )
    np.testing.assert_allclose(geometry.to_matrix(traj.q[0]), r, atol=1e-6)
    assert len(read_trajectory(shared("penncosyvio/as/pose.txt"))) == 4657


def test_kitti_with_and_without_times():
    gt = read_trajectory(shared("kitti/KITTI_00_gt.txt"))
    assert gt.stamped and gt.meta["times"].endswith("KITTI_00_gt_times.txt")
    assert gt.t[1] == pytest.approx(0.1037359)
    est = read_trajectory(shared("kitti/KITTI_00_ORB.txt"))
    assert not est.stamped
    assoc = associate(gt, est)
    assert assoc.sync == "index" and assoc.pairs == 4541


def test_tum_header_metadata_and_comments(tmp_path):
    path = tmp_path / "x.tum"
    path.write_text(
        "# dataset: euroc\n# sequence: MH_02\n# method: posenet\n# kind: absolute\n"
        "1.0 0 0 0 0 0 0 1\n# a comment in the middle\n\n2.0 1 0 0 0 0 0 1\n"
    )
    traj = read_trajectory(path)
    assert traj.meta == {"dataset": "euroc", "sequence": "MH_02", "method": "posenet", "kind": "absolute"}
    assert len(traj) == 2 and traj.name == "MH_02"


def test_tum_round_trip_is_lossless(tmp_path):
    traj = smooth_trajectory(n=50)
    back = read_trajectory(write(tmp_path, "a.tum", traj))
    np.testing.assert_array_equal(back.xyz, traj.xyz)
    np.testing.assert_allclose(back.q, traj.q, rtol=0, atol=4e-16)
    np.testing.assert_array_equal(back.t, traj.t)


# ----------------------------------------------------------------------------- bad input

BAD = {
    "empty": ("", r"x.txt: file is empty"),
    "comments only": ("# nothing\n", r"x.txt: no data lines"),
    "column count": ("1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n", r"x.txt:2: expected 8 columns .*found 7"),
    "extra column": ("1 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 1 5\n", r"x.txt:2: expected 8 columns .*found 9"),
    "non-numeric": ("1 0 0 0 0 0 0 1\n2 0 zero 0 0 0 0 1\n", r"x.txt:2: column 3: 'zero' is not a number"),
    "nan": ("1 0 0 0 0 0 0 1\n2 0 0 nan 0 0 0 1\n", r"x.txt:2: column 4: nan is not a finite number"),
    "inf": ("# h\n1 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 inf\n", r"x.txt:3: column 8: inf is not a finite"),
    "zero quaternion": ("1 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 0\n", r"x.txt:2: quaternion has zero norm"),
    "decreasing": ("# c\n2 0 0 0 0 0 0 1\n\n1 0 0 0 0 0 0 1\n", r"x.txt:4: decreasing timestamp"),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_bad_tum_files_give_one_line_errors(tmp_path, case):
    text, pattern = BAD[case]
    path = tmp_path / "x.txt"
    path.write_text(text)
    with pytest.raises(InputFileError, match=pattern) as info:
        read_trajectory(path, "tum")
    assert "\n" not in str(info.value)


def test_missing_file_and_unknown_format(tmp_path):
    with pytest.raises(InputFileError, match="nope.txt: no such file"):
        read_trajectory(tmp_path / "nope.txt")
    path = tmp_path / "x.txt"
    path.write_text("1 2 3\n")
    with pytest.raises(InputFileError, match="cannot detect the format from 3 columns"):
        read_trajectory(path)
    with pytest.raises(UnknownNameError, match="did you mean 'euroc'"):
        read_trajectory(path, "eurock")


def test_non_unit_quaternions_are_normalised_with_a_warning(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("1 0 0 0 0 0 0 2\n2 0 0 0 0 0 0 1\n")
    with pytest.warns(TrajectoryWarning, match="1 non-unit quaternion"):
        traj = read_trajectory(path)
    np.testing.assert_allclose(traj.q[0], [0, 0, 0, 1])


def test_duplicates_first_policy(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("1 0 0 0 0 0 0 1\n1 5 0 0 0 0 0 1\n2 1 0 0 0 0 0 1\n")
    with pytest.warns(TrajectoryWarning, match="dropped 1 pose"):
        traj = read_trajectory(path, duplicates="first")
    assert traj.t.tolist() == [1.0, 2.0] and traj.xyz[:, 0].tolist() == [0.0, 1.0]


def test_duplicates_are_kept_by_default_with_one_warning(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("1 0 0 0 0 0 0 1\n1 5 0 0 0 0 0 1\n2 1 0 0 0 0 0 1\n2 2 0 0 0 0 0 1\n3 3 0 0 0 0 0 1\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = read_trajectory(path)
    assert [str(w.message) for w in caught] == [
        f"{path}: 2 pose(s) repeat the previous pose's timestamp; kept every pose, as evo does "
        "(`duplicates=first` keeps the first of each, `duplicates=error` refuses)"
    ]
    assert traj.t.tolist() == [1.0, 1.0, 2.0, 2.0, 3.0]
    assert traj.xyz[:, 0].tolist() == [0.0, 5.0, 1.0, 2.0, 3.0]


def test_duplicates_error_policy_names_the_line(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("# h\n1 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n")
    with pytest.raises(
        InputFileError,
        match=r"x.txt:4: duplicate timestamp 2.000000000 "
        r"\(previous 2.000000000 at line 3\); timestamps must not repeat",
    ):
        read_trajectory(path, duplicates="error")
    with pytest.raises(UnknownNameError, match="did you mean 'first'"):
        read_trajectory(path, duplicates="frist")


def test_decreasing_timestamps_are_an_error_under_every_policy(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("1 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n0.5 0 0 0 0 0 0 1\n")
    for policy in ("keep", "first", "error"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with pytest.raises(InputFileError, match="x.txt:[23]: (decreasing|duplicate) timestamp"):
                read_trajectory(path, duplicates=policy)


def test_duplicate_stamps_share_their_partner_as_in_evo():
    """Two estimate poses at one stamp both pair with that stamp's reference pose (evo does);
    poses at different stamps still never share a partner."""
    ref = smooth_trajectory(n=10, rate=1.0, t0=0.0)
    est_t = np.array([0.001, 0.001, 1.002, 2.0, 2.004, 5.0])
    est = Trajectory(est_t, np.arange(18.0).reshape(6, 3), np.tile([0, 0, 0, 1.0], (6, 1)))
    assoc = associate(ref, est, max_diff=0.01)
    assert assoc.est.t.tolist() == [0.001, 0.001, 1.002, 2.0, 5.0]
    assert assoc.ref.t.tolist() == [0.0, 0.0, 1.0, 2.0, 5.0]


W_FIRST = "the quaternions look w-first"


def test_w_first_tum_file_gets_a_warning(tmp_path):
    ref = smooth_trajectory(n=500).subset(slice(0, 40))  # small rotations: |qw| > 0.9 throughout
    assert np.all(np.abs(ref.q[:, 3]) > 0.9)
    path = tmp_path / "wfirst.txt"
    rows = np.column_stack([ref.t, ref.xyz, ref.q[:, [3, 0, 1, 2]]])
    np.savetxt(path, rows)
    with pytest.warns(
        TrajectoryWarning,
        match=rf"wfirst.txt: {W_FIRST} \(\|qx\| > 0.9 in 100% "
        r".*move the qw column to the end",
    ):
        read_trajectory(path)
    np.savetxt(path, np.column_stack([ref.t, ref.xyz, ref.q]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_trajectory(path)  # the same file in xyzw order: no warning


@pytest.mark.parametrize(
    "name",
    [
        "euroc/V1_02_medium/V102_groundtruth.csv",
        "tum/freiburg1_xyz-groundtruth.txt",
        "euroc/V1_02_medium/V102.txt",
    ],
)
def test_real_xyzw_files_do_not_look_w_first(tmp_path, name):
    """EuRoC's body frame and TUM fr1 have |qx| as their largest component for long stretches."""
    traj = read_trajectory(shared(name))
    out = tmp_path / "x.txt"
    np.savetxt(out, np.column_stack([traj.t, traj.xyz, traj.q])[:100])
    assert np.argmax(np.abs(traj.q[:100]), axis=1).tolist().count(0) >= 60
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_trajectory(out)


ROTATION = r"rotation block is not a rotation"


@pytest.mark.parametrize(
    "block,pattern",
    [
        ("0 0 0 0 0 0 0 0 0", rf"{ROTATION} \(max \|R\^T R - I\| = 1, det 0; 1 such pose"),
        ("2 0 0 0 2 0 0 0 2", rf"{ROTATION} \(max \|R\^T R - I\| = 3, det 8;"),
        ("-1 0 0 0 1 0 0 0 1", rf"{ROTATION} \(max \|R\^T R - I\| = 0, det -1;"),
    ],
)
def test_kitti_blocks_that_are_not_rotations_are_errors(tmp_path, block, pattern):
    r = block.split()
    bad = f"{r[0]} {r[1]} {r[2]} 1 {r[3]} {r[4]} {r[5]} 2 {r[6]} {r[7]} {r[8]} 3"
    path = tmp_path / "poses.txt"
    path.write_text("1 0 0 0 0 1 0 0 0 0 1 0\n" + bad + "\n")
    with pytest.raises(InputFileError, match=rf"poses.txt:2: {pattern}") as info:
        read_trajectory(path, "kitti")
    assert "\n" not in str(info.value)
    pose = tmp_path / "pose.txt"
    pose.write_text("0 1 0 0 0 0 1 0 0 0 0 1 0\n0.1 " + bad + "\n")
    with pytest.raises(InputFileError, match=rf"pose.txt:2: {ROTATION}"):
        read_trajectory(pose, "penncosyvio")


def test_seconds_in_a_euroc_csv_get_a_unit_hint(tmp_path):
    path = tmp_path / "data.csv"
    path.write_text(
        "#timestamp,x,y,z,qw,qx,qy,qz\n"
        "1403636580.838555,1.0,2.0,3.0,1.0,0.0,0.0,0.0\n"
        "1403636580.888555,1.1,2.0,3.0,1.0,0.0,0.0,0.0\n"
    )
    with pytest.raises(
        InputFileError,
        match=r"data.csv:2: timestamp 1403636580.838555 has a "
        r"fractional part: EuRoC csv timestamps are integer nanoseconds, these look "
        r"like seconds \(multiply them by 1e9\)",
    ):
        read_trajectory(path)


def test_comma_separated_tum_file_gets_a_format_hint(tmp_path):
    path = tmp_path / "est.txt"
    path.write_text("1.5,0,0,0,0,0,0,1\n1.6,0,0,0,0,0,0,1\n")
    with pytest.raises(
        InputFileError,
        match=r"est.txt:1: timestamp 1.5 has a fractional part.*"
        r"must be space-separated, not comma-separated",
    ):
        read_trajectory(path)  # detected as a EuRoC csv by its commas
    with pytest.raises(
        InputFileError,
        match=r"est.txt:1: expected 8 columns .*found 1; the line "
        r"is comma-separated, but this format is space-separated",
    ):
        read_trajectory(path, "tum")


def test_ns_versus_seconds_is_explained(tmp_path):
    ref = smooth_trajectory(n=20)
    est = Trajectory(ref.t * 1e9, ref.xyz, ref.q)
    from vibench.errors import VibenchError

    with pytest.raises(VibenchError, match="nanoseconds, the other in seconds"):
        associate(ref, est)


def test_association_is_one_to_one(tmp_path):
    """evo pairs a reference pose twice when two estimate poses are nearest to it; vibench not."""
    ref = smooth_trajectory(n=10, rate=1.0)  # 1 Hz
    est_t = np.sort(np.concatenate([ref.t[:3] + 0.001, ref.t[:3] + 0.004, ref.t[5:] + 0.002]))
    dense = smooth_trajectory(n=40, rate=10.0)
    est = Trajectory(est_t, dense.xyz[: len(est_t)], dense.q[: len(est_t)])
    ref_big = Trajectory(ref.t, ref.xyz, ref.q)
    # make the estimate the longer one so matching starts from the reference, like evo
    assoc = associate(ref_big, est, max_diff=0.01)
    assert len(set(assoc.ref.t.tolist())) == assoc.pairs


@pytest.mark.parametrize(
    "body",
    [
        "# h: x\n1403636580.838555050 0 0 0 0 0 0 1\n1403636580.888555051\t1 0 0 0 0 0 1\n",
        "1403636580.838555050 0 0 0 0 0 0 1\r\n1403636580.888555051 1 0 0 0 0 0 1\r\n",
        "  1403636580.838555050 0 0 0 0 0 0 1\n1403636580.88855505 1 0 0 0 0 0 1\n\n",  # irregular
        "1403636580.8385551 0 0 0 0 0 0 1\n# mid\n1403636580.8885551 1 0 0 0 0 0 1",
    ],
)
def test_exact_nanoseconds_from_decimal_seconds(tmp_path, body):
    from vibench.trajectory.readers import _exact_ns

    path = tmp_path / "x.tum"
    path.write_bytes(body.encode())
    traj = read_trajectory(path)
    tokens = np.array(
        [ln.split()[0] for ln in body.splitlines() if ln.strip() and not ln.strip().startswith("#")]
    )
    np.testing.assert_array_equal(traj.t_ns, _exact_ns(tokens))
    assert traj.t_ns[1] - traj.t_ns[0] in (50_000_000, 50_000_001)
