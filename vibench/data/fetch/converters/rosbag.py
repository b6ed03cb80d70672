"""ROS bags (ROS 1 ``.bag`` or a ROS 2 bag folder) to the EuRoC ASL layout, through ``rosbags``
(pure Python; no ROS install).

EuRoC publishes each sequence as a bag too: ``/cam0/image_raw`` and ``/cam1/image_raw``
(sensor_msgs/Image, mono8), ``/imu0`` (sensor_msgs/Imu) and the ground truth,
``/vicon/firefly_sbx/firefly_sbx`` (geometry_msgs/TransformStamped, Vicon rooms) or
``/leica/position`` (geometry_msgs/PointStamped, machine hall: position only). Written per
sequence, under ``<out>/mav0/``:

- ``cam0/data/<t_ns>.png`` and ``cam0/data.csv`` (mono8/mono16/rgb8/bgr8 images, losslessly);
- ``imu0/data.csv`` (gyro first, as EuRoC);
- ``state_groundtruth_estimate0/data.csv`` (8 columns: t, p, q w-first) from a pose topic, in the
  body frame when ``T_BS`` (the pose sensor's extrinsic, e.g. EuRoC's ``vicon0/sensor.yaml``) is
  given -- T_WB = T_WS T_BS^-1 -- else in the pose sensor's own frame (said in the summary);
  a position-only topic goes to ``leica0/data.csv`` and no pose ground truth is written.

Stamps are the messages' ``header.stamp`` (the sensor clock), as EuRoC's csv files. The output is
written beside ``out`` and renamed into place when complete.
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vibench.errors import InputFileError, VibenchError
from vibench.terminal.untrusted import printable, quoted

POSE_TOPICS = ("/vicon/firefly_sbx/firefly_sbx", "vicon/firefly_sbx/firefly_sbx")
POSITION_TOPICS = ("/leica/position",)
_ENCODINGS = {"mono8": (np.uint8, 1), "mono16": (np.uint16, 1), "rgb8": (np.uint8, 3), "bgr8": (np.uint8, 3)}


@dataclass
class Converted:
    out: Path
    frames: int = 0
    imu: int = 0
    poses: int = 0
    positions: int = 0
    notes: list[str] = field(default_factory=list)


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _image(msg: Any, bag: Path, where: str = "an image message") -> np.ndarray:
    """The image of a sensor_msgs/Image ``msg`` (``where`` names it in an error: topic, number,
    stamp); one whose data does not hold ``height`` rows of ``step`` bytes is refused."""
    enc = str(msg.encoding).lower()
    if enc not in _ENCODINGS:
        raise InputFileError(
            bag, f"{where}: image encoding {quoted(msg.encoding)} is not one of {', '.join(_ENCODINGS)}"
        )
    dtype, channels = _ENCODINGS[enc]
    itemsize = np.dtype(dtype).itemsize
    raw = bytes(msg.data)
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if step < width * channels * itemsize or step % itemsize or len(raw) < height * step:
        raise InputFileError(
            bag,
            f"{where}: its data holds {len(raw)} bytes, not {height} rows of {step} bytes (height x step) "
            f"of a {width}-pixel-wide {enc} image; the bag is truncated or corrupted",
        )
    data = np.frombuffer(
        raw[: height * step], dtype=np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    )
    rows = data.reshape(height, step // itemsize)
    image = rows[:, : msg.width * channels].reshape(msg.height, msg.width, channels)
    if enc == "rgb8":
        image = image[..., ::-1]  # cv2 writes BGR
    return np.ascontiguousarray(image.astype(dtype))


def _listed(topics: dict[str, Any]) -> str:
    """The bag's topic names for a message (they come from the file: shown printable)."""
    return ", ".join(printable(t) for t in sorted(topics))


