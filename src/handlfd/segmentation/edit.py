"""Corrections of a segmentation by hand: change a skill, move a boundary, split, merge.

Each edit returns new :class:`~handlfd.recording.Labels` or raises
:class:`EditRefused` with one sentence saying why (the grammar's reason when
the skill sequence would become invalid). Nothing is changed in place.
"""

from __future__ import annotations

from dataclasses import replace

from handlfd.errors import HandlfdError
from handlfd.recording import Labels
from handlfd.recording.labels import Segment
from handlfd.segmentation.unknown import UNKNOWN_KEYS
from handlfd.vocabulary import SkillConfig, default_skill_config

#: The shortest segment an edit may leave [s] (a few samples at the usual 30-60 Hz).
MIN_SEGMENT_S = 0.1


class EditRefused(HandlfdError):
    """A correction that would leave the segments invalid; the message says why."""


def _check_index(labels: Labels, i: int, what: str = "segment") -> None:
    if not 0 <= i < len(labels):
        raise EditRefused(f"there is no {what} {i + 1}; the segmentation has {len(labels)}.")


def segment_problems(labels: Labels, config: SkillConfig | None = None) -> list[str]:
    """Every reason the segments are not a valid segmentation (too short, against the grammar)."""
    config = config or default_skill_config()
    problems = [
        f"segment {n} ({s.skill}) would last {s.duration:.2f} s; a segment needs at least "
        f"{MIN_SEGMENT_S:.1f} s"
        for n, s in enumerate(labels, 1)
        if s.duration < MIN_SEGMENT_S - 1e-9
    ]
    problems += [
        f"refused by the grammar: {p}"
        for p in config.sequence_problems([str(s.skill) for s in labels])
    ]
    return problems


def check_segments(
    labels: Labels, config: SkillConfig | None = None, *, before: Labels | None = None
) -> None:
    """Raise :class:`EditRefused` unless every segment is long enough and the grammar holds.

    Given the segments ``before`` an edit, an edit of segments that were invalid already
    passes when it leaves no more problems than there were (so that they can be mended one
    edit at a time).
    """
    problems = segment_problems(labels, config)
    allowed = len(segment_problems(before, config)) if before is not None else 0
    if len(problems) > allowed:
        raise EditRefused(f"{problems[0]}.")


def _known_skill(skill: str, config: SkillConfig | None) -> SkillConfig:
    config = config or default_skill_config()
    if skill not in config.skills:
        raise EditRefused(f"unknown skill {skill!r}; known skills are {', '.join(config.names)}.")
    return config


def _with(labels: Labels, segments: list[Segment], config: SkillConfig | None) -> Labels:
    out = Labels(tuple(segments), labels.recording, labels.extra)
    check_segments(out, config, before=labels)
    return out


def change_segment(
    labels: Labels,
    i: int,
    skill: str,
    obj: int | None,
    config: SkillConfig | None = None,
) -> Labels:
    """Segment ``i`` (0-based) with another skill and object: relabelled, so no longer
    marked unknown (the user said which skill it is)."""
    _check_index(labels, i)
    config = _known_skill(skill, config)
    segments = list(labels.segments)
    extra = {k: v for k, v in segments[i].extra.items() if k not in UNKNOWN_KEYS}
    segments[i] = replace(segments[i], skill=skill, object=obj, extra=extra)
    return _with(labels, segments, config)


def move_boundary(labels: Labels, i: int, t: float, config: SkillConfig | None = None) -> Labels:
    """Move the start of segment ``i`` (the end of segment ``i - 1``) to time ``t`` [s]."""
    _check_index(labels, i)
    if i == 0:
        raise EditRefused(
            "the first segment starts with the recording; select a later segment to move its start."
        )
    segments = list(labels.segments)
    before, after = segments[i - 1], segments[i]
    if not before.start < t < after.end:
        raise EditRefused(
            f"the start of segment {i + 1} must stay between {before.start:.2f} s and "
            f"{after.end:.2f} s (the segments around it); {t:.2f} s is outside."
        )
    segments[i - 1] = replace(before, end=t)
    segments[i] = replace(after, start=t)
    return _with(labels, segments, config)


def split_segment(
    labels: Labels,
    i: int,
    t: float,
    skill: str,
    obj: int | None,
    config: SkillConfig | None = None,
) -> Labels:
    """Split segment ``i`` at ``t`` [s]; the part after ``t`` becomes ``skill`` on ``obj``."""
    _check_index(labels, i)
    config = _known_skill(skill, config)
    seg = labels.segments[i]
    if not seg.start < t < seg.end:
        raise EditRefused(
            f"{t:.2f} s is not inside segment {i + 1} ({seg.start:.2f}-{seg.end:.2f} s); move "
            "the time slider into the segment to split it there."
        )
    segments = list(labels.segments)
    segments[i : i + 1] = [
        replace(seg, end=t),
        Segment(skill, obj, t, seg.end),
    ]
    return _with(labels, segments, config)


def merge_segments(labels: Labels, i: int, config: SkillConfig | None = None) -> Labels:
    """Merge segment ``i`` with the next one; the merged segment keeps segment ``i``'s skill."""
    _check_index(labels, i)
    if i + 1 >= len(labels):
        raise EditRefused(f"segment {i + 1} is the last one; there is no next segment to merge.")
    a, b = labels.segments[i], labels.segments[i + 1]
    segments = list(labels.segments)
    segments[i : i + 2] = [replace(a, end=b.end)]
    return _with(labels, segments, config)


__all__ = [
    "MIN_SEGMENT_S",
    "EditRefused",
    "change_segment",
    "check_segments",
    "merge_segments",
    "move_boundary",
    "segment_problems",
    "split_segment",
]
