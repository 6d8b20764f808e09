"""The TCP track of a processed hand: pose on the rotation group, kinematics and grip.

The hand comes from :func:`handlfd.processing.hand.smooth_hand` (reference frame, uniform
time base); the TCP from its keypoints (:func:`tcp_frame_from_hand`), its orientation then
smoothed on the rotation group. Quaternions are (x, y, z, w).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import (
    apply_transform,
    euler_xyz_from_matrix,
    matrix_from_quat,
    quat_from_matrix,
)
from handlfd.mapping.gripper import grip_state
from handlfd.mapping.hand_frame import tcp_frame_from_hand, tcp_frame_from_keypoints
from handlfd.processing.config import ProcessingConfig
from handlfd.processing.hand import HandTrack, smooth_hand
from handlfd.processing.rotations import euler_xyz_continuous, quat_continuity, smooth_orientation
from handlfd.recording.format import INDEX_MCP, INDEX_TIP, THUMB_TIP

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TcpTrack:
    """The hand and its TCP on the output time base, in the reference frame."""

    hand: HandTrack
    p: FloatArray  # (T, 3) TCP position [m]
    q: FloatArray  # (T, 4) orientation (x, y, z, w), sign-continuous
    R: FloatArray  # (T, 3, 3) the same as matrices (NaN where unknown)
    euler: FloatArray  # (T, 3) Euler angles [rad], R = Rx(a) Ry(b) Rz(c), unwrapped
    v: FloatArray  # (T, 3) velocity [m/s]
    a: FloatArray  # (T, 3) acceleration [m/s^2]
    aperture: FloatArray  # (T,) |index tip - thumb tip| [m]
    grip_closed: NDArray[np.bool_]  # (T,) fingers closed, with hysteresis


def quats_where_valid(R: FloatArray) -> FloatArray:
    """Sign-continuous quaternions (N, 4) of rotation matrices (N, 3, 3), NaN where unknown."""
    q = np.full((R.shape[0], 4), np.nan)
    ok = np.all(np.isfinite(R.reshape(R.shape[0], -1)), axis=1)
    if ok.any():
        q[ok] = quat_from_matrix(R[ok])
    return quat_continuity(q)


def track_hand(
    t: FloatArray,
    keypoints_cam: FloatArray,
    grid: FloatArray,
    config: ProcessingConfig,
    T_ref_cam: FloatArray | None = None,
) -> tuple[HandTrack, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The hand alone: smoothed keypoints, TCP position, orientation and aperture on ``grid``.

    Usable on hand-only data (no markers), e.g. FPHA skeletons, with
    ``T_ref_cam`` the identity.

    Returns
    -------
    hand : HandTrack
    p_tcp : ndarray, shape (T, 3)
    q_tcp : ndarray, shape (T, 4)
        Smoothed on the rotation group, sign-continuous (x, y, z, w).
    R_tcp : ndarray, shape (T, 3, 3)
    aperture : ndarray, shape (T,)
    """
    T_ref_cam = np.eye(4) if T_ref_cam is None else T_ref_cam
    hand = smooth_hand(t, keypoints_cam, T_ref_cam, grid, config)
    kp = hand.keypoints
    p_tcp, R_raw, aperture = tcp_frame_from_hand(kp)
    q_tcp = smooth_orientation(grid, quats_where_valid(R_raw), config.orientation_cutoff_hz)
    R_tcp = np.full((grid.size, 3, 3), np.nan)
    q_ok = np.all(np.isfinite(q_tcp), axis=1)
    R_tcp[q_ok] = matrix_from_quat(q_tcp[q_ok])
    return hand, p_tcp, q_tcp, R_tcp, aperture


def tcp_track(
    t: FloatArray,
    keypoints_cam: FloatArray,
    grid: FloatArray,
    config: ProcessingConfig,
    T_ref_cam: FloatArray,
) -> TcpTrack:
    """:func:`track_hand`, with the TCP's Euler angles, velocity, acceleration and grip.

    ``t`` (N,) and ``keypoints_cam`` (N, 21, 3): the hand stream [s], [m] in the camera
    frame; ``grid`` (T,): the uniform output times [s] at ``config.rate_hz``."""
    dt = 1.0 / config.rate_hz
    hand, p_tcp, q_tcp, R_tcp, aperture = track_hand(t, keypoints_cam, grid, config, T_ref_cam)
    euler = euler_xyz_continuous(R_tcp)
    v_tcp = np.gradient(p_tcp, dt, axis=0)
    a_tcp = np.gradient(v_tcp, dt, axis=0)
    grip = grip_state(aperture, config.aperture_hysteresis_m)
    return TcpTrack(hand, p_tcp, q_tcp, R_tcp, euler, v_tcp, a_tcp, aperture, grip)


def raw_tcp(keypoints_cam: FloatArray, T_ref_cam: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The TCP of the raw keypoints (N, 21, 3), before any filtering, as the thesis saw it.

    Returns its position (N, 3) in the camera frame, and the Euler angles (N, 3) [rad] of
    its frame in the reference frame, not unwrapped (NaN where a keypoint is missing).
    """
    raw_I, raw_T, raw_B = (keypoints_cam[:, k] for k in (INDEX_TIP, THUMB_TIP, INDEX_MCP))
    raw_p_cam, raw_R_cam, _ = tcp_frame_from_keypoints(raw_B, raw_I, raw_T)
    raw_R_ref = np.einsum("ij,njk->nik", T_ref_cam[:3, :3], raw_R_cam)
    raw_euler = np.full((keypoints_cam.shape[0], 3), np.nan)
    ok = np.all(np.isfinite(raw_R_ref.reshape(-1, 9)), axis=1)
    if ok.any():
        raw_euler[ok] = euler_xyz_from_matrix(raw_R_ref[ok])  # not unwrapped: as the thesis saw it
    return raw_p_cam, apply_transform(T_ref_cam, raw_p_cam), raw_euler
