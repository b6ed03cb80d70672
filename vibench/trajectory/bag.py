"""Trajectories in ROS bags, as ``evo_ape bag`` reads them: ``recording.bag:/topic`` (ROS 1) or
``bag_folder:/topic`` (ROS 2, the folder with ``metadata.yaml``), through the ``ros`` extra
(rosbags; no ROS install needed).

Topics of ``geometry_msgs/PoseStamped``, ``geometry_msgs/PoseWithCovarianceStamped``,
``nav_msgs/Odometry`` and ``geometry_msgs/TransformStamped`` give one pose per message at its
header stamp (exact nanoseconds). ``/tf`` (``tf2_msgs/TFMessage``) takes evo's frame syntax,
``/tf:PARENT.CHILD``: the transforms from ``PARENT`` to ``CHILD`` (``T_PARENT_CHILD``, the pose of
the child in the parent frame). A missing topic, frame pair or message type is a one-line error
naming the bag and listing what it holds.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vibench.errors import InputFileError, VibenchError
from vibench.terminal.untrusted import printable

#: Message types that carry one pose each, and where the pose is in them.
POSE_TYPES = {
    "geometry_msgs/msg/PoseStamped": "pose",
    "geometry_msgs/msg/PoseWithCovarianceStamped": "pose.pose",
    "nav_msgs/msg/Odometry": "pose.pose",
    "geometry_msgs/msg/TransformStamped": "transform",
}
TF_TYPE = "tf2_msgs/msg/TFMessage"


def split_spec(text: str | Path) -> tuple[Path, str] | None:
    """``(bag, topic)`` when ``text`` is ``BAG:/TOPIC`` with an existing bag file or folder
    before the colon, else None (an ordinary path)."""
    text = str(text)
    at = text.find(":/")
    while at > 0:
        bag = Path(text[:at])
        if bag.exists():
            return bag, text[at + 1 :]
        at = text.find(":/", at + 1)
    return None


def is_bag_spec(text: str | Path) -> bool:
    return split_spec(text) is not None


def _field(msg: Any, path: str) -> Any:
    for part in path.split("."):
        msg = getattr(msg, part)
    return msg


def _pose(obj: Any) -> tuple[list[float], list[float]]:
    """Position and quaternion (x y z w) of a Pose or a Transform."""
    p = obj.position if hasattr(obj, "position") else obj.translation
    q = obj.orientation if hasattr(obj, "orientation") else obj.rotation
    return [p.x, p.y, p.z], [q.x, q.y, q.z, q.w]


def _stamp(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _listed(topics: dict[str, str]) -> str:
    return ", ".join(f"{printable(t)} ({printable(k.rsplit('/', 1)[-1])})" for t, k in sorted(topics.items()))


@dataclass
class BagPoses:
    """The poses of one topic, in stamp order, before the checks every reader's output gets."""

    where: Path  # BAG:/TOPIC, as files are named in messages
    t_ns: np.ndarray
    xyz: np.ndarray
    q: np.ndarray  # x y z w
    meta: dict[str, str]


def read_bag(spec: str | Path) -> BagPoses:
    """The poses of ``BAG:/TOPIC`` (module docstring); :func:`vibench.trajectory.read_trajectory`
    makes them a Trajectory."""
    found = split_spec(spec)
    if found is None:
        raise InputFileError(Path(str(spec).split(":/", 1)[0]), "no such bag file or folder")
    bag, topic = found
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise VibenchError("reading ROS bags needs rosbags: pip install 'vibench[ros]'") from None
    name, _, frames = topic.partition(":")
    try:
        reader = AnyReader([bag], default_typestore=get_typestore(Stores.ROS1_NOETIC))
        reader.open()
    except Exception as exc:  # rosbags raises its own errors for what is not a bag
        raise InputFileError(bag, f"cannot be read as a ROS bag ({printable(exc)})") from None
    stamps: list[int] = []
    xyz: list[list[float]] = []
    q: list[list[float]] = []
    with contextlib.closing(reader):
        topics = {c.topic: c.msgtype for c in reader.connections}
        if name not in topics:
            raise InputFileError(bag, f"has no topic {printable(name)} (topics: {_listed(topics)})")
        kind = topics[name]
        if kind != TF_TYPE and kind not in POSE_TYPES:
            raise InputFileError(
                bag,
                f"topic {printable(name)} holds {printable(kind)}, not a pose: one of "
                f"{', '.join(t.replace('/msg/', '/') for t in (*POSE_TYPES, TF_TYPE))}",
            )
        if kind == TF_TYPE and "." not in frames:
            raise InputFileError(
                bag, f"{printable(name)} holds transforms: name the frames, {name}:PARENT.CHILD"
            )
        parent, _, child = frames.partition(".")
        pairs: set[tuple[str, str]] = set()
        conns = [c for c in reader.connections if c.topic == name]
        for conn, _, raw in reader.messages(connections=conns):
            msg: Any = reader.deserialize(raw, conn.msgtype)
            if kind == TF_TYPE:
                for tf in msg.transforms:
                    pair = (str(tf.header.frame_id).lstrip("/"), str(tf.child_frame_id).lstrip("/"))
                    pairs.add(pair)
                    if pair == (parent.lstrip("/"), child.lstrip("/")):
                        stamps.append(_stamp(tf.header))
                        p, r = _pose(tf.transform)
                        xyz.append(p)
                        q.append(r)
                continue
            stamps.append(_stamp(msg.header))
            p, r = _pose(_field(msg, POSE_TYPES[kind]))
            xyz.append(p)
            q.append(r)
    if not stamps:
        held = ", ".join(f"{printable(a)}.{printable(b)}" for a, b in sorted(pairs)) or "none"
        what = (
            f"no transform {printable(parent)} -> {printable(child)} (frames: {held})"
            if kind == TF_TYPE
            else "no messages"
        )
        raise InputFileError(bag, f"{printable(topic)}: {what}")
    t_ns = np.array(stamps, dtype=np.int64)
    order = np.argsort(t_ns, kind="stable")  # bags are in receive order
    meta = {"bag": str(bag), "topic": topic}
    return BagPoses(Path(f"{bag}:{topic}"), t_ns[order], np.array(xyz)[order], np.array(q)[order], meta)
