"""ROS 1 / ROS 2 bags to and from recordings, with the pure-Python ``rosbags`` (no ROS).

Topics (the defaults of both directions):

- hand: ``geometry_msgs/PoseArray`` on ``/handlfd/hand`` — 21 poses in MediaPipe order,
  positions = keypoints [m] (NaN: not estimated), in the camera frame;
- markers: ``tf2_msgs/TFMessage`` on ``/tf`` with child frames ``marker_<id>`` (the
  pose of marker ``id`` in the camera frame, c_T_o), or ``geometry_msgs/PoseStamped``
  topics named per marker (``--pose-topic 3=/aruco/cube3``).

Times: header stamps, from 0 at the earliest message. A ``.bag`` file is ROS 1, a folder
(sqlite3 or mcap) ROS 2.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import RecordingError

FloatArray = NDArray[np.float64]
HAND_TOPIC = "/handlfd/hand"
TF_TOPIC = "/tf"
MARKER_FRAME = "marker_{}"
CAMERA_FRAME = "camera"
POSE_ARRAY = "geometry_msgs/msg/PoseArray"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"


def _require() -> Any:
    from handlfd.extras import require

    return require("rosbags", "capture", "ROS bags", RecordingError)


def _stamp(header: Any) -> float:
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def import_rosbag(
    path: str | Path,
    *,
    hand_topic: str = HAND_TOPIC,
    pose_topics: dict[int, str] | None = None,
    tf_topic: str = TF_TOPIC,
) -> Any:
    """A :class:`~handlfd.recording.Recording` from a bag (see the module docstring)."""
    _require()
    from handlfd.recording import Recording, with_lacks

    path = Path(path)
    if not path.exists():
        raise RecordingError(f"{path} does not exist; pass a ROS 1 .bag file or ROS 2 bag folder.")
    pose_topics = pose_topics or {}
    hand, markers = _read_bag(path, hand_topic, pose_topics, tf_topic)
    if not hand:
        raise RecordingError(f"{path}: {hand_topic} has no messages.")
    t0 = min([h[0] for h in hand] + [m[0] for v in markers.values() for m in v])
    hand.sort(key=lambda h: h[0])
    t = np.array([h[0] for h in hand]) - t0
    keypoints = np.stack([h[1] for h in hand])
    seen = np.all(np.isfinite(keypoints), axis=2)
    frame_t, frame_p, frame_q = _marker_rows(markers, t0)
    return with_lacks(
        Recording(
            hand_t=t,
            keypoint_t=np.where(seen, t[:, None], np.nan),
            keypoints=np.where(seen[..., None], keypoints, np.nan),
            marker_t=frame_t.copy(),
            marker_p=frame_p.copy(),
            frame_t=frame_t,
            frame_p=frame_p,
            frame_q=frame_q,
            meta={"source": "ros bag", "file": str(path), "hand_topic": hand_topic},
        )
    )


#: Marker id -> its samples (stamp [s], position [m], quaternion x, y, z, w as sent).
MarkerSamples = dict[int, list[tuple[float, FloatArray, FloatArray]]]


def _read_bag(
    path: Path, hand_topic: str, pose_topics: dict[int, str], tf_topic: str
) -> tuple[list[tuple[float, FloatArray]], MarkerSamples]:
    """The hand samples (stamp [s], keypoints (21, 3) [m]) and the marker samples of the
    bag, in the order of its messages."""
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    hand: list[tuple[float, FloatArray]] = []
    markers: MarkerSamples = {}
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            topics = {c.topic: c.msgtype for c in reader.connections}
            by_topic = {v: k for k, v in pose_topics.items()}
            _check_topics(path, topics, hand_topic, by_topic)
            wanted = [c for c in reader.connections if c.topic in (hand_topic, tf_topic, *by_topic)]
            for conn, _, raw in reader.messages(connections=wanted):
                msg = reader.deserialize(raw, conn.msgtype)
                if conn.topic == hand_topic:
                    if len(msg.poses) != 21:
                        raise RecordingError(
                            f"{path}: a {hand_topic} message has {len(msg.poses)} poses; the "
                            "hand needs 21 (MediaPipe order)."
                        )
                    kp = np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses])
                    hand.append((_stamp(msg.header), kp))
                elif conn.topic in by_topic:
                    _add_pose(markers, by_topic[conn.topic], _stamp(msg.header), msg.pose)
                elif conn.msgtype == TF_MESSAGE:
                    _add_marker_transforms(markers, msg, pose_topics)
    except AnyReaderError as exc:
        raise RecordingError(f"{path} is not a readable ROS bag ({exc}).") from None
    return hand, markers


def _check_topics(
    path: Path, topics: dict[str, str], hand_topic: str, by_topic: dict[str, int]
) -> None:
    """Raise unless the bag has the hand topic (a PoseArray) and every pose topic."""
    if hand_topic not in topics:
        raise RecordingError(
            f"{path} has no hand topic {hand_topic} (it has "
            f"{', '.join(sorted(topics)) or 'no topics'}); pass --hand-topic."
        )
    if topics[hand_topic] != POSE_ARRAY:
        raise RecordingError(
            f"{path}: {hand_topic} is {topics[hand_topic]}, not {POSE_ARRAY} with 21 keypoints."
        )
    missing = [t for t in by_topic if t not in topics]
    if missing:
        raise RecordingError(f"{path} has no pose topic {', '.join(missing)}.")


def _add_marker_transforms(markers: MarkerSamples, msg: Any, pose_topics: dict[int, str]) -> None:
    """The transforms of a TF message to child frames ``marker_<id>`` (id 0..7, not read
    from a pose topic) into ``markers``."""
    for tr in msg.transforms:
        name = tr.child_frame_id.lstrip("/")
        prefix = MARKER_FRAME.format("")
        if name.startswith(prefix) and name[len(prefix) :].isdigit():
            mid = int(name[len(prefix) :])
            if 0 <= mid < 8 and mid not in pose_topics:
                _add_tf(markers, mid, _stamp(tr.header), tr.transform)


def _marker_rows(markers: MarkerSamples, t0: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Marker samples as rows: one row per distinct stamp over all markers (at least one),
    times [s] from ``t0``, positions [m], unit quaternions; NaN where a marker has none."""
    stamps = sorted({round(s - t0, 9) for v in markers.values() for s, _, _ in v})
    row = {s: i for i, s in enumerate(stamps)}
    n = max(len(stamps), 1)
    frame_t = np.full((n, 8), np.nan)
    frame_p = np.full((n, 8, 3), np.nan)
    frame_q = np.full((n, 8, 4), np.nan)
    for mid, samples in markers.items():
        for s, p, q in samples:
            i = row[round(s - t0, 9)]
            frame_t[i, mid], frame_p[i, mid], frame_q[i, mid] = s - t0, p, q / np.linalg.norm(q)
    return frame_t, frame_p, frame_q


