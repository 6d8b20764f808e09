"""Glides the segmenter may still merge: a hop over the object in the middle of one.

The offline segmenter reads a move_to shorter than ``LOCATE_HOP_S`` between two glides
of one object as the hand rising over the object in the middle of one glide, and merges
them once the second glide ends; the online segmenter must not emit the first glide
before that is settled. While the hop is under way, the window's end tells what its
segments do not yet (:func:`hop_under_way`): where the move_to's climb stopped, whether
the hand passed over the object, and whether it has left it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handlfd.processing.pipeline import Demonstration
from handlfd.recording import Segment

#: A hop under way over a glide's object: the TCP is horizontally this close [m] to the
#: object's axis (a glide beside a cube passes 9-10 cm from it, scenario 2 seed 707; a hand
#: that reaches for another object leaves it).
HOP_NEAR_M = 0.15


@dataclass(frozen=True)
class HopUnderWay:
    """What the window's end tells of a hop over a glide's object still under way.

    Attributes
    ----------
    move : int
        Which of the segments is the move_to that may be the hop (-1: none).
    end : float or None
        The window's last segment is a move_to after the glide, the TCP still over or
        beside the object (:data:`HOP_NEAR_M`): where [s] it ends if it is a hop, at the
        top of its climb (where the TCP first came within ``STILL_AT_TOP_M`` of its
        highest point). The segmenter cuts a hop's move_to where the climb stops: a hand
        that stays up while it passes over the cube is the second glide's (scenario 2
        seed 707: a rise of 0.8 s, then 1 s at the top over the cube, read as a hop of
        2 s while under way, the first half of the locate emitted).
    crossed : bool
        The window's last segment is an approach after a move_to after the glide, and the
        TCP, beside the object when the move_to started, is now beside it on the other
        side (the segmenter's test, ``_passes_over``, at the window's end) and near it
        (:data:`HOP_NEAR_M`), or over it (inside its footprint, passing over it): the hand
        passed over it, and the approach may still end as the hop's second glide, whatever
        it reads as now (the same seed: the glide after the hop read as a pick up of the
        cube beside until it ended). Not crossed, it is
        no hop's (realistic 8 Hz seed 101: a reach for another cube read as a push while
        under way held the locate 2.6 s longer; clean 12 Hz seed 407: the hand passed over
        the cube to reach for another, 17 cm from it 0.3 s later).
    """

    move: int = -1
    end: float | None = None
    crossed: bool = False


def hop_under_way(demo: Demonstration, found: tuple[Segment, ...]) -> HopUnderWay:
    """:class:`HopUnderWay` of the window ``demo`` and its segments ``found``."""
    from handlfd.segmentation.segmenter import FOOTPRINT_RADIUS_M, STILL_AT_TOP_M, _passes_over

    move = len(found) - 1 if found and found[-1].skill == "move_to" else len(found) - 2
    if move < 1 or found[move].skill != "move_to" or found[move - 1].object is None:
        return HopUnderWay()
    marker = found[move - 1].object
    if marker not in demo.object_ids:
        return HopUnderWay()
    k = demo.object_index(marker)
    i0 = int(np.searchsorted(demo.t, found[move].start))
    if i0 >= demo.t.size:
        return HopUnderWay()
    now = demo.tcp_in_obj[-1, k, :2]
    if not np.all(np.isfinite(now)):
        return HopUnderWay()
    if float(np.linalg.norm(now)) > HOP_NEAR_M:
        return HopUnderWay(move)
    if move == len(found) - 1:
        z = demo.p_ref_tcp[i0:, 2]
        if not np.isfinite(z).all():
            return HopUnderWay()
        # The top: where the TCP first came as close to its highest point as a rise under
        # way stays at its top (harsh noise moves a highest sample by 5 mm).
        top = i0 + int(np.argmax(z >= z.max() - STILL_AT_TOP_M))
        return HopUnderWay(move, end=float(demo.t[top]))
    # Inside the object's footprint, the hand is passing over it (harsh 30 Hz scenario 2
    # seed 1107: 2 mm from cube 5's axis, 3 cm above its top, not yet beside it on the
    # other side; the locate's first half was emitted, the rest read as a second locate).
    over = float(np.linalg.norm(now)) <= FOOTPRINT_RADIUS_M
    crossed = over or _passes_over(demo, marker, found[move].start, float(demo.t[-1]))
    return HopUnderWay(move, crossed=crossed)


def hop_over_at(
    found: tuple[Segment, ...], glide: tuple[bool, ...], n: int, hop: HopUnderWay = HopUnderWay()
) -> float | None:
    """When [s] the move_to after ``found[n]``, if it is the window's last segment (under
    way) and may be a hop (:func:`may_be_a_hop`), will have lasted too long to be one
    (``LOCATE_HOP_S``); None otherwise."""
    from handlfd.segmentation.segmenter import LOCATE_HOP_S

    if n + 2 != len(found) or not may_be_a_hop(found, glide, n, hop):
        return None
    return found[n + 1].start + LOCATE_HOP_S + 1e-6


def may_be_a_hop(
    found: tuple[Segment, ...], glide: tuple[bool, ...], n: int, hop: HopUnderWay = HopUnderWay()
) -> bool:
    """Whether ``found[n]``, a glide (``glide[n]``: a locate, or a push whose cube may not
    slide, :data:`~handlfd.segmentation.online.MAY_GLIDE_M_S`), and the short move_to after
    it may still become one locate with the glide after that: the segmenter's hop over the
    object in the middle of one glide (``LOCATE_HOP_S``), which it merges once the second
    glide ends (harsh 12 Hz seed 407: the first half of a locate read as a push was emitted,
    then the rest as a locate). The segment after the hop may be a glide, or a push whose
    cube seems to slide (its speed near the window's end is not final), the window's last
    segment after it a rise under way: the segmenter merged them once the rise had gone on
    (the same seed, updated when the hand turned). Under way itself, it may be the second
    glide whatever it reads as once the hand has passed over the object, and is none before
    (:attr:`HopUnderWay.crossed`). A hand alone has no object to pass over: the segmenter
    merges none of its locates. ``hop``: what the window's end tells of a hop under way
    (:func:`hop_under_way`), the move_to's duration among it."""
    from handlfd.segmentation.segmenter import LOCATE_HOP_S

    move = found[n + 1]
    this = hop.move == n + 1  # what the window's end tells is of this move_to
    end = hop.end if this and hop.end is not None else move.end
    if not glide[n] or move.skill != "move_to" or end - move.start >= LOCATE_HOP_S:
        return False
    if n + 2 < len(found) - 2:
        return False
    if found[n].object is None and (n + 2 == len(found) or found[n + 2].object is None):
        return False
    if this and n + 3 == len(found):  # the segment after the hop, under way
        return hop.crossed  # whatever it reads as, it may end as the second glide
    return n + 2 == len(found) or glide[n + 2] or found[n + 2].skill == "push"
