"""Hand keypoints -> gripper (TCP) pose and aperture (thesis 3.4.2)."""

from handlfd.mapping.gripper import grip_state, hand_in_object_frames
from handlfd.mapping.hand_frame import tcp_frame_from_keypoints

__all__ = ["grip_state", "hand_in_object_frames", "tcp_frame_from_keypoints"]