def _add_pose(markers: dict, mid: int, stamp: float, pose: Any) -> None:  # type: ignore[type-arg]
    p = np.array([pose.position.x, pose.position.y, pose.position.z])
    q = np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w])
    markers.setdefault(mid, []).append((stamp, p, q))


def _add_tf(markers: dict, mid: int, stamp: float, tr: Any) -> None:  # type: ignore[type-arg]
    p = np.array([tr.translation.x, tr.translation.y, tr.translation.z])
    q = np.array([tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w])
    markers.setdefault(mid, []).append((stamp, p, q))


def export_rosbag(
    rec: Any, path: str | Path, *, ros: int = 2, hand_topic: str = HAND_TOPIC
) -> Path:
    """Write recording ``rec`` as a bag: ROS 1 (``path`` a .bag file) or ROS 2 (a folder)."""
    _require()
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    if path.exists():
        raise RecordingError(f"{path} exists; choose another --out.")
    if ros not in (1, 2):
        raise RecordingError(f"--ros must be 1 or 2, not {ros}.")
    store = get_typestore(Stores.ROS1_NOETIC if ros == 1 else Stores.ROS2_HUMBLE)
    if TF_MESSAGE not in store.types:  # the ROS 1 store has no tf2_msgs
        from rosbags.typesys import get_types_from_msg

        store.register(
            get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TF_MESSAGE)
        )
    T = store.types
    Time = T["builtin_interfaces/msg/Time"]

    def header(t: float, frame: str = CAMERA_FRAME) -> Any:
        sec = int(np.floor(t))
        return T["std_msgs/msg/Header"](
            stamp=Time(sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000),
            frame_id=frame,
            **({"seq": 0} if ros == 1 else {}),
        )

    Point, Quat = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    Pose, PoseArray = T["geometry_msgs/msg/Pose"], T[POSE_ARRAY]
    Vec, Transform = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Transform"]
    TStamped, TFMessage = T["geometry_msgs/msg/TransformStamped"], T[TF_MESSAGE]
    identity = Quat(x=0.0, y=0.0, z=0.0, w=1.0)
    messages: list[tuple[float, str, str, Any]] = []
    for i, t in enumerate(rec.hand_t):
        poses = [
            Pose(position=Point(x=float(k[0]), y=float(k[1]), z=float(k[2])), orientation=identity)
            for k in rec.keypoints[i]
        ]
        messages.append(
            (float(t), hand_topic, POSE_ARRAY, PoseArray(header=header(t), poses=poses))
        )
    for i in range(rec.frame_t.shape[0]):
        for m in range(8):
            tm = rec.frame_t[i, m]
            if not np.isfinite(tm):
                continue
            p, q = rec.frame_p[i, m], rec.frame_q[i, m]
            tr = TStamped(
                header=header(tm),
                child_frame_id=MARKER_FRAME.format(m),
                transform=Transform(
                    translation=Vec(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                    rotation=Quat(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
                ),
            )
            messages.append((float(tm), TF_TOPIC, TF_MESSAGE, TFMessage(transforms=[tr])))
    messages.sort(key=lambda m: m[0])
    if ros == 1:
        from rosbags.rosbag1 import Writer as Writer1

        writer: Any = Writer1(path)
        serialize = store.serialize_ros1
    else:
        from rosbags.rosbag2 import Writer as Writer2

        writer = Writer2(path, version=8)
        serialize = store.serialize_cdr
    with writer:
        conns = {
            topic: writer.add_connection(topic, msgtype, typestore=store)
            for topic, msgtype in {(m[1], m[2]) for m in messages}
        }
        base = 1_000_000_000  # stamps from 1 s (some tools dislike 0)
        for t, topic, msgtype, msg in messages:
            writer.write(conns[topic], base + int(round(t * 1e9)), serialize(msg, msgtype))
    return path
