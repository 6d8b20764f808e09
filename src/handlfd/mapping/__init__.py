"""Hand keypoints -> gripper (TCP) pose and aperture (thesis 3.4.2)."""

from handlfd.mapping.hand_frame import tcp_frame_from_keypoints

__all__ = ["tcp_frame_from_keypoints"]
