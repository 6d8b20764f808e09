"""Gaps in a moving object's track, filled from what the hand did around them.

A moving object's marker is lost mostly while the hand holds or pushes it (thesis 4.4).
The hand-to-object transforms (o_T_h, eq. 3.6) seen just before and just after a gap say
which: held throughout, picked up or set down unseen, pushed, or never seen again.
:func:`fill_gap` tries the cases in turn; :func:`moved_unseen` is also used on its own for
an object seen elsewhere after a gap between two rests.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import (
    invert_transform,
    quat_from_matrix,
    slerp_matrices,
    slerp_quat_matrices,
    transform_from_pq,
    transform_from_Rp,
)
from handlfd.processing.align import true_runs
from handlfd.processing.object_lifts import (
    GRIP_CLOSED_S,
    HELD_WITHIN_M,
    MOVED_UNSEEN_M,
    PICKED_LIFT_M,
    Poses,
    carried_across,
    picked_as_lost,
    released,
)
from handlfd.processing.rotations import average_quat, quat_angle
from handlfd.processing.running import median

FloatArray = NDArray[np.float64]

#: The TCP this near an object [m] may be holding or pushing it.
HAND_BESIDE_M = 0.12
#: Observations within this [s] and this far [m] from the last (first) one before (after) an
#: edge gap give the pose the object keeps.
EDGE_WINDOW_S = 0.6
EDGE_STILL_M = 0.015
#: The hand takes (sets down) an unseen object when the TCP comes this close [m] to where it
#: rested (comes to rest), below the top face it was (will be) seen on.
GRASP_NEAR_M = 0.06
#: There the TCP holds it within this much [m] of the lowest it comes (the grasp's depth).
HELD_LOW_M = 0.005


def fill_gap(
    t_in: FloatArray,
    p_in: FloatArray,
    q_in: FloatArray,
    grid: FloatArray,
    T_tcp: FloatArray,
    g0: int,
    g1: int,
    p_cur: FloatArray,
    q_cur: FloatArray,
    seen: tuple[FloatArray | None, FloatArray | None] = (None, None),
    aperture: FloatArray | None = None,
) -> Poses | None:
    """Poses (n, 4, 4) for a gap in a moving object's track, and where they are hand-carried.

    Cases, from the hand-to-object transforms just before and just after the gap:
    held throughout (they agree, or it is seen off the table on both sides, far apart:
    :func:`.object_lifts.carried_across`) -> the object follows the hand; still before
    and after, the hand lifting it in between -> picked and set down unseen
    (:func:`moved_unseen`); carried, then set down (only the one before is a grasp)
    -> it follows the hand until the hand brings it to where it is seen next, then
    rests; picked up inside the gap -> the mirror case; never seen again after it was
    seen moving with the hand -> carried until the hand took it lowest, resting there
    (the mirror at the recording's start); never seen again after the fingers closed on it
    and the hand lifted it -> carried until they open
    (:func:`.object_lifts.picked_as_lost`, needs the ``aperture`` (T,) on the grid); never
    seen again otherwise -> :func:`_edge_gap`. None when no case explains the gap.
    ``seen``: the object's poses as seen in the half second before the gap and the one
    after it (None where not seen).
    """
    t0, t1 = grid[g0], grid[g1 - 1]
    before = _side_transforms(t_in, p_in, q_in, grid, T_tcp, t0 - 0.5, t0)
    after = _side_transforms(t_in, p_in, q_in, grid, T_tcp, t1, t1 + 0.5)
    T_gap = T_tcp[g0:g1]
    levels = _levels(seen, p_cur, g0, g1)
    if _grasp_like(before) and _grasp_like(after):
        assert before is not None and after is not None
        shift = np.linalg.norm(before[:3, 3] - after[:3, 3])
        turn = np.degrees(
            quat_angle(quat_from_matrix(before[:3, :3]), quat_from_matrix(after[:3, :3]))
        )
        if (shift < 0.03 and turn < 20.0) or carried_across(t_in, p_in, t0, t1):
            poses = _hand_fill(T_gap, before, after)
            _slide_if_beside(poses, T_gap[0], before, levels)
            return poses, np.ones(g1 - g0, dtype=bool)
    held_before = _carried(t_in, p_in, grid, T_tcp, t0 - 0.5, t0)
    held_after = _carried(t_in, p_in, grid, T_tcp, t1, t1 + 0.5)
    if not (held_before or held_after) and 0 < g0 and g1 < grid.size:
        # Still before the gap and after it: picked up and set down unseen (if the hand lifted
        # it in between; a push is :func:`_pushed_in_gap`'s).
        moved = moved_unseen(T_tcp, g0, g1, p_cur, q_cur, lifted=True, seen=seen)
        if moved is not None:
            return moved
    to_rest = _carried_to_rest(T_gap, before, after, g0, g1, p_cur, q_cur, levels, seen)
    if to_rest is not None:
        return to_rest
    pushed = _pushed_in_gap(
        T_gap, g0, g1, p_cur, q_cur, T_tcp, _grasp_like(before) and _grasp_like(after), seen
    )
    if pushed is not None:
        return pushed
    to_edge = _carried_to_edge(
        t_in,
        p_in,
        grid,
        T_tcp,
        g0,
        g1,
        p_cur,
        (before, held_before),
        (after, held_after),
        aperture,
    )
    if to_edge is not None:
        return to_edge
    resting = _pose_before(p_cur, q_cur, g0)
    picked = picked_as_lost(t_in, grid, T_tcp, g0, g1, before, aperture, resting)
    if picked is not None:
        return picked
    return _edge_gap(t_in, p_in, q_in, grid, g0, g1)


def _pose_before(p_cur: FloatArray, q_cur: FloatArray, g0: int) -> FloatArray | None:
    """The object's pose (4, 4) in the track so far just before grid index ``g0``; None
    where that is not known."""
    if g0 == 0 or not (np.isfinite(p_cur[g0 - 1]).all() and np.isfinite(q_cur[g0 - 1]).all()):
        return None
    return transform_from_pq(p_cur[g0 - 1], q_cur[g0 - 1])


def _grasp_like(T_rel: FloatArray | None) -> bool:
    """Whether a hand-to-object transform is one of a hand at the object (not away from it)."""
    return T_rel is not None and float(np.linalg.norm(T_rel[:3, 3])) < HAND_BESIDE_M


def _carried_to_rest(
    T_gap: FloatArray,
    before: FloatArray | None,
    after: FloatArray | None,
    g0: int,
    g1: int,
    p_cur: FloatArray,
    q_cur: FloatArray,
    levels: tuple[float, float],
    seen: tuple[FloatArray | None, FloatArray | None] = (None, None),
) -> Poses | None:
    """Carried, then set down where it is seen next (a grasp before the gap), or the mirror:
    picked up inside the gap from where it was seen last. None when the hand does not bring
    it within 3 cm of that rest. A hand beside it slid it (:func:`_slide_if_beside`). The
    rest as ``seen`` there (the half second beside the gap), else the track beside the gap:
    next to a long gap the smoothed fit bends towards where the object is seen next (harsh
    30 Hz seed 2991001: 2.4 cm off the cube seen resting before the hand picked it up, the
    pick out of reach of the 3 cm, the gap left missing and the pick up refused)."""
    n_grid = p_cur.shape[0]
    for T_rel, rest_index, forward in ((before, g1, True), (after, g0 - 1, False)):
        if not _grasp_like(T_rel) or not 0 <= rest_index < n_grid:
            continue
        assert T_rel is not None
        rest_seen = seen[1] if forward else seen[0]
        rest_T = (
            rest_seen
            if rest_seen is not None
            else transform_from_pq(p_cur[rest_index], q_cur[rest_index])
        )
        rest_p = rest_T[:3, 3]
        if not np.all(np.isfinite(rest_T)):
            continue
        carried_poses = T_gap @ T_rel
        d = np.linalg.norm(carried_poses[:, :3, 3] - rest_p, axis=1)
        k = int(np.argmin(d))
        if d[k] > 0.03:  # (tested before the slide: pushes it misses go to _pushed_in_gap)
            continue
        carried = np.arange(g1 - g0) <= k if forward else np.arange(g1 - g0) >= k
        _slide_if_beside(carried_poses, T_gap[0 if forward else -1], T_rel, levels)
        poses = np.where(carried[:, None, None], carried_poses, rest_T[None])
        return poses, carried
    return None


def _rests_beside(
    seen: tuple[FloatArray | None, FloatArray | None],
    p_cur: FloatArray,
    q_cur: FloatArray,
    g0: int,
    g1: int,
) -> tuple[FloatArray, FloatArray]:
    """Where an object rested before the gap ``[g0, g1)`` and after it (4 x 4 poses): as
    ``seen`` (the half second beside the gap), else the track beside the gap (a smoothed fit
    that, next to a long gap, already bends towards where the object is seen next)."""
    T_a = seen[0] if seen[0] is not None else transform_from_pq(p_cur[g0 - 1], q_cur[g0 - 1])
    T_b = seen[1] if seen[1] is not None else transform_from_pq(p_cur[g1], q_cur[g1])
    return T_a, T_b


def _levels(
    seen: tuple[FloatArray | None, FloatArray | None], p_cur: FloatArray, g0: int, g1: int
) -> tuple[float, float]:
    """The object's heights [m] beside the gap ``[g0, g1)``: as ``seen``, else
    the track's beside it, else the other side's; NaN where none is known."""
    z = [np.nan, np.nan]
    for side, (T, i) in enumerate(zip(seen, (g0 - 1, g1), strict=True)):
        if T is not None:
            z[side] = float(T[2, 3])
        elif 0 <= i < p_cur.shape[0]:
            z[side] = float(p_cur[i, 2])
    return (z[0] if np.isfinite(z[0]) else z[1]), (z[1] if np.isfinite(z[1]) else z[0])


def _slide_if_beside(
    poses: FloatArray, T_tcp: FloatArray, T_rel: FloatArray, levels: tuple[float, float]
) -> None:
    """Poses (n, 4, 4) moved with the hand over a gap kept on the object's level (in place)
    where the hand is beside it, not round it: farther than :data:`HELD_WITHIN_M`
    horizontally from its centre (hand-to-object ``T_rel`` at the TCP pose ``T_tcp``). Such
    a hand pushes it, and it slides on the levels it has beside the gap (``levels``, blended
    from one to the other); the hand's height does not move it (harsh noise, 8 Hz: a hand's
    estimate 2.6 cm too high for 0.4 s lifted a pushed cube with it, and the push read as
    two locates)."""
    if float(np.linalg.norm((T_tcp[:3, :3] @ T_rel[:3, 3])[:2])) <= HELD_WITHIN_M:
        return
    if np.all(np.isfinite(levels)):
        poses[:, 2, 3] = np.linspace(levels[0], levels[1], poses.shape[0])


def _carried_to_edge(
    t_in: FloatArray,
    p_in: FloatArray,
    grid: FloatArray,
    T_tcp: FloatArray,
    g0: int,
    g1: int,
    p_cur: FloatArray,
    side_before: tuple[FloatArray | None, bool],
    side_after: tuple[FloatArray | None, bool],
    aperture: FloatArray | None = None,
) -> Poses | None:
    """A gap to the recording's end after the object was seen held (or from its start, seen
    held first): carried to where the hand took it lowest, resting there (or from there).
    Lowest before the hand rises from where it opened the fingers (:func:`_let_go_in`, when
    the ``aperture`` is known): a hand that set a cube down and went on to push another
    went lower with the fingers closed on nothing (realistic 15 Hz, long dropouts, seed 3296301 of
    benchmarks/bench_unseen.py: the cube was carried on to the push, 14 cm from where it
    was put down, and the robot put it down onto another cube).

    ``side_before`` / ``side_after``: the hand-to-object transform on that side of the gap,
    and whether the half second there shows it carried."""
    (before, held_before), (after, held_after) = side_before, side_after
    t0, t1 = grid[g0], grid[g1 - 1]
    T_gap = T_tcp[g0:g1]
    # Never seen again after it was last seen held (or seen first held): the hand carried
    # it to where it set it down, the lowest it took it (or from where it picked it up).
    # Held over the last second if not the last half (a hand slowing down as it lowers a
    # cube onto another moves it less than 1.5 cm in 0.5 s).
    # Or its track so far (a gap filled from the hand just before) moving with the hand.
    # Not where the last half second shows the hand leaving it (a cube let go on a stack,
    # the hand rising before the marker is lost: large hand, seed 793000 of
    # benchmarks/bench_unseen.py; carried, it ended 7 cm above its stack).
    second = int(round(1.0 / float(grid[1] - grid[0]))) if grid.size > 1 else 1
    held_before = not _left(t_in, p_in, grid, T_tcp, t0 - 0.5, t0, g0) and (
        held_before
        or _carried(t_in, p_in, grid, T_tcp, t0 - 1.0, t0)
        or _carried_track(p_cur, T_tcp, max(0, g0 - second), g0)
    )
    held_after = not _left(t_in, p_in, grid, T_tcp, t1, t1 + 0.5, g1 - 1) and (
        held_after
        or _carried(t_in, p_in, grid, T_tcp, t1, t1 + 1.0)
        or _carried_track(p_cur, T_tcp, g1, min(grid.size, g1 + second))
    )
    edges = ((before, g1 == grid.size, held_before, True), (after, g0 == 0, held_after, False))
    for T_rel, at_edge, held, forward in edges:
        if at_edge and held and _grasp_like(T_rel):
            assert T_rel is not None
            carried_poses = T_gap @ T_rel
            end = _let_go_in(T_gap, aperture, grid, g0, g1) if forward else None
            k = int(np.argmin(carried_poses[:end, 2, 3]))
            carried = np.arange(g1 - g0) <= k if forward else np.arange(g1 - g0) >= k
            poses = np.where(carried[:, None, None], carried_poses, carried_poses[k][None])
            return poses, carried
    return None


def _let_go_in(
    T_gap: FloatArray, aperture: FloatArray | None, grid: FloatArray, g0: int, g1: int
) -> int | None:
    """How many samples of the gap [g0, g1) pass before the hand, having opened the fingers
    that held the object (:func:`.object_lifts.released`: held as narrow as at the
    narrowest of the :data:`GRIP_CLOSED_S` before the gap, open as wide as before that),
    rises :data:`PICKED_LIFT_M` from where it opened them (the fingers of a smoothed
    aperture open while the hand still lowers the cube: harsh 4 Hz seed 388001). None:
    not known, or they never open."""
    if aperture is None or g0 == 0:
        return None
    dt = float(grid[1] - grid[0])
    before = aperture[max(0, g0 - int(round(GRIP_CLOSED_S / dt))) : g0]
    if not np.isfinite(before).any():
        return None
    narrowest = int(np.nanargmin(before))
    closed, wide = float(before[narrowest]), float(np.nanmax(before[: narrowest + 1]))
    opened = released(aperture[g0:g1], closed, wide)
    if opened is None:
        return None
    z = T_gap[:, 2, 3]
    rises = np.flatnonzero(z[opened:] > z[opened] + PICKED_LIFT_M)
    return opened + int(rises[0]) if rises.size else None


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
        median(T_rel[:, :3, 3], axis=0), average_quat(quat_from_matrix(T_rel[:, :3, :3]))
    )


def _carried(
    t_in: FloatArray, p_in: FloatArray, grid: FloatArray, T_tcp: FloatArray, lo: float, hi: float
) -> bool:
    """Whether the observations in [lo, hi] show the object moving with the hand: it
    travelled 1.5 cm or more and kept its place in the hand within 1 cm, the hand beside it
    (within :data:`HAND_BESIDE_M`: a resting cube's noise, harsh, "travels" 2 cm while a
    hand 20 cm away keeps its offset)."""
    m = (t_in >= lo) & (t_in <= hi)
    if m.sum() < 2:
        return False
    idx = np.clip(np.searchsorted(grid, t_in[m]), 0, grid.size - 1)
    p_tcp = T_tcp[idx, :3, 3]
    if float(median(np.linalg.norm(p_in[m] - p_tcp, axis=1))) >= HAND_BESIDE_M:
        return False
    travel, spread = _travel_in_hand(p_in[m], p_tcp)
    return travel >= 0.015 and spread < 0.01


#: The hand leaves an object that stays within this [m] while the TCP rises this much
#: farther above it [m] (:func:`_left`).
LEFT_STILL_M = 0.01
LEFT_MOVED_M = 0.02


def _left(
    t_in: FloatArray,
    p_in: FloatArray,
    grid: FloatArray,
    T_tcp: FloatArray,
    lo: float,
    hi: float,
    edge: int,
) -> bool:
    """Whether the observations in [lo, hi] beside a gap show the hand leaving the object
    (or coming to it) by the gap's edge (grid sample ``edge``): the object stays within
    LEFT_STILL_M while the TCP rises LEFT_MOVED_M or more above where it was from the object
    at the observation farthest from the edge. (A hand that lowers a cube it carries, seen
    still as it slows, does not rise from it.)"""
    m = (t_in >= lo) & (t_in <= hi)
    if m.sum() < 2:
        return False
    p = p_in[m]
    centre = median(p, axis=0)
    if float(np.max(np.linalg.norm(p - centre, axis=1))) >= LEFT_STILL_M:
        return False
    far = 0 if t_in[m][0] < grid[edge] else -1  # the observation farthest from the edge
    i = int(np.clip(np.searchsorted(grid, t_in[m][far]), 0, grid.size - 1))
    offset = T_tcp[i, :3, 3] - p[far]
    return float((T_tcp[edge, :3, 3] - centre - offset)[2]) >= LEFT_MOVED_M


def _travel_in_hand(p: FloatArray, p_tcp: FloatArray) -> tuple[float, float]:
    """The travel of positions ``p`` (n, 3), and how far their offset from the TCP at
    ``p_tcp`` strays from its median [m]."""
    rel = p - p_tcp
    stray = np.linalg.norm(rel - median(rel, axis=0), axis=1)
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


def _pushed_in_gap(
    T_gap: FloatArray,
    g0: int,
    g1: int,
    p_cur: FloatArray,
    q_cur: FloatArray,
    T_tcp: FloatArray,
    hand_beside: bool,
    seen: tuple[FloatArray | None, FloatArray | None] = (None, None),
) -> Poses | None:
    """Pushed while unseen: the hand below the object's top in one stretch of the gap (it
    may come down into the gap and go up out of it, not go over the object in between),
    beside the object somewhere in it before it pushed it farthest and beside it where the
    stretch ends, the object elsewhere after it. Over that stretch it moved along the line
    to where it is seen next as far as the hand, at its offset where it pushed it
    farthest, has pushed it so far (not before the hand reaches it; never back with the
    hand as it lets go and draws back; scaled to end where it is seen next); height and
    orientation blended; before it (after it) the object rests where it was seen last
    (next): :func:`_rests_beside`. None when the gap does not look so. (Bench seed 288201,
    harsh 4 Hz: a cube lost for the whole push followed the hand back 4 cm as it drew
    away, rested where the smoothed track bent into the gap, and its push was planned 2 cm
    short. Bench seed 3488301, harsh 4 Hz: the hand came down 12 cm from the cube and
    glided to it; the gap was left missing and the push read locate.)"""
    if g0 == 0 or g1 >= p_cur.shape[0]:
        return None
    p0, p1 = (T[:3, 3] for T in _rests_beside(seen, p_cur, q_cur, g0, g1))
    if not (np.all(np.isfinite(p0)) and np.all(np.isfinite(p1))):
        return None
    if np.linalg.norm(p1[:2] - p0[:2]) <= MOVED_UNSEEN_M:
        return None
    low = true_runs(T_gap[:, 2, 3] <= max(p0[2], p1[2]))
    if len(low) != 1:  # the hand went over it: not a push
        return None
    la, lb = low[0]
    along = (p1[:2] - p0[:2]) / np.linalg.norm(p1[:2] - p0[:2])
    reach = la + int(np.argmax(T_gap[la:lb, :2, 3] @ along))  # where it pushed farthest
    near = (
        float(np.linalg.norm(T_gap[la : reach + 1, :3, 3] - p0, axis=1).min()) < HAND_BESIDE_M
        and np.linalg.norm(T_gap[lb - 1, :3, 3] - p1) < HAND_BESIDE_M
    )
    if not (hand_beside or near):  # the hand came to it low and left it low
        return None
    n = g1 - g0
    carried = np.zeros(n, dtype=bool)
    carried[la:lb] = True
    w = np.ones(n)  # from the pose before the gap (0) to the one after it (1)
    w[:la] = 0.0
    w[la:lb] = np.linspace(0.0, 1.0, lb - la + 2)[1:-1]
    off = p1[:2] - T_gap[reach, :2, 3]  # the hand's offset from the cube as it pushes it
    pushed = np.maximum.accumulate(np.maximum((T_gap[la:lb, :2, 3] + off - p0[:2]) @ along, 0.0))
    if pushed[-1] > 0:  # else the hand's estimate never pushes it: blended on the line
        w[la:lb] = pushed / pushed[-1]
    p = (1 - w)[:, None] * p0 + w[:, None] * p1
    return transform_from_Rp(slerp_quat_matrices(q_cur[g0 - 1], q_cur[g1], w), p), carried


def _edge_gap(
    t_in: FloatArray,
    p_in: FloatArray,
    q_in: FloatArray,
    grid: FloatArray,
    g0: int,
    g1: int,
) -> Poses | None:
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
        rest = transform_from_pq(median(p_in[near], axis=0), average_quat(q_in[near]))
        return np.repeat(rest[None], n, axis=0), np.zeros(n, dtype=bool)
    return None


def moved_unseen(
    T_tcp: FloatArray,
    g0: int,
    g1: int,
    p_cur: FloatArray,
    q_cur: FloatArray,
    *,
    lifted: bool = False,
    seen: tuple[FloatArray | None, FloatArray | None] = (None, None),
) -> Poses | None:
    """Poses (n, 4, 4) over a gap after which an object is seen elsewhere: rests where it
    was until the TCP, come down to it, lifts from the lowest it comes (the grasp), follows
    the hand, and rests where it is seen again from where the TCP, come down to that, is
    lowest (the set-down). The hand-to-object transform blends from the grasp's to the
    set-down's. None when the hand never reaches it
    (or, with ``lifted``, never lifts it above where it rested between the two).

    Where it rested: :func:`_rests_beside` (the track beside a long gap bends: harsh noise,
    2.4 cm low 0.17 s after the last observation, below the grasping hand)."""
    T_a, T_b = _rests_beside(seen, p_cur, q_cur, g0, g1)
    if not (np.all(np.isfinite(T_a)) and np.all(np.isfinite(T_b))):
        return None
    p = T_tcp[g0:g1, :3, 3]
    n = g1 - g0

    def held_at(T: FloatArray, lo: int, hi: int, last: bool) -> int | None:
        # The TCP passes closest to the marker (the top face) as it comes down through it;
        # it holds the object lowest, where its fingers close round it (or open): the last
        # (the first) sample there before it lifts it (after it set it down).
        d = np.linalg.norm(p[lo:hi] - T[:3, 3], axis=1)
        ok = (d < GRASP_NEAR_M) & (p[lo:hi, 2] < T[2, 3])
        if not ok.any():
            return None
        first, run = true_runs(ok)[0]
        z = p[lo + first : lo + run, 2]
        low = np.flatnonzero(z <= z.min() + HELD_LOW_M)
        return lo + first + int(low[-1] if last else low[0])

    grasp = held_at(T_a, 0, n, last=True)
    if grasp is None:
        return None
    release = held_at(T_b, grasp + 1, n, last=False)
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


def _hand_fill(T_tcp: FloatArray, T_rel0: FloatArray, T_rel1: FloatArray) -> FloatArray:
    """Object poses T_ref_tcp @ T_tcp_obj, the relative pose interpolated across the gap."""
    n = T_tcp.shape[0]
    s = np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(1)
    p_rel = (1 - s)[:, None] * T_rel0[:3, 3] + s[:, None] * T_rel1[:3, 3]
    R_rel = slerp_matrices(T_rel0[:3, :3], T_rel1[:3, :3], s)
    return T_tcp @ transform_from_Rp(R_rel, p_rel)