def _quat_wxyz_to_matrix(q: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()


def _to_body(t_ws: np.ndarray, q_ws: np.ndarray, T_BS: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses of the body from poses of the sensor: T_WB = T_WS T_BS^-1 (q w-first)."""
    from scipy.spatial.transform import Rotation

    R_ws = _quat_wxyz_to_matrix(q_ws)
    T_SB = np.linalg.inv(T_BS)
    R = R_ws @ T_SB[:3, :3]
    p = t_ws + np.einsum("nij,j->ni", R_ws, T_SB[:3, 3])
    xyzw = Rotation.from_matrix(R).as_quat()
    return p, xyzw[:, [3, 0, 1, 2]]


def convert_bag(
    bag: Path,
    out: Path,
    *,
    camera_topic: str = "/cam0/image_raw",
    imu_topic: str = "/imu0",
    pose_topic: str | None = None,
    T_BS: np.ndarray | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Converted:
    """Convert ``bag`` into ``out`` (a sequence folder; must not exist) -- see the module docstring."""
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise VibenchError("converting ROS bags needs rosbags: pip install 'vibench[ros]'") from None
    import cv2

    bag, out = Path(bag), Path(out)
    if not bag.exists():
        raise InputFileError(bag, "no such file or folder")
    if out.exists():
        raise VibenchError(f"{out}: already exists; convert into a new folder")
    tmp = out.with_name(out.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    mav0 = tmp / "mav0"
    result = Converted(out)
    imu_rows: list[str] = []
    cam_rows: list[str] = []
    gt_t: list[int] = []
    gt_p: list[list[float]] = []
    gt_q: list[list[float]] = []
    positions: list[str] = []
    try:
        try:
            reader = AnyReader([bag], default_typestore=get_typestore(Stores.ROS1_NOETIC))
            reader.open()
        except Exception as exc:  # rosbags raises its own errors for files that are not bags
            raise InputFileError(bag, f"cannot be read as a ROS bag ({exc})") from None
        with contextlib.closing(reader):
            topics = {c.topic: c for c in reader.connections}
            pose = pose_topic or next((t for t in POSE_TOPICS if t in topics), None)
            position = None if pose_topic else next((t for t in POSITION_TOPICS if t in topics), None)
            wanted = [t for t in (camera_topic, imu_topic, pose, position) if t and t in topics]
            if imu_topic not in topics and camera_topic not in topics:
                raise InputFileError(
                    bag, f"has neither {camera_topic} nor {imu_topic} (topics: {_listed(topics)})"
                )
            if pose_topic and pose_topic not in topics:
                raise InputFileError(bag, f"has no topic {pose_topic} (topics: {_listed(topics)})")
            kinds = {
                camera_topic: ("sensor_msgs/msg/Image",),
                imu_topic: ("sensor_msgs/msg/Imu",),
                pose: ("geometry_msgs/msg/TransformStamped", "geometry_msgs/msg/PoseStamped"),
                position: ("geometry_msgs/msg/PointStamped",),
            }
            for topic in wanted:
                if topics[topic].msgtype not in kinds[topic]:
                    raise InputFileError(
                        bag,
                        f"topic {printable(topic)} holds {printable(topics[topic].msgtype)}, not "
                        f"{' or '.join(kinds[topic])}",
                    )
            conns = [topics[t] for t in wanted]
            total = sum(c.msgcount for c in conns)
            (mav0 / "cam0" / "data").mkdir(parents=True)
            for done, (conn, _, raw) in enumerate(reader.messages(connections=conns), start=1):
                msg: Any = reader.deserialize(raw, conn.msgtype)
                t = _stamp(msg)
                if conn.topic == camera_topic:
                    name = f"{t}.png"
                    where = f"message {len(cam_rows) + 1} on {printable(camera_topic)} (stamp {t} ns)"
                    if not cv2.imwrite(str(mav0 / "cam0" / "data" / name), _image(msg, bag, where)):
                        raise VibenchError(f"{mav0 / 'cam0' / 'data' / name}: cannot be written")
                    cam_rows.append(f"{t},{name}")
                elif conn.topic == imu_topic:
                    w, a = msg.angular_velocity, msg.linear_acceleration
                    imu_rows.append(f"{t},{w.x!r},{w.y!r},{w.z!r},{a.x!r},{a.y!r},{a.z!r}")
                elif conn.topic == pose:
                    tr = msg.transform if hasattr(msg, "transform") else msg.pose
                    p = tr.translation if hasattr(tr, "translation") else tr.position
                    q = tr.rotation if hasattr(tr, "rotation") else tr.orientation
                    gt_t.append(t)
                    gt_p.append([p.x, p.y, p.z])
                    gt_q.append([q.w, q.x, q.y, q.z])
                elif conn.topic == position:
                    positions.append(f"{t},{msg.point.x!r},{msg.point.y!r},{msg.point.z!r}")
                if progress is not None:
                    progress(done, total)
        _write(mav0, cam_rows, imu_rows, positions, gt_t, gt_p, gt_q, T_BS, result, pose, position)
        tmp.replace(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return result


def _write(
    mav0: Path,
    cam_rows: list[str],
    imu_rows: list[str],
    positions: list[str],
    gt_t: list[int],
    gt_p: list[list[float]],
    gt_q: list[list[float]],
    T_BS: np.ndarray | None,
    result: Converted,
    pose: str | None,
    position: str | None,
) -> None:
    def csv(path: Path, header: str, rows: list[str]) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        rows = sorted(rows, key=lambda r: int(r.split(",", 1)[0]))
        path.write_text(header + "\n" + "".join(r + "\n" for r in rows))

    if cam_rows:
        csv(mav0 / "cam0" / "data.csv", "#timestamp [ns],filename", cam_rows)
    else:
        shutil.rmtree(mav0 / "cam0")
    if imu_rows:
        csv(
            mav0 / "imu0" / "data.csv",
            "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
            "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]",
            imu_rows,
        )
    result.frames, result.imu = len(cam_rows), len(imu_rows)
    if gt_t:
        order = np.argsort(np.asarray(gt_t, dtype=np.int64), kind="stable")
        t = np.asarray(gt_t, dtype=np.int64)[order]
        p, q = np.asarray(gt_p)[order], np.asarray(gt_q)[order]
        if T_BS is not None:
            p, q = _to_body(p, q, T_BS)
            result.notes.append(f"ground truth from {pose}, moved to the body frame with the given T_BS")
        else:
            result.notes.append(
                f"ground truth from {pose} is the pose of that sensor (e.g. the Vicon markers), not of the "
                "body: give its T_BS (EuRoC: mav0/vicon0/sensor.yaml) for body-frame poses"
            )
        rows = [
            f"{ti},{pi[0]!r},{pi[1]!r},{pi[2]!r},{qi[0]!r},{qi[1]!r},{qi[2]!r},{qi[3]!r}"
            for ti, pi, qi in zip(t.tolist(), p.tolist(), q.tolist(), strict=True)
        ]
        csv(
            mav0 / "state_groundtruth_estimate0" / "data.csv",
            "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []",
            rows,
        )
        result.poses = len(rows)
    if positions:
        csv(mav0 / "leica0" / "data.csv", "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m]", positions)
        result.positions = len(positions)
        if not gt_t:
            result.notes.append(
                f"{position} holds positions only: no pose ground truth written (EuRoC's ASL zip of a "
                "machine-hall sequence has state_groundtruth_estimate0)"
            )
