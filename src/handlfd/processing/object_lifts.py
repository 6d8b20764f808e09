"""What says an object was lifted while its marker was lost: the fingers closed on it as
it was lost (:func:`picked_as_lost`), or it is seen off the table and moving on both
sides of the gap (:func:`carried_across`). Used by :mod:`handlfd.processing.object_gaps`."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import invert_transform
from handlfd.processing.running import median, quantile

FloatArray = NDArray[np.float64]
#: Poses (n, 4, 4) filling a gap, and where the hand carries the object (n,).
Poses = tuple[FloatArray, NDArray[np.bool_]]

#: The TCP farther than this [m] horizontally from an object's centre is beside it (pushing),
#: not round it (half the 6 cm cube).
HELD_WITHIN_M = 0.03
#: The TCP this far [m] above an object's top face (its marker) holds nothing of it: it is
#: round a cube stacked on it (harsh 4 Hz, scenario 1 seed 108000: 2.4 cm above the cube
#: under a stack as the hand rose from the stack, and that cube's gap to the recording's
#: end was filled as carried up 8 cm).
ABOVE_TOP_M = 0.015
#: Seen this far apart [m] before and after a gap, an object was moved while unseen.
MOVED_UNSEEN_M = 0.03
#: A hand that carries an object lifts the TCP at least this much [m] above its top.
PICKED_LIFT_M = 0.02


#: Seen this many observations on each side of a gap, an object off the table is lifted.
SIDE_OBSERVATIONS = 3


def carried_across(t_in: FloatArray, p_in: FloatArray, t0: float, t1: float) -> bool:
    """Whether the object is seen off the table (:data:`PICKED_LIFT_M` above the lowest it
    is seen) and moving (:func:`moving`) just before the gap ``[t0, t1]`` and just after it
    (the median height of the :data:`SIDE_OBSERVATIONS` nearest each side),
    :data:`MOVED_UNSEEN_M` or more apart: no
    cube travels through the air but in the hand, even where the hand's estimate makes the
    hand-to-object transforms either side disagree (harsh 4 Hz seed 3088000: 4.3 cm
    apart, the cube carried 25 cm read as pushed, the pick up, carry and place as a locate).
    A cube resting on a stack is off the table too, but it stays where it is."""
    before, after = p_in[t_in <= t0][-SIDE_OBSERVATIONS:], p_in[t_in >= t1][:SIDE_OBSERVATIONS]
    if before.shape[0] < SIDE_OBSERVATIONS or after.shape[0] < SIDE_OBSERVATIONS:
        return False
    floor = float(quantile(p_in[:, 2], 0.05))
    lifted = min(float(median(before[:, 2])), float(median(after[:, 2]))) - floor
    apart = float(np.linalg.norm(median(before, axis=0) - median(after, axis=0)))
    on_the_move = moving(t_in, p_in, t0 - 1.0, t0) and moving(t_in, p_in, t1, t1 + 1.0)
    return lifted >= PICKED_LIFT_M and apart >= MOVED_UNSEEN_M and on_the_move


def moving(t_in: FloatArray, p_in: FloatArray, lo: float, hi: float) -> bool:
    """Whether the observations in [lo, hi] move: the median of their first
    :data:`SIDE_OBSERVATIONS` and of their last lie 2 cm or more apart (a cube set down
    on a stack inside a gap rests after it; harsh noise moves a resting one's median of
    three by some 6 mm)."""
    p = p_in[(t_in >= lo) & (t_in <= hi)]
    if p.shape[0] < 2 * SIDE_OBSERVATIONS:
        return False
    first, last = median(p[:SIDE_OBSERVATIONS], axis=0), median(p[-SIDE_OBSERVATIONS:], axis=0)
    return float(np.linalg.norm(last - first)) >= 0.02


#: Fingers that close on an object narrow by at least this much [m] (a 6 cm cube: 2-3 cm
#: from the open pinch), and open again by as much.
GRIP_CHANGE_M = 0.01
#: The aperture's noise (harsh: some 4 mm) [m].
GRIP_NOISE_M = 0.005
#: ... within this long [s] before the hand lifts it.
GRIP_CLOSED_S = 2.0
#: Closed on nothing (a push, a locate) the fingertips are 1-3 cm apart; closed on a cube,
#: farther than this [m].
EMPTY_GRIP_M = 0.045


def picked_as_lost(
    t_in: FloatArray,
    grid: FloatArray,
    T_tcp: FloatArray,
    g0: int,
    g1: int,
    before: FloatArray | None,
    aperture: FloatArray | None,
    resting: FloatArray | None = None,
) -> Poses | None:
    """A gap to the recording's end that starts as the hand picks the object up: the TCP
    round it (within :data:`HELD_WITHIN_M`), the fingers closed on it (narrowed by
    :data:`GRIP_CHANGE_M` in the :data:`GRIP_CLOSED_S` before, as narrow as they have been
    there since its last sight, wider than :data:`EMPTY_GRIP_M`: on it, not on nothing),
    the hand lifting it :data:`PICKED_LIFT_M` above where it was last seen. Carried until
    the fingers open again (by :data:`GRIP_CHANGE_M`, and half way back to how wide they
    were before they closed on it), resting there; to the end if they never do.

    A marker lost as its cube leaves the table (harsh noise, scenario 1 at 24 Hz, seed 82004:
    seen rising 1 cm, never again; it stayed on the table while the hand stacked it). A hand
    that lets a cube go and rises from it opened the fingers first; one that pushes it is
    beside it, not round it.

    When the fingers close only inside the gap (the marker lost as the hand came down on
    it), :func:`_closed_in_gap` reads the grasp there, given the object's pose ``resting``
    (4, 4) just before the gap."""
    if g1 != grid.size or g0 == 0 or aperture is None or before is None:
        return None
    if not _round_it(before):  # beside it (a push), or round the cube stacked on it
        return None
    dt = float(grid[1] - grid[0])
    seen_before = t_in[t_in <= grid[g0]]
    if not seen_before.size:
        return None
    last = int(np.clip(np.searchsorted(grid, seen_before.max()), 0, g0 - 1))
    grip_from = max(0, last - int(round(GRIP_CLOSED_S / dt)))  # GRIP_CLOSED_S before
    grip = aperture[grip_from:g0]
    since = aperture[last:g0]  # from its last sight to the gap
    if not (np.isfinite(grip).any() and np.isfinite(since).any()):
        return None
    # Closed now: as narrow as they have been in the window (a hand that let the cube go
    # has opened them wider than it held it), and wider before.
    closed = float(np.nanmin(since))
    narrowest = int(np.nanargmin(grip))
    if closed > float(grip[narrowest]) + GRIP_NOISE_M:
        return None
    if closed <= EMPTY_GRIP_M or closed >= float(np.nanmax(grip)) - GRIP_CHANGE_M:
        return _closed_in_gap(T_tcp, g0, (grip_from, last), resting, aperture)
    if not np.isfinite(grip[: narrowest + 1]).any():
        return None
    wide = float(np.nanmax(grip[: narrowest + 1]))  # open, before they closed on it
    if wide - closed < GRIP_CHANGE_M:
        return None
    if float(T_tcp[g0:g1, 2, 3].max()) - float(T_tcp[last, 2, 3]) < PICKED_LIFT_M:
        return None
    return _held_until_released(T_tcp[g0:g1], before, aperture[g0:g1], closed, wide)


def _held_until_released(
    T_tcp: FloatArray, in_hand: FloatArray, aperture: FloatArray, closed: float, wide: float
) -> Poses:
    """An object held from the first of the TCP poses ``T_tcp`` (n, 4, 4) on at its pose
    ``in_hand`` (4, 4) in the TCP frame, until the fingers open (:func:`released`, from the
    ``aperture`` there), then left where they let it go; and where it is carried."""
    opened = released(aperture, closed, wide)
    k = opened if opened is not None else len(T_tcp) - 1
    poses = T_tcp @ in_hand
    carried = np.arange(len(T_tcp)) <= k
    return np.where(carried[:, None, None], poses, poses[k][None]), carried


def released(aperture: FloatArray, closed: float, wide: float) -> int | None:
    """The first sample of ``aperture`` (a stretch of the grid) where fingers that held an
    object ``closed`` [m] apart have opened again: by :data:`GRIP_CHANGE_M` and half way
    back to how ``wide`` they were before they closed on it (a 1 cm wobble of a noisy
    aperture while the hand carries it is no release: harsh 4 Hz seed 2688000). The
    narrowest since counts as held. None: they never do."""
    gap = np.nan_to_num(aperture, nan=-np.inf)
    held = np.minimum(np.minimum.accumulate(np.where(np.isfinite(gap), gap, np.inf)), closed)
    opened = np.flatnonzero(gap > np.maximum(held + GRIP_CHANGE_M, 0.5 * (held + wide)))
    return int(opened[0]) if opened.size else None


def _closed_in_gap(
    T_tcp: FloatArray,
    g0: int,
    seen: tuple[int, int],
    resting: FloatArray | None,
    aperture: FloatArray,
) -> Poses | None:
    """:func:`picked_as_lost` where the fingers were still open as the gap began (grid
    index ``g0``; ``seen``: :data:`GRIP_CLOSED_S` before the object's last sight, and that
    sight): they close on the object inside the gap, the TCP round it there (as
    :func:`picked_as_lost` checks it at the gap's start), before the hand lifts
    :data:`PICKED_LIFT_M`. It rests at ``resting`` until they are
    closed, then keeps its pose in the hand until they open. Harsh 8 Hz, scenario 1 seed
    110001: cube 1's marker lost as the hand came down on it, to the end; it stayed on the
    table while the hand stacked it, and the pick up read as a locate."""
    if resting is None:
        return None
    grip_from, last = seen
    z = T_tcp[g0:, 2, 3] - T_tcp[last, 2, 3]
    up = np.flatnonzero(z >= PICKED_LIFT_M)
    if not up.size or up[0] == 0:
        return None
    lift = g0 + int(up[0])
    shut = aperture[g0:lift]
    if not np.isfinite(shut).any():
        return None
    grasp = g0 + int(np.nanargmin(shut))
    closed = float(aperture[grasp])
    wide = float(np.nanmax(aperture[grip_from : grasp + 1]))
    if closed <= EMPTY_GRIP_M or wide - closed < GRIP_CHANGE_M:
        return None
    in_hand = invert_transform(T_tcp[grasp]) @ resting
    if not _round_it(in_hand):
        return None
    held, carried = _held_until_released(T_tcp[grasp:], in_hand, aperture[grasp:], closed, wide)
    poses = np.concatenate([np.repeat(resting[None], grasp - g0, axis=0), held])
    return poses, np.concatenate([np.zeros(grasp - g0, dtype=bool), carried])


def _round_it(in_hand: FloatArray) -> bool:
    """Whether an object's pose in the TCP frame (4, 4) is one of a hand round it: within
    :data:`HELD_WITHIN_M` of the TCP, and not :data:`ABOVE_TOP_M` above its top face."""
    p = in_hand[:3, 3]
    return bool(
        np.linalg.norm(p[:2]) < HELD_WITHIN_M and abs(p[2]) < HELD_WITHIN_M and p[2] < ABOVE_TOP_M
    )
