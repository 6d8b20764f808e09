"""Object tracks: outliers rejected, resting objects held still, lost markers filled from facts.

Two facts of a table-top demonstration make object tracks far better than
filtering alone can:

1. An object moves only while the hand touches it. Away from the hand it
   rests, and its best estimate is the robust average of all its
   observations in that rest (this removes noise and the slow "height
   oscillation" of thesis 3.7, and fills any gap while it rests).
2. A held object moves with the hand. When its marker is lost while the hand
   carries it (occluded by the hand, thesis 4.4), its pose follows the TCP
   with the hand-to-object transform seen at the gap's edges (o_T_h, eq. 3.6).

Elsewhere (pushed, briefly unseen) the robust smoother's fit is used; gaps
longer than ``max_gap_s`` that no fact explains stay missing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from handlfd.geometry import (
    invert_transform,
    pq_from_transform,
    quat_from_matrix,
    transform_from_pq,
    transform_from_Rp,
)
from handlfd.processing.align import nearest_observation
from handlfd.processing.config import ProcessingConfig
from handlfd.processing.rotations import average_quat, quat_angle, quat_continuity
from handlfd.processing.smoothing import whittaker
from handlfd.recording import Recording

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: How each output sample of an object was obtained.
SOURCE_SMOOTHED, SOURCE_RESTING, SOURCE_HAND, SOURCE_MISSING = 0, 1, 2, 3


@dataclass(frozen=True)
class ObjectTrack:
    """One object on the output time base (reference frame)."""

    marker: int
    p: FloatArray  # (T, 3) marker position [m]
    q: FloatArray  # (T, 4) orientation (x, y, z, w)
    observed: BoolArray  # (T,) an inlier observation within align_gap_s
    source: NDArray[np.int8]  # (T,) SOURCE_* per sample
    n_observations: int
    n_position_outliers: int
    n_orientation_outliers: int
    longest_gap_s: float
    raw_t: FloatArray  # observation times [s]
    raw_p: FloatArray  # (n, 3) observed positions in the reference frame
    raw_q: FloatArray  # (n, 4) observed orientations in the reference frame


def _runs(mask: BoolArray) -> list[tuple[int, int]]:
    """Half-open index ranges [a, b) where ``mask`` is True."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def _dilate(mask: BoolArray, n: int) -> BoolArray:
    if n <= 0 or not mask.any():
        return mask
    kernel = np.ones(2 * n + 1)
    return np.convolve(mask.astype(float), kernel, mode="same") > 0


