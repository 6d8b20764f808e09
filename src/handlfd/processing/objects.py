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

from handlfd.geometry import (
    invert_transform,
    pq_from_transform,
    quat_from_matrix,
    transform_from_pq,
    transform_from_Rp,
)
from handlfd.processing.align import nearest_observation, true_runs
from handlfd.processing.config import ProcessingConfig
from handlfd.processing.object_gaps import fill_gap, moved_unseen
from handlfd.processing.object_lifts import MOVED_UNSEEN_M
from handlfd.processing.rotations import average_quat, quat_continuity
from handlfd.processing.running import median, percentile, quantile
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
    *,
    aperture: FloatArray | None = None,
) -> ObjectTrack:
    """Track one object on ``grid`` given the smoothed TCP poses there (and the fingers'
    aperture, when known: whether they closed on an object the hand lifts unseen)."""
    t_o, p_o, q_o = object_observations(rec, marker, T_ref_cam)
    n_grid = grid.size
    dt = float(grid[1] - grid[0])
    pos_fit = whittaker(t_o, p_o, grid, config.object_cutoff_hz, robust_scale_floor=0.002)
    rot_fit = whittaker(t_o, q_o, grid, config.object_cutoff_hz, robust_scale_floor=0.015)
    pos_in = pos_fit.weights > 0
    rot_in = rot_fit.weights > 0
    # A flipped orientation does not make its marker's position wrong (a pose ambiguity moves
    # no centre): the position stays an observation, its orientation the fit's there. Dropped
    # too, an orientation outlier took with it its neighbours that the bisquare's run growth
    # rejects (harsh noise, two flips by a gap's edge: four good positions lost, and the
    # object read as moved before the hand reached it).
    inlier = pos_in
    p_s = pos_fit.z
    q_s = rot_fit.z / np.linalg.norm(rot_fit.z, axis=1, keepdims=True)
    q_kept = q_o.copy()
    q_kept[~rot_in] = q_s[nearest_observation(t_o[~rot_in], grid, np.inf)[0]]

    p_tcp_filled = _filled_over_gaps(grid, p_tcp)
    near = _near_hand(grid, t_o, p_o, inlier, p_tcp_filled, config)
    p_out = p_s.copy()
    q_out = q_s.copy()
    source = np.full(n_grid, SOURCE_SMOOTHED, dtype=np.int8)
    obs = _Inliers(t_o[inlier], p_o[inlier], q_kept[inlier])
    moving = _moved_near_hand(obs, grid, near, config.static_motion_m)
    jumps = _moved_while_unseen(obs, grid, moving, config.hand_fill_gap_s)
    moving |= jumps
    _hold_rests(obs, grid, moving, p_out, q_out, source)

    # -- moving spans: smoothed fit, lost markers filled from the hand ---------
    T_tcp = transform_from_Rp(_nearest_known_rotations(grid, R_tcp), p_tcp_filled)
    for a, b in true_runs(moving):
        _fill_moving_span(obs, grid, T_tcp, jumps, a, b, p_out, q_out, source, config, aperture)
        _blend_edges(p_out, q_out, source, a, b, int(round(0.2 / dt)))

    _, obs_ok = nearest_observation(grid, obs.t, config.align_gap_s)
    for a, b in true_runs((source == SOURCE_RESTING) & ~obs_ok):
        _pushed_unseen(p_out, source, p_tcp_filled, obs.t, obs.p, grid, a, b)
    q_out = quat_continuity(q_out)
    gaps = (
        np.diff(np.concatenate([[grid[0]], obs.t, [grid[-1]]]))
        if obs.t.size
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


@dataclass(frozen=True)
class _Inliers:
    """The inlier observations of one object: times [s] (n,), positions (n, 3) and
    quaternions (n, 4) in the reference frame."""

    t: FloatArray
    p: FloatArray
    q: FloatArray

    def rest_pose(self, a: float, b: float) -> tuple[FloatArray, FloatArray, float] | None:
        """Robust average pose of the observations in [a, b], and their robust spread [m]."""
        m = (self.t >= a) & (self.t <= b)
        if not m.any():
            return None
        p = median(self.p[m], axis=0)
        spread = (
            1.4826 * float(median(np.linalg.norm(self.p[m] - p, axis=1))) if m.sum() > 3 else 0.0
        )
        return p, average_quat(self.q[m]), spread

    def seen_beside(self, t0: float, t1: float) -> tuple[FloatArray | None, FloatArray | None]:
        """The poses (4, 4) :meth:`rest_pose` gives over the half second before ``t0`` and
        the one after ``t1`` (a gap's first and last samples); None where it is not seen."""
        ends = (self.rest_pose(t0 - 0.5, t0), self.rest_pose(t1, t1 + 0.5))
        before, after = (None if e is None else transform_from_pq(e[0], e[1]) for e in ends)
        return before, after


def _filled_over_gaps(grid: FloatArray, p_tcp: FloatArray) -> FloatArray:
    """The TCP positions (T, 3), linearly interpolated over the hand's unfilled gaps."""
    tcp_ok = np.all(np.isfinite(p_tcp), axis=1)
    p_tcp_filled = p_tcp.copy()
    if not tcp_ok.all() and tcp_ok.any():
        for c in range(3):
            p_tcp_filled[:, c] = np.interp(grid, grid[tcp_ok], p_tcp[tcp_ok, c])
    return p_tcp_filled


def _near_hand(
    grid: FloatArray,
    t_o: FloatArray,
    p_o: FloatArray,
    inlier: BoolArray,
    p_tcp_filled: FloatArray,
    config: ProcessingConfig,
) -> BoolArray:
    """Where on ``grid`` the hand is near the object (touching, pushing, holding): at the
    inlier observations within ``hand_near_m`` of the TCP, widened by a quarter second."""
    dt = float(grid[1] - grid[0])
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
        near = np.zeros(grid.size, dtype=bool)
    return _dilate(near, int(round(0.25 / dt)))


def _moved_near_hand(obs: _Inliers, grid: FloatArray, near: BoolArray, thr: float) -> BoolArray:
    """Within each span near the hand: when did the object really move?"""
    moving = np.zeros(grid.size, dtype=bool)
    for a, b in true_runs(near):
        onset, offset = _motion_interval(obs.t, obs.p, grid[a], grid[b - 1], thr, obs.rest_pose)
        if onset is None or offset is None:
            continue
        moving |= (grid >= onset - 0.1) & (grid <= offset + 0.1)
    return moving


def _moved_while_unseen(
    obs: _Inliers, grid: FloatArray, moving: BoolArray, hand_fill_gap_s: float
) -> BoolArray:
    """Unseen between two different rests: it was moved while unseen."""
    t_in, p_in = obs.t, obs.p
    jumps = np.zeros(grid.size, dtype=bool)
    for j in np.flatnonzero(np.diff(t_in) > hand_fill_gap_s):
        t_a, t_b = t_in[j], t_in[j + 1]
        pa = median(p_in[(t_in >= t_a - 0.5) & (t_in <= t_a)], axis=0)
        pb = median(p_in[(t_in >= t_b) & (t_in <= t_b + 0.5)], axis=0)
        span = (grid > t_a) & (grid < t_b)
        # Only where nothing else says it moved (a motion near the hand is filled below).
        if np.linalg.norm(pa - pb) > MOVED_UNSEEN_M and not moving[span].any():
            jumps |= span
    return jumps


def _hold_rests(
    obs: _Inliers,
    grid: FloatArray,
    moving: BoolArray,
    p_out: FloatArray,
    q_out: FloatArray,
    source: NDArray[np.int8],
) -> None:
    """Rests: the robust average of the observations of each rest (in place)."""
    t_in = obs.t
    for a, b in true_runs(~moving):
        pose = obs.rest_pose(grid[a], grid[b - 1])
        if pose is None:  # unseen while resting: the pose it had when last (or next) seen
            earlier = t_in[t_in <= grid[a]]
            later = t_in[t_in >= grid[b - 1]]
            if earlier.size:
                pose = obs.rest_pose(earlier.max() - 1.0, earlier.max())
            elif later.size:
                pose = obs.rest_pose(later.min(), later.min() + 1.0)
        if pose is None:
            continue
        p_out[a:b] = pose[0]
        q_out[a:b] = pose[1]
        source[a:b] = SOURCE_RESTING


def _nearest_known_rotations(grid: FloatArray, R_tcp: FloatArray) -> FloatArray:
    """The TCP rotations (T, 3, 3), each unknown one replaced by the nearest known one."""
    # Not the identity: a hand-to-object transform taken there would turn the carried
    # object upside down.
    n_grid = grid.size
    R_ok = np.flatnonzero(np.all(np.isfinite(R_tcp.reshape(n_grid, 9)), axis=1))
    if R_ok.size:
        nearest_R, _ = nearest_observation(grid, grid[R_ok], np.inf)
        return R_tcp[R_ok[nearest_R]]
    return np.broadcast_to(np.eye(3), R_tcp.shape)


def _fill_moving_span(
    obs: _Inliers,
    grid: FloatArray,
    T_tcp: FloatArray,
    jumps: BoolArray,
    a: int,
    b: int,
    p_out: FloatArray,
    q_out: FloatArray,
    source: NDArray[np.int8],
    config: ProcessingConfig,
    aperture: FloatArray | None = None,
) -> None:
    """The gaps of the moving span ``[a, b)`` filled from the hand (in place); one no fact
    explains keeps the smoothed fit, or goes missing when longer than ``max_gap_s``."""
    t_in = obs.t
    n_grid = grid.size
    dt = float(grid[1] - grid[0])
    span_t = grid[a:b]
    near_obs_t = t_in[(t_in >= span_t[0] - 0.5) & (t_in <= span_t[-1] + 0.5)]
    if near_obs_t.size:
        jj, _ = nearest_observation(span_t, near_obs_t, np.inf)
        far = np.abs(near_obs_t[jj] - span_t) > config.hand_fill_gap_s
    else:
        far = np.ones(span_t.size, dtype=bool)
    level = _seen_level(obs.p)
    for ga, gb in true_runs(far):
        g0, g1 = a + ga, a + gb  # grid indices of the gap
        fill = None
        seen = obs.seen_beside(grid[g0], grid[g1 - 1])
        if jumps[g0:g1].all() and 0 < g0 and g1 < n_grid:
            fill = moved_unseen(T_tcp, g0, g1, p_out, q_out, seen=seen)
        if fill is None:
            fill = fill_gap(t_in, obs.p, obs.q, grid, T_tcp, g0, g1, p_out, q_out, seen, aperture)
        if fill is not None:
            poses, carried = fill
            if level is not None:  # never below the lowest it is seen (on the table)
                low = poses[:, 2, 3] < level - FLOOR_TOL_M
                poses[low, 2, 3] = level
            g0, g1, poses, carried = _to_the_observations(
                t_in, grid, T_tcp, (a, b), (g0, g1), poses, carried
            )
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


def _to_the_observations(
    t_in: FloatArray,
    grid: FloatArray,
    T_tcp: FloatArray,
    span: tuple[int, int],
    gap: tuple[int, int],
    poses: FloatArray,
    carried: NDArray[np.bool_],
) -> tuple[int, int, FloatArray, NDArray[np.bool_]]:
    """A gap's fill ``poses`` (n, 4, 4) over ``gap`` (grid indices ``[g0, g1)``) widened to
    just after the last observation before the gap (up to the first after it): next to a
    long gap the smoothed fit already bends towards where the object is seen next (harsh
    noise: 3.7 cm off 0.23 s after the last observation; a held cube lifted 1.5 cm and back
    while the fingers closed on it, read as a push). An end where the object rests keeps its
    pose there; one where the hand carries it keeps its pose in the hand (``T_tcp``
    (T, 4, 4)), within the moving ``span`` (``[a, b)``: before it, the hand may be far from
    the object). Returns the widened range, its poses and where they are hand-carried."""
    (a, b), (g0, g1) = span, gap
    before, after = t_in[t_in < grid[g0]], t_in[t_in > grid[g1 - 1]]
    lo = int(np.searchsorted(grid, before.max(), "right")) if before.size else g0
    hi = int(np.searchsorted(grid, after.min())) if after.size else g1
    lo, hi = min(lo, g0), max(hi, g1)
    if carried[0]:
        lo = max(lo, min(a, g0))
    if carried[-1]:
        hi = min(hi, max(b, g1))
    head = _kept(poses[0], T_tcp[g0], T_tcp[lo:g0], bool(carried[0]))
    tail = _kept(poses[-1], T_tcp[g1 - 1], T_tcp[g1:hi], bool(carried[-1]))
    poses = np.concatenate([head, poses, tail])
    carried = np.concatenate([np.full(g0 - lo, carried[0]), carried, np.full(hi - g1, carried[-1])])
    return lo, hi, poses, carried


def _kept(pose: FloatArray, T_at: FloatArray, T_tcp: FloatArray, in_hand: bool) -> FloatArray:
    """``pose`` (4, 4) kept over the TCP poses ``T_tcp`` (n, 4, 4): where it is, or, held,
    where the hand takes it (its pose relative to the TCP pose ``T_at`` kept)."""
    if not in_hand:
        return np.repeat(pose[None], len(T_tcp), axis=0)
    return T_tcp @ (invert_transform(T_at) @ pose)


#: The lowest an object is seen [m, the quantile FLOOR_QUANTILE of its observed heights]
#: is its level on the table; a fill more than FLOOR_TOL_M below it is on it.
FLOOR_QUANTILE = 0.05
FLOOR_TOL_M = 0.01


def _seen_level(p_seen: FloatArray) -> float | None:
    """The object's level on the table [m]: the lowest it is seen (the FLOOR_QUANTILE
    quantile of its observed heights); None when it is never seen. A gap filled from the
    hand goes no lower: following the hand, a fill took a cube into the table where the
    hand-to-object transform was measured as the hand came down (harsh noise, 8 Hz, seed
    689301 of benchmarks/bench_unseen.py: a pushed cube filled 6 cm low, then up with the
    rising hand, read as a pick up); there it slid along the table under the hand."""
    z = p_seen[np.isfinite(p_seen[:, 2]), 2]
    return float(quantile(z, FLOOR_QUANTILE)) if z.size else None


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
        if shift < thr and percentile(dev, 90) < 2 * thr:
            return None, None
    onset, offset = t_a, t_b
    # Away from one rest: for three observations in a row (noise strays for fewer), or once
    # where it is at the other rest (a single observation before a long gap says as much).
    at_before = np.zeros(ts.size, dtype=bool)
    at_after = np.zeros(ts.size, dtype=bool)
    if before is not None:
        at_before = np.linalg.norm(ps - before[0], axis=1) <= _threshold(before, thr)
    if after is not None:
        at_after = np.linalg.norm(ps - after[0], axis=1) <= _threshold(after, thr)
    if before is not None:
        away = _sustained(~at_before) | (~at_before & at_after)
        first = int(np.argmax(away)) if away.any() else ts.size
        # The last observation still at rest, or the span start.
        onset = float(ts[first - 1]) if first > 0 else t_a
    if after is not None:
        away = _sustained(~at_after) | (~at_after & at_before)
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
    for a, b in true_runs(away):
        if b - a >= n or b == away.size:
            out[a:b] = True
    return out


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
    if median(np.linalg.norm(vel[inside], axis=1)) < PUSHING_SPEED_M_S:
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
