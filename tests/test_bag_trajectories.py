"""Trajectories from ROS bags (`vibench eval rec.bag:/topic`, as `evo_ape bag`) and to and from evo,
exactly (issue #36)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import shared
from vibench.cli import app
from vibench.trajectory import Trajectory, read_trajectory, write_tum

pytest.importorskip("rosbags")
runner = CliRunner()

TYPES = (
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "nav_msgs/msg/Odometry",
    "geometry_msgs/msg/TransformStamped",
)


def _v102() -> Trajectory:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its duplicate stamps
        return read_trajectory(shared("euroc/V1_02_medium/V102.txt"), duplicates="first")


def _messages(ts, kind: str, traj: Trajectory):
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    Point, Quat, Vec = (
        T["geometry_msgs/msg/Point"],
        T["geometry_msgs/msg/Quaternion"],
        T["geometry_msgs/msg/Vector3"],
    )
    Pose = T["geometry_msgs/msg/Pose"]
    for k in range(len(traj)):
        ns = int(round(traj.t[k] * 1e9))
        stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
        ros1 = "seq" in Header.__dataclass_fields__  # ROS 2 headers have no seq
        header = (
            Header(seq=k, stamp=stamp, frame_id="world") if ros1 else Header(stamp=stamp, frame_id="world")
        )
        (x, y, z), (qx, qy, qz, qw) = traj.xyz[k], traj.q[k]
        pose = Pose(position=Point(x=x, y=y, z=z), orientation=Quat(x=qx, y=qy, z=qz, w=qw))
        cov = np.zeros(36)
        if kind == "geometry_msgs/msg/PoseStamped":
            msg = T[kind](header=header, pose=pose)
        elif kind == "geometry_msgs/msg/PoseWithCovarianceStamped":
            msg = T[kind](
                header=header, pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov)
            )
        elif kind == "nav_msgs/msg/Odometry":
            twist = T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](
                    linear=Vec(x=0.0, y=0.0, z=0.0), angular=Vec(x=0.0, y=0.0, z=0.0)
                ),
                covariance=cov,
            )
            msg = T[kind](
                header=header,
                child_frame_id="body",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
                twist=twist,
            )
        else:
            tf = T["geometry_msgs/msg/Transform"](
                translation=Vec(x=x, y=y, z=z), rotation=Quat(x=qx, y=qy, z=qz, w=qw)
            )
            msg = T[kind](header=header, child_frame_id="body", transform=tf)
        yield ns, msg


def _tf_messages(ts, traj: Trajectory):
    """/tf with two frame pairs interleaved: world -> body (the trajectory), world -> other."""
    T = ts.types
    for ns, stamped in _messages(ts, "geometry_msgs/msg/TransformStamped", traj):
        other = T["geometry_msgs/msg/TransformStamped"](
            header=stamped.header, child_frame_id="other", transform=stamped.transform
        )
        yield ns, T["tf2_msgs/msg/TFMessage"](transforms=[other, stamped])


def write_bags(tmp_path, traj: Trajectory):
    """One ROS 1 bag and one ROS 2 bag folder, each with a topic per pose type and /tf."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ros1, ros2 = tmp_path / "run.bag", tmp_path / "run_ros2"
    ts1, ts2 = get_typestore(Stores.ROS1_NOETIC), get_typestore(Stores.ROS2_HUMBLE)
    # noetic's store lacks tf2_msgs: its one-line definition, as ROS 1 has it
    ts1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    with Writer1(ros1) as w:
        for kind in (*TYPES, "tf2_msgs/msg/TFMessage"):
            topic = "/tf" if kind.startswith("tf2") else "/" + kind.rsplit("/", 1)[-1].lower()
            conn = w.add_connection(topic, kind, typestore=ts1)
            msgs = _tf_messages(ts1, traj) if kind.startswith("tf2") else _messages(ts1, kind, traj)
            for ns, msg in msgs:
                w.write(conn, ns + 5_000_000, ts1.serialize_ros1(msg, kind))  # received later than stamped
    with Writer2(ros2, version=8) as w:
        for kind in (*TYPES, "tf2_msgs/msg/TFMessage"):
            topic = "/tf" if kind.startswith("tf2") else "/" + kind.rsplit("/", 1)[-1].lower()
            conn = w.add_connection(topic, kind, typestore=ts2)
            msgs = _tf_messages(ts2, traj) if kind.startswith("tf2") else _messages(ts2, kind, traj)
            for ns, msg in msgs:
                w.write(conn, ns, ts2.serialize_cdr(msg, kind))
    return ros1, ros2


def _stats(rec):
    return {k: rec[k] for k in ("pairs", "count", "rmse", "mean", "median", "std", "min", "max", "scale")}


