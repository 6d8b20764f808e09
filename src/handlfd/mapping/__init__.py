"""Hand keypoints -> gripper (TCP) pose and aperture (thesis 3.4.2)."""

from handlfd.mapping.gripper import grip_state, hand_in_object_frames
from handlfd.mapping.hand_frame import (
    angular_speed,
    palm_frame_from_keypoints,
    tcp_frame_from_hand,
    tcp_frame_from_keypoints,
)
from handlfd.mapping.tcp import TcpTrack, raw_tcp, tcp_track, track_hand

__all__ = [
    "TcpTrack",
    "angular_speed",
    "grip_state",
    "hand_in_object_frames",
    "palm_frame_from_keypoints",
    "raw_tcp",
    "tcp_frame_from_hand",
    "tcp_frame_from_keypoints",
    "tcp_track",
    "track_hand",
]