def object_observations(
    rec: Recording, marker: int, T_ref_cam: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Times, positions (n, 3) and quaternions (n, 4) of a marker in the reference frame.

    Poses come from ``coordinate_frame.csv``; a marker only ever seen in
    ``object_trajectory.csv`` gets its positions with an upright orientation.
    """
    seen = rec.frame_seen[:, marker]
    if seen.any():
        t = rec.frame_t[seen, marker]
        T = T_ref_cam @ transform_from_pq(rec.frame_p[seen, marker], rec.frame_q[seen, marker])
        p, q = pq_from_transform(T)
    else:
        seen = rec.marker_seen[:, marker]
        t = rec.marker_t[seen, marker]
        p = (T_ref_cam[:3, :3] @ rec.marker_p[seen, marker].T).T + T_ref_cam[:3, 3]
        q = np.tile([0.0, 0.0, 0.0, 1.0], (t.size, 1))
    order = np.argsort(t, kind="stable")
    return t[order], p[order], quat_continuity(q[order])


def process_object(
    rec: Recording,
    marker: int,
    T_ref_cam: FloatArray,
    grid: FloatArray,
    p_tcp: FloatArray,
    R_tcp: FloatArray,
    config: ProcessingConfig,
) -> ObjectTrack:
    """Track one object on ``grid`` given the smoothed TCP poses there."""
    t_o, p_o, q_o = object_observations(rec, marker, T_ref_cam)
    n_grid = grid.size
    dt = float(grid[1] - grid[0])
    pos_fit = whittaker(t_o, p_o, grid, config.object_cutoff_hz, robust_scale_floor=0.002)
    rot_fit = whittaker(t_o, q_o, grid, config.object_cutoff_hz, robust_scale_floor=0.015)
    pos_in = pos_fit.weights > 0
    rot_in = rot_fit.weights > 0
    inlier = pos_in & rot_in
    p_s = pos_fit.z
    q_s = rot_fit.z / np.linalg.norm(rot_fit.z, axis=1, keepdims=True)

    # -- where the hand is near (touching, pushing, holding) -------------------
    tcp_ok = np.all(np.isfinite(p_tcp), axis=1)
    p_tcp_filled = p_tcp.copy()
    if not tcp_ok.all() and tcp_ok.any():
        for c in range(3):
            p_tcp_filled[:, c] = np.interp(grid, grid[tcp_ok], p_tcp[tcp_ok, c])
    tcp_at_obs = np.stack([np.interp(t_o, grid, p_tcp_filled[:, c]) for c in range(3)], axis=1)
    near_obs = np.linalg.norm(tcp_at_obs - p_o, axis=1) < config.hand_near_m
    near_obs &= inlier
    idx, _ = nearest_observation(grid, t_o[inlier], np.inf)
    prev_i = np.clip(
        np.searchsorted(t_o[inlier], grid, side="right") - 1, 0, max(inlier.sum() - 1, 0)
    )
    next_i = np.clip(np.searchsorted(t_o[inlier], grid, side="left"), 0, max(inlier.sum() - 1, 0))
    near_in = near_obs[inlier]
    if near_in.size:
        near = near_in[prev_i] | near_in[next_i]
        at_obs = np.abs(t_o[inlier][idx] - grid) <= config.align_gap_s
        near = np.where(at_obs, near_in[idx], near)
    else:
        near = np.zeros(n_grid, dtype=bool)
    near = _dilate(near, int(round(0.25 / dt)))

    p_out = p_s.copy()
    q_out = q_s.copy()
    source = np.full(n_grid, SOURCE_SMOOTHED, dtype=np.int8)
    t_in, p_in, q_in = t_o[inlier], p_o[inlier], q_o[inlier]

    def rest_pose(a: float, b: float) -> tuple[FloatArray, FloatArray, float] | None:
        """Robust average pose of the observations in [a, b], and their robust spread [m]."""
        m = (t_in >= a) & (t_in <= b)
        if not m.any():
            return None
        p = np.median(p_in[m], axis=0)
        spread = (
            1.4826 * float(np.median(np.linalg.norm(p_in[m] - p, axis=1))) if m.sum() > 3 else 0.0
        )
        return p, average_quat(q_in[m]), spread

    # -- within each span near the hand: when did the object really move? ------
    moving = np.zeros(n_grid, dtype=bool)
    thr = config.static_motion_m
    for a, b in _runs(near):
        onset, offset = _motion_interval(t_in, p_in, grid[a], grid[b - 1], thr, rest_pose)
        if onset is None or offset is None:
            continue
        moving |= (grid >= onset - 0.1) & (grid <= offset + 0.1)

    # -- unseen between two different rests: it was moved while unseen ----------
    jumps = np.zeros(n_grid, dtype=bool)
    for j in np.flatnonzero(np.diff(t_in) > config.hand_fill_gap_s):
        t_a, t_b = t_in[j], t_in[j + 1]
        pa = np.median(p_in[(t_in >= t_a - 0.5) & (t_in <= t_a)], axis=0)
        pb = np.median(p_in[(t_in >= t_b) & (t_in <= t_b + 0.5)], axis=0)
        span = (grid > t_a) & (grid < t_b)
        # Only where nothing else says it moved (a motion near the hand is filled below).
        if np.linalg.norm(pa - pb) > MOVED_UNSEEN_M and not moving[span].any():
            jumps |= span
    moving |= jumps

    # -- rests: the robust average of the observations of each rest ------------
    for a, b in _runs(~moving):
        pose = rest_pose(grid[a], grid[b - 1])
        if pose is None:  # unseen while resting: the pose it had when last (or next) seen
            earlier = t_in[t_in <= grid[a]]
            later = t_in[t_in >= grid[b - 1]]
            if earlier.size:
                pose = rest_pose(earlier.max() - 1.0, earlier.max())
            elif later.size:
                pose = rest_pose(later.min(), later.min() + 1.0)
        if pose is None:
            continue
        p_out[a:b] = pose[0]
        q_out[a:b] = pose[1]
        source[a:b] = SOURCE_RESTING

    # -- moving spans: smoothed fit, lost markers filled from the hand ---------
    # Where the hand's orientation is unknown, the nearest known one (not the identity: a
    # hand-to-object transform taken there would turn the carried object upside down).
    R_ok = np.flatnonzero(np.all(np.isfinite(R_tcp.reshape(n_grid, 9)), axis=1))
    if R_ok.size:
        nearest_R, _ = nearest_observation(grid, grid[R_ok], np.inf)
        R_filled = R_tcp[R_ok[nearest_R]]
    else:
        R_filled = np.broadcast_to(np.eye(3), R_tcp.shape)
    T_tcp = transform_from_Rp(R_filled, p_tcp_filled)
    for a, b in _runs(moving):
        span_t = grid[a:b]
        near_obs_t = t_in[(t_in >= span_t[0] - 0.5) & (t_in <= span_t[-1] + 0.5)]
        if near_obs_t.size:
            jj, _ = nearest_observation(span_t, near_obs_t, np.inf)
            far = np.abs(near_obs_t[jj] - span_t) > config.hand_fill_gap_s
        else:
            far = np.ones(span_t.size, dtype=bool)
        for ga, gb in _runs(far):
            g0, g1 = a + ga, a + gb  # grid indices of the gap
            fill = None
            if jumps[g0:g1].all() and 0 < g0 and g1 < n_grid:
                fill = _moved_unseen(T_tcp, g0, g1, p_out, q_out)
            if fill is None:
                fill = _fill_gap(t_in, p_in, q_in, grid, T_tcp, g0, g1, p_out, q_out)
            if fill is not None:
                poses, carried = fill
                p_out[g0:g1] = poses[:, :3, 3]
                q_out[g0:g1] = quat_from_matrix(poses[:, :3, :3])
                source[g0:g1] = np.where(carried, SOURCE_HAND, SOURCE_RESTING)
            elif jumps[g0:g1].all() and 0 < g0:
                # Moved unseen, and the hand does not say how: where it was until seen again.
                p_out[g0:g1] = p_out[g0 - 1]
                q_out[g0:g1] = q_out[g0 - 1]
                source[g0:g1] = SOURCE_RESTING
            elif (g1 - g0) * dt > config.max_gap_s:
                p_out[g0:g1] = np.nan
                q_out[g0:g1] = np.nan
                source[g0:g1] = SOURCE_MISSING
        _blend_edges(p_out, q_out, source, a, b, int(round(0.2 / dt)))

    _, obs_ok = nearest_observation(grid, t_in, config.align_gap_s)
    for a, b in _runs((source == SOURCE_RESTING) & ~obs_ok):
        _pushed_unseen(p_out, source, p_tcp_filled, t_in, p_in, grid, a, b)
    q_out = quat_continuity(q_out)
    gaps = (
        np.diff(np.concatenate([[grid[0]], t_in, [grid[-1]]]))
        if t_in.size
        else [grid[-1] - grid[0]]
    )
    return ObjectTrack(
        marker=marker,
        p=p_out,
        q=q_out,
        observed=obs_ok,
        source=source,
        n_observations=int(t_o.size),
        n_position_outliers=int((~pos_in).sum()),
        n_orientation_outliers=int((~rot_in & pos_in).sum()),
        longest_gap_s=float(np.max(gaps)),
        raw_t=t_o,
        raw_p=p_o,
        raw_q=q_o,
    )


def _motion_interval(
    t_in: FloatArray,
    p_in: FloatArray,
    t_a: float,
    t_b: float,
    thr: float,
    rest_pose,  # type: ignore[no-untyped-def]
) -> tuple[float | None, float | None]:
    """When the object left its rest before ``[t_a, t_b]`` and reached the one after it.

    Returns (None, None) when it never moved: the rests before and after agree
    and no observation in between strays from them.
    """
    before = rest_pose(t_a - 1.5, t_a)
    after = rest_pose(t_b, t_b + 1.5)
    inside = (t_in >= t_a) & (t_in <= t_b)
    ts, ps = t_in[inside], p_in[inside]
    if before is None and after is None:
        return (t_a, t_b) if ts.size else (None, None)
    if before is not None and after is not None:
        shift = float(np.linalg.norm(after[0] - before[0]))
        dev = np.linalg.norm(ps - before[0], axis=1) if ts.size else np.zeros(1)
        if shift < thr and np.percentile(dev, 90) < 2 * thr:
            return None, None
    onset, offset = t_a, t_b
    if before is not None:
        away = _sustained(np.linalg.norm(ps - before[0], axis=1) > _threshold(before, thr))
        first = int(np.argmax(away)) if away.any() else ts.size
        # The last observation still at rest, or the span start.
        onset = float(ts[first - 1]) if first > 0 else t_a
    if after is not None:
        away = _sustained(np.linalg.norm(ps - after[0], axis=1) > _threshold(after, thr))
        last = int(np.flatnonzero(away)[-1]) if away.any() else -1
        offset = float(ts[last + 1]) if last + 1 < ts.size else t_b
        if not away.any() and ts.size:
            offset = float(ts[0]) if before is not None else t_a
    if offset < onset:  # it moved while unseen, between two rest observations
        lo = ts[ts <= offset]
        onset = float(lo.max()) if lo.size else t_a
        hi = ts[ts >= onset]
        offset = float(hi.min()) if hi.size else t_b
    return onset, max(offset, onset)


def _threshold(rest: tuple[FloatArray, FloatArray, float], thr: float) -> float:
    """Distance from a rest pose that means "moved": the floor, or 4 robust sigmas of the rest."""
    return max(thr, 4.0 * rest[2])


def _sustained(away: NDArray[np.bool_], n: int = 3) -> NDArray[np.bool_]:
    """True where ``away`` starts or continues a run of at least ``n`` (or reaches the end)."""
    out = np.zeros_like(away)
    for a, b in _runs(away):
        if b - a >= n or b == away.size:
            out[a:b] = True
    return out


def _side_transforms(
    t_in: FloatArray,
    p_in: FloatArray,
    q_in: FloatArray,
    grid: FloatArray,
    T_tcp: FloatArray,
    lo: float,
    hi: float,
) -> FloatArray | None:
    """Median hand-to-object transform from the observations in [lo, hi]."""
    m = (t_in >= lo) & (t_in <= hi)
    if not m.any():
        return None
    T_obj = transform_from_pq(p_in[m], q_in[m])
    idx = np.clip(np.searchsorted(grid, t_in[m]), 0, grid.size - 1)
    T_rel = invert_transform(T_tcp[idx]) @ T_obj
    return transform_from_pq(
        np.median(T_rel[:, :3, 3], axis=0), average_quat(quat_from_matrix(T_rel[:, :3, :3]))
    )


def _carried(
    t_in: FloatArray, p_in: FloatArray, grid: FloatArray, T_tcp: FloatArray, lo: float, hi: float
) -> bool:
    """Whether the observations in [lo, hi] show the object moving with the hand: it
    travelled 1.5 cm or more and kept its place in the hand within 1 cm."""
    m = (t_in >= lo) & (t_in <= hi)
    if m.sum() < 2:
        return False
    idx = np.clip(np.searchsorted(grid, t_in[m]), 0, grid.size - 1)
    travel, spread = _travel_in_hand(p_in[m], T_tcp[idx, :3, 3])
    return travel >= 0.015 and spread < 0.01


def _travel_in_hand(p: FloatArray, p_tcp: FloatArray) -> tuple[float, float]:
    """The travel of positions ``p`` (n, 3), and how far their offset from the TCP at
    ``p_tcp`` strays from its median [m]."""
    rel = p - p_tcp
    stray = np.linalg.norm(rel - np.median(rel, axis=0), axis=1)
    return float(np.linalg.norm(p[-1] - p[0])), float(np.max(stray))


def _carried_track(p_cur: FloatArray, T_tcp: FloatArray, a: int, b: int) -> bool:
    """Whether the track so far over grid samples ``[a, b)`` moves with the hand: it
    travelled 1.5 cm or more and kept its place in the hand within 1 cm, or within 15 % of
    its travel up to 3 cm (a carry filled from a noisy hand at 4 Hz wanders 2.7 cm in 22)."""
    ok = np.all(np.isfinite(p_cur[a:b]), axis=1)
    if ok.sum() < 2:
        return False
    travel, spread = _travel_in_hand(p_cur[a:b][ok], T_tcp[a:b][ok, :3, 3])
    return travel >= 0.015 and spread < max(0.01, min(0.03, 0.15 * travel))


def _fill_gap(
    t_in: FloatArray,
    p_in: FloatArray,
    q_in: FloatArray,
    grid: FloatArray,
    T_tcp: FloatArray,
    g0: int,
    g1: int,
    p_cur: FloatArray,
    q_cur: FloatArray,
) -> tuple[FloatArray, NDArray[np.bool_]] | None:
    """Poses (n, 4, 4) for a gap in a moving object's track, and where they are hand-carried.

    Cases, from the hand-to-object transforms just before and just after the gap:
    held throughout (they agree) -> the object follows the hand; still before and
    after, the hand lifting it in between -> picked and set down unseen
    (:func:`_moved_unseen`); carried, then set down (only the one before is a grasp)
    -> it follows the hand until the hand brings it to where it is seen next, then
    rests; picked up inside the gap -> the mirror case; never seen again after it was
    seen moving with the hand -> carried until the hand took it lowest, resting there
    (the mirror at the recording's start); never seen again otherwise ->
    :func:`_edge_gap`. None when no case explains the gap.
    """
    t0, t1 = grid[g0], grid[g1 - 1]
    before = _side_transforms(t_in, p_in, q_in, grid, T_tcp, t0 - 0.5, t0)
    after = _side_transforms(t_in, p_in, q_in, grid, T_tcp, t1, t1 + 0.5)

    def grasp_like(T_rel: FloatArray | None) -> bool:
        return T_rel is not None and float(np.linalg.norm(T_rel[:3, 3])) < HAND_BESIDE_M

    T_gap = T_tcp[g0:g1]
    if grasp_like(before) and grasp_like(after):
        assert before is not None and after is not None
        shift = np.linalg.norm(before[:3, 3] - after[:3, 3])
        turn = np.degrees(
            quat_angle(quat_from_matrix(before[:3, :3]), quat_from_matrix(after[:3, :3]))
        )
        if shift < 0.03 and turn < 20.0:
            return _hand_fill(T_gap, before, after), np.ones(g1 - g0, dtype=bool)
    held_before = _carried(t_in, p_in, grid, T_tcp, t0 - 0.5, t0)
    held_after = _carried(t_in, p_in, grid, T_tcp, t1, t1 + 0.5)
    if not (held_before or held_after) and 0 < g0 and g1 < grid.size:
        # Still before the gap and after it: picked up and set down unseen (if the hand lifted
        # it in between; a push is :func:`_pushed_unseen`'s).
        moved = _moved_unseen(T_tcp, g0, g1, p_cur, q_cur, lifted=True)
        if moved is not None:
            return moved
    for T_rel, rest_index, forward in ((before, g1, True), (after, g0 - 1, False)):
        if not grasp_like(T_rel) or not 0 <= rest_index < grid.size:
            continue
        assert T_rel is not None
        rest_p = p_cur[rest_index]
        if not np.all(np.isfinite(rest_p)):
            continue
        carried_poses = T_gap @ T_rel
        d = np.linalg.norm(carried_poses[:, :3, 3] - rest_p, axis=1)
        k = int(np.argmin(d))
        if d[k] > 0.03:
            continue
        rest_T = transform_from_pq(rest_p, q_cur[rest_index])
        carried = np.arange(g1 - g0) <= k if forward else np.arange(g1 - g0) >= k
        poses = np.where(carried[:, None, None], carried_poses, rest_T[None])
        return poses, carried
    pushed = _pushed_in_gap(
        T_gap, g0, g1, p_cur, q_cur, T_tcp, grasp_like(before) and grasp_like(after)
    )
    if pushed is not None:
        return pushed
    # Never seen again after it was last seen held (or seen first held): the hand carried
    # it to where it set it down, the lowest it took it (or from where it picked it up).
    # Held over the last second if not the last half (a hand slowing down as it lowers a
    # cube onto another moves it less than 1.5 cm in 0.5 s).
    # Or its track so far (a gap filled from the hand just before) moving with the hand.
    second = int(round(1.0 / float(grid[1] - grid[0]))) if grid.size > 1 else 1
    held_before = (
        held_before
        or _carried(t_in, p_in, grid, T_tcp, t0 - 1.0, t0)
        or _carried_track(p_cur, T_tcp, max(0, g0 - second), g0)
    )
    held_after = (
        held_after
        or _carried(t_in, p_in, grid, T_tcp, t1, t1 + 1.0)
        or _carried_track(p_cur, T_tcp, g1, min(grid.size, g1 + second))
    )
    edges = ((before, g1 == grid.size, held_before, True), (after, g0 == 0, held_after, False))
    for T_rel, at_edge, held, forward in edges:
        if at_edge and held and grasp_like(T_rel):
            assert T_rel is not None
            carried_poses = T_gap @ T_rel
            k = int(np.argmin(carried_poses[:, 2, 3]))
            carried = np.arange(g1 - g0) <= k if forward else np.arange(g1 - g0) >= k
            poses = np.where(carried[:, None, None], carried_poses, carried_poses[k][None])
            return poses, carried
    return _edge_gap(t_in, p_in, q_in, grid, g0, g1)


def _pushed_in_gap(
    T_gap: FloatArray,
    g0: int,
    g1: int,
    p_cur: FloatArray,
    q_cur: FloatArray,
    T_tcp: FloatArray,
    hand_beside: bool,
) -> tuple[FloatArray, NDArray[np.bool_]] | None:
    """Pushed while unseen: the hand beside the object at both edges of the gap and below its
    top in one stretch (it may come down into the gap and go up out of it, not go over the
    object in between), the object elsewhere after it. Over that stretch it moved with the
    hand's horizontal motion, its offset from the hand blended from the one where the
    stretch starts to the one where it ends; height and orientation blended; before it
    (after it) the object rests where it was seen last (next). None when the gap does not
    look so."""
    if g0 == 0 or g1 >= p_cur.shape[0]:
        return None
    p0, p1 = p_cur[g0 - 1], p_cur[g1]
    if not (np.all(np.isfinite(p0)) and np.all(np.isfinite(p1))):
        return None
    if np.linalg.norm(p1[:2] - p0[:2]) <= MOVED_UNSEEN_M:
        return None
    low = _runs(T_gap[:, 2, 3] <= max(p0[2], p1[2]))
    if len(low) != 1:  # the hand went over it: not a push
        return None
    la, lb = low[0]
    near = (
        np.linalg.norm(T_gap[la, :3, 3] - p0) < HAND_BESIDE_M
        and np.linalg.norm(T_gap[lb - 1, :3, 3] - p1) < HAND_BESIDE_M
    )
    if not (hand_beside or near):  # the hand beside it where the low stretch starts and ends
        return None
    n = g1 - g0
    carried = np.zeros(n, dtype=bool)
    carried[la:lb] = True
    w = np.ones(n)  # from the pose before the gap (0) to the one after it (1)
    w[:la] = 0.0
    w[la:lb] = np.linspace(0.0, 1.0, lb - la + 2)[1:-1]
    off0 = p0[:2] - T_tcp[g0 + la - 1, :2, 3]
    off1 = p1[:2] - T_tcp[g0 + lb, :2, 3]
    p = (1 - w)[:, None] * p0 + w[:, None] * p1
    wc = w[carried][:, None]
    p[carried, :2] = T_gap[carried, :2, 3] + (1 - wc) * off0 + wc * off1
    slerp = Slerp([0.0, 1.0], Rotation.from_quat(np.stack([q_cur[g0 - 1], q_cur[g1]])))
    return transform_from_Rp(slerp(w).as_matrix(), p), carried


#: The TCP this near an object [m] may be holding or pushing it.
HAND_BESIDE_M = 0.12
#: Seen this far apart [m] before and after a gap, an object was moved while unseen.
MOVED_UNSEEN_M = 0.03
#: Observations within this [s] and this far [m] from the last (first) one before (after) an
#: edge gap give the pose the object keeps.
EDGE_WINDOW_S = 0.6
EDGE_STILL_M = 0.015


def _edge_gap(
    t_in: FloatArray,
    p_in: FloatArray,
    q_in: FloatArray,
    grid: FloatArray,
    g0: int,
    g1: int,
) -> tuple[FloatArray, NDArray[np.bool_]] | None:
    """A gap that runs to the end of the recording (or from its start): the object is never
    seen again (or before). It stays where it was last (first) seen: a cube under the one
    stacked on it, a cube the hand hides when the recording stops."""
    n = g1 - g0
    for at_edge, forward in ((g1 == grid.size, True), (g0 == 0, False)):
        if not at_edge:
            continue
        t_edge = grid[g0] if forward else grid[g1 - 1]
        m = (
            (t_in >= t_edge - EDGE_WINDOW_S) & (t_in <= t_edge)
            if forward
            else ((t_in >= t_edge) & (t_in <= t_edge + EDGE_WINDOW_S))
        )
        if not m.any():
            continue
        last = np.flatnonzero(m)[-1 if forward else 0]
        near = m & (np.linalg.norm(p_in - p_in[last], axis=1) < EDGE_STILL_M)
        rest = transform_from_pq(np.median(p_in[near], axis=0), average_quat(q_in[near]))
        return np.repeat(rest[None], n, axis=0), np.zeros(n, dtype=bool)
    return None


#: A hand that carries an object lifts the TCP at least this much [m] above its top.
PICKED_LIFT_M = 0.02
#: The hand takes (sets down) an unseen object when the TCP comes this close [m] to where it
#: rested (comes to rest), below the top face it was (will be) seen on.
GRASP_NEAR_M = 0.06


def _moved_unseen(
    T_tcp: FloatArray,
    g0: int,
    g1: int,
    p_cur: FloatArray,
    q_cur: FloatArray,
    *,
    lifted: bool = False,
) -> tuple[FloatArray, NDArray[np.bool_]] | None:
    """Poses (n, 4, 4) over a gap after which an object is seen elsewhere: rests where it
    was until the TCP is nearest to it (the grasp), follows the hand, and rests where it is
    seen again from where the TCP is nearest to that (the set-down). The hand-to-object
    transform blends from the grasp's to the set-down's. None when the hand never reaches it
    (or, with ``lifted``, never lifts it above where it rested between the two)."""
    T_a = transform_from_pq(p_cur[g0 - 1], q_cur[g0 - 1])
    T_b = transform_from_pq(p_cur[g1], q_cur[g1])
    if not (np.all(np.isfinite(T_a)) and np.all(np.isfinite(T_b))):
        return None
    p = T_tcp[g0:g1, :3, 3]
    n = g1 - g0

    def nearest(T: FloatArray, lo: int, hi: int) -> int | None:
        d = np.linalg.norm(p[lo:hi] - T[:3, 3], axis=1)
        ok = (d < GRASP_NEAR_M) & (p[lo:hi, 2] < T[2, 3])
        return None if not ok.any() else lo + int(np.argmin(np.where(ok, d, np.inf)))

    grasp = nearest(T_a, 0, n)
    if grasp is None:
        return None
    release = nearest(T_b, grasp + 1, n)
    if release is None:
        return None
    if lifted and float(np.max(p[grasp : release + 1, 2])) < T_a[2, 3] + PICKED_LIFT_M:
        return None  # the hand never lifted it: slid, not carried
    T_rel_a = invert_transform(T_tcp[g0 + grasp]) @ T_a
    T_rel_b = invert_transform(T_tcp[g0 + release]) @ T_b
    poses = np.empty((n, 4, 4))
    poses[:grasp] = T_a
    poses[grasp : release + 1] = _hand_fill(T_tcp[g0 + grasp : g0 + release + 1], T_rel_a, T_rel_b)
    poses[release + 1 :] = T_b
    carried = np.zeros(n, dtype=bool)
    carried[grasp : release + 1] = True
    return poses, carried


#: The TCP this near [m] a resting cube's vertical axis, below its top, is inside the cube ...
INSIDE_M = 0.025
#: ... moving across faster than this [m/s]: it pushes it (a grasp comes down and stays).
PUSHING_SPEED_M_S = 0.03
#: A push's contact: the TCP beside the cube, this far [m] or more from its axis.
BESIDE_M = 0.035


def _pushed_unseen(
    p_out: FloatArray,
    source: NDArray[np.int8],
    p_tcp: FloatArray,
    t_in: FloatArray,
    p_in: FloatArray,
    grid: FloatArray,
    a: int,
    b: int,
) -> None:
    """An unseen rest ``[a, b)`` through which the hand sweeps low: it was pushed.

    A cube does not let the hand through. Where the TCP, below the cube's top, moves
    across the place the cube rests at (inside its footprint, moving sideways: not a
    grasp, which comes down and stays), the cube was pushed from where the TCP was last
    beside it: it moves with the hand's horizontal motion while the hand advances low
    along the push (not while it retreats), and rests there (unless it is seen again
    elsewhere: then nothing is changed).
    Changes ``p_out`` and ``source`` in place.
    """
    rest = p_out[a]
    dt = float(grid[1] - grid[0])
    tcp = p_tcp[a:b]
    d = np.linalg.norm(tcp[:, :2] - rest[:2], axis=1)
    low = tcp[:, 2] < rest[2] - 0.01
    inside = np.flatnonzero((d < INSIDE_M) & low)
    if inside.size * dt < 0.1:
        return
    vel = np.gradient(tcp[:, :2], dt, axis=0)
    if np.median(np.linalg.norm(vel[inside], axis=1)) < PUSHING_SPEED_M_S:
        return
    beside = np.flatnonzero((d[: inside[0]] >= BESIDE_M) & low[: inside[0]])
    if beside.size == 0:
        return
    c = int(beside[-1])
    # The push lasts while the hand advances low along the push (its retreat does not push).
    along = vel[inside].mean(axis=0)
    along /= max(float(np.linalg.norm(along)), 1e-9)
    advancing = (vel @ along >= 0.01) & low
    e = inside[0]
    while e + 1 < b - a and advancing[e + 1]:
        e += 1
    shift = np.zeros((b - a, 2))
    shift[c : e + 1] = tcp[c : e + 1, :2] - tcp[c, :2]
    shift[e + 1 :] = shift[e]
    pushed = rest[:2] + shift
    later = t_in > grid[b - 1]
    if later.any() and np.linalg.norm(p_in[later][0, :2] - pushed[-1]) > 0.03:
        return  # seen again, not where this push would have left it
    p_out[a:b, :2] = pushed
    source[a + c : a + e + 1] = SOURCE_HAND


def _hand_fill(T_tcp: FloatArray, T_rel0: FloatArray, T_rel1: FloatArray) -> FloatArray:
    """Object poses T_ref_tcp @ T_tcp_obj, the relative pose interpolated across the gap."""
    n = T_tcp.shape[0]
    s = np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(1)
    p_rel = (1 - s)[:, None] * T_rel0[:3, 3] + s[:, None] * T_rel1[:3, 3]
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T_rel0[:3, :3], T_rel1[:3, :3]])))
    R_rel = slerp(s).as_matrix()
    return T_tcp @ transform_from_Rp(R_rel, p_rel)


def _blend_edges(
    p: FloatArray, q: FloatArray, source: NDArray[np.int8], a: int, b: int, width: int
) -> None:
    """Cross-fade from a neighbouring rest into a moving span so that the pose does not jump."""
    if width < 1:
        return
    n = p.shape[0]
    for edge, step in ((a, 1), (b - 1, -1)):
        outside = edge - step
        if not 0 <= outside < n or source[outside] != SOURCE_RESTING:
            continue
        idx = np.arange(edge, edge + step * width, step)
        idx = idx[(idx >= a) & (idx < b)]
        if idx.size == 0 or not np.all(np.isfinite(p[idx])):
            continue
        w = (np.arange(1, idx.size + 1) / (idx.size + 1))[:, None]
        p[idx] = (1 - w) * p[outside] + w * p[idx]
        q_rest = q[outside]
        qi = q[idx] * np.sign(np.sum(q[idx] * q_rest, axis=1, keepdims=True) + 1e-12)
        qb = (1 - w) * q_rest + w * qi
        q[idx] = qb / np.linalg.norm(qb, axis=1, keepdims=True)
