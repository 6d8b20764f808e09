"""Glides the segmenter may still merge: a hop over the object in the middle of one.

The offline segmenter reads a move_to shorter than ``LOCATE_HOP_S`` between two glides
of one object as the hand rising over the object in the middle of one glide, and merges
them once the second glide ends; the online segmenter must not emit the first glide
before that is settled.
"""

from __future__ import annotations

from handlfd.recording import Segment


def hop_over_at(found: tuple[Segment, ...], glide: tuple[bool, ...], n: int) -> float | None:
    """When [s] the move_to after ``found[n]``, if it is the window's last segment (under
    way) and may be a hop (:func:`may_be_a_hop`), will have lasted too long to be one
    (``LOCATE_HOP_S``); None otherwise."""
    from handlfd.segmentation.segmenter import LOCATE_HOP_S

    if n + 2 != len(found) or not may_be_a_hop(found, glide, n):
        return None
    return found[n + 1].start + LOCATE_HOP_S + 1e-6


def may_be_a_hop(found: tuple[Segment, ...], glide: tuple[bool, ...], n: int) -> bool:
    """Whether ``found[n]``, a glide (``glide[n]``: a locate, or a push whose cube may not
    slide, :data:`~handlfd.segmentation.online.MAY_GLIDE_M_S`), and the short move_to after
    it may still become one locate with the glide after that: the segmenter's hop over the
    object in the middle of one glide (``LOCATE_HOP_S``), which it merges once the second
    glide ends (harsh 12 Hz seed 407: the first half of a locate read as a push was emitted,
    then the rest as a locate). The segment after the hop may be a glide, or a push whose
    cube seems to slide (its speed near the window's end is not final), ended or not, the
    window's last segment after it a rise under way: the segmenter merged them once the rise
    had gone on (the same seed, updated when the hand turned). A hand alone has no object to
    pass over: the segmenter merges none of its locates."""
    from handlfd.segmentation.segmenter import LOCATE_HOP_S

    hop = found[n + 1]
    if not glide[n] or hop.skill != "move_to" or hop.duration >= LOCATE_HOP_S:
        return False
    if n + 2 < len(found) - 2:
        return False
    if found[n].object is None and (n + 2 == len(found) or found[n + 2].object is None):
        return False
    return n + 2 == len(found) or glide[n + 2] or found[n + 2].skill == "push"