def test_eval_of_bag_topics_gives_the_records_of_the_tum_copy(tmp_path):
    traj = _v102()
    tum = tmp_path / "V102.tum"
    write_tum(tum, traj)
    gt = shared("euroc/V1_02_medium/V102_groundtruth.csv")
    ros1, ros2 = write_bags(tmp_path, traj)
    args = ["-m", "ate", "-m", "rpe", "--align", "sim3", "-f", "json"]
    expected = [
        _stats(r) for r in json.loads(runner.invoke(app, ["eval", str(tum), "--gt", str(gt), *args]).stdout)
    ]
    assert expected[0]["pairs"] == 794  # V1_02 with --duplicates first, as evo
    topics = [
        "/posestamped",
        "/posewithcovariancestamped",
        "/odometry",
        "/transformstamped",
        "/tf:world.body",
    ]
    for bag in (ros1, ros2):
        for topic in topics:
            res = runner.invoke(app, ["eval", f"{bag}:{topic}", "--gt", str(gt), *args])
            assert res.exit_code == 0, (bag, topic, res.output)
            assert [_stats(r) for r in json.loads(res.stdout)] == expected, (bag, topic)
    # exact stamps from the headers (the bag's receive times are 5 ms later)
    from_bag = read_trajectory(f"{ros1}:/odometry")
    np.testing.assert_array_equal(from_bag.t_ns, np.round(traj.t * 1e9).astype(np.int64))
    np.testing.assert_array_equal(from_bag.xyz, traj.xyz)
    # a bag topic as the reference, too
    res = runner.invoke(app, ["eval", str(tum), "--gt", f"{ros2}:/posestamped", "-f", "json"])
    assert res.exit_code == 0 and json.loads(res.stdout)[0]["rmse"] < 1e-9


def test_bag_errors_are_one_line_and_list_what_the_bag_holds(tmp_path):
    traj = _v102().subset(slice(0, 20))
    ros1, _ = write_bags(tmp_path, traj)
    gt = shared("euroc/V1_02_medium/V102_groundtruth.csv")
    cases = [
        (f"{ros1}:/nothing", ["has no topic /nothing", "/odometry (Odometry)", "/tf (TFMessage)"]),
        (f"{ros1}:/tf", ["holds transforms: name the frames, /tf:PARENT.CHILD"]),
        (f"{ros1}:/tf:world.camera", ["no transform world -> camera", "world.body", "world.other"]),
    ]
    for spec, fragments in cases:
        res = runner.invoke(app, ["eval", spec, "--gt", str(gt)])
        lines = res.stderr.strip().splitlines()
        assert res.exit_code == 1 and len(lines) == 1 and "Traceback" not in res.output, res.output
        for fragment in fragments:
            assert fragment in lines[0], lines[0]
    bad = tmp_path / "not.bag"
    bad.write_text("hello\n")
    res = runner.invoke(app, ["eval", f"{bad}:/odom", "--gt", str(gt)])
    assert res.exit_code == 1 and "cannot be read as a ROS bag" in res.stderr


@pytest.mark.parametrize("name", ["euroc/V1_02_medium/V102.txt", "euroc/V1_02_medium/V102_groundtruth.csv"])
def test_trajectories_go_to_evo_and_back_exactly(name):
    from evo.core.trajectory import PoseTrajectory3D
    from evo.tools import file_interface

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = read_trajectory(shared(name))
    ev = traj.to_evo()
    assert isinstance(ev, PoseTrajectory3D)
    back = Trajectory.from_evo(ev)
    for field in ("t", "xyz", "q"):
        np.testing.assert_array_equal(getattr(back, field), getattr(traj, field))
    if traj.t_ns is not None:
        np.testing.assert_array_equal(back.t_ns, traj.t_ns)
    # the same poses evo reads from the file itself (vibench normalises quaternions, as evo's
    # SE(3) matrices do), and evo's own computations agree on them
    read = (
        file_interface.read_euroc_csv_trajectory
        if name.endswith(".csv")
        else file_interface.read_tum_trajectory_file
    )
    own = read(str(shared(name)))
    np.testing.assert_array_equal(ev.timestamps, own.timestamps)
    np.testing.assert_array_equal(ev.positions_xyz, own.positions_xyz)
    unit = own.orientations_quat_wxyz / np.linalg.norm(own.orientations_quat_wxyz, axis=1, keepdims=True)
    np.testing.assert_allclose(ev.orientations_quat_wxyz, unit, rtol=0, atol=1e-15)
    assert ev.path_length == pytest.approx(traj.path_length(), rel=1e-12)


def test_unstamped_kitti_goes_to_evo_as_a_path():
    from evo.core.trajectory import PosePath3D, PoseTrajectory3D

    traj = read_trajectory(shared("kitti/KITTI_00_gt.txt"), times=None)
    unstamped = Trajectory(np.arange(len(traj)), traj.xyz, traj.q, stamped=False)
    ev = unstamped.to_evo()
    assert isinstance(ev, PosePath3D) and not isinstance(ev, PoseTrajectory3D)
    back = Trajectory.from_evo(ev)
    assert not back.stamped and np.array_equal(back.xyz, traj.xyz)
