"""Segments of a demonstration: ``labels.json`` (truth) and ``segments.json`` (predictions).

Schema ``handlfd.segments/1`` (recording-format.md)::

    {"schema": "handlfd.segments/1", "recording": "...",
     "segments": [{"skill": "pick_up", "object": 5, "start": 0.0, "end": 3.4}, ...]}

Segments are sorted, do not overlap, leave no gaps and together cover the
hand stream from its first to its last sample. Extra keys are kept.
"""

from __future__ import annotations

import json
import math
from collections.abc import Collection, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import LabelsError

SCHEMA = "handlfd.segments/1"

#: The seven skills of the thesis (3.7); user-defined skills add names.
DEFAULT_SKILLS = ("pick_up", "place", "move_to", "move_with", "stack", "push", "locate")

#: The reserved skill name of a motion that is no skill (thesis 5.2): truth labels name a
#: foreign motion so (the synthesizer's, with ``"foreign"`` saying what it is). A predicted
#: segment no template explains keeps its best skill and carries ``"unknown": true``.
UNKNOWN_SKILL = "unknown"

#: Neighbouring segments may differ by this much [s] (rounding in hand-written files).
JOIN_TOL_S = 1e-3


@dataclass(frozen=True)
class Segment:
    """One segment: a skill on an object over ``[start, end]`` seconds of the hand clock."""

    skill: str | None
    object: int | None
    start: float
    end: float
    extra: Mapping[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return self.end - self.start

    @property
    def unknown(self) -> bool:
        """Whether no skill explains it: a predicted segment marked ``"unknown": true``
        (it keeps its nearest skill)."""
        return self.extra.get("unknown") is True

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "skill": self.skill,
            "object": self.object,
            "start": float(self.start),
            "end": float(self.end),
        }
        out.update(self.extra)
        return out


@dataclass(frozen=True)
class Labels:
    """An ordered, gap-free list of segments."""

    segments: tuple[Segment, ...]
    recording: str = ""
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __iter__(self) -> Iterator[Segment]:
        return iter(self.segments)

    def __len__(self) -> int:
        return len(self.segments)

    @property
    def skills(self) -> tuple[str | None, ...]:
        return tuple(s.skill for s in self.segments)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"schema": SCHEMA, "recording": self.recording}
        out.update(self.extra)
        out["segments"] = [s.to_json() for s in self.segments]
        return out

    def index_at(self, t: NDArray[np.float64]) -> NDArray[np.int64]:
        """Index of the segment containing each time (boundaries go to the later segment)."""
        starts = np.array([s.start for s in self.segments])
        idx = np.searchsorted(starts, np.asarray(t, dtype=np.float64), side="right") - 1
        return np.clip(idx, 0, len(self.segments) - 1)

    def skill_at(self, t: NDArray[np.float64]) -> NDArray[np.object_]:
        """Skill name of the segment containing each time."""
        names = np.array(self.skills, dtype=object)
        return names[self.index_at(t)]

    def check_covers(self, t_first: float, t_last: float, *, source: str = "labels") -> None:
        """Raise unless the segments span the hand stream ``[t_first, t_last]``.

        The first segment must start, and the last end, within ``JOIN_TOL_S``
        of the first and last hand samples (or beyond them).
        """
        first, last = self.segments[0], self.segments[-1]
        if first.start > t_first + JOIN_TOL_S:
            raise LabelsError(
                f"{source}: the first segment starts at {first.start:.3f} s but the hand stream "
                f"starts at {t_first:.3f} s; segments must cover the whole hand stream — "
                "move the first start to the first hand sample."
            )
        if last.end < t_last - JOIN_TOL_S:
            raise LabelsError(
                f"{source}: the last segment ends at {last.end:.3f} s but the hand stream ends "
                f"at {t_last:.3f} s; segments must cover the whole hand stream — "
                "move the last end to the last hand sample."
            )


def _as_int_or_none(value: Any, where: str) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise LabelsError(f"{where}: 'object' must be a marker id (integer 1..7) or null.")
    if isinstance(value, float) and not value.is_integer():
        raise LabelsError(f"{where}: 'object' must be a whole marker id, got {value}.")
    return int(value)


def _as_time(value: Any, key: str, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise LabelsError(f"{where}: '{key}' must be a finite number of seconds, got {value!r}.")
    return float(value)


def labels_from_json(
    data: Any,
    *,
    known_skills: Collection[str] | None = None,
    allow_null_skill: bool = False,
    source: str = "labels",
) -> Labels:
    """Build and check :class:`Labels` from parsed JSON.

    Raises
    ------
    LabelsError
        Wrong schema, missing keys, unknown skills, unsorted, overlapping or
        gapped segments.
    """
    known = tuple(known_skills) if known_skills is not None else DEFAULT_SKILLS
    if not isinstance(data, dict):
        raise LabelsError(f"{source} must hold a JSON object with a 'segments' list.")
    schema = data.get("schema", SCHEMA)
    if schema != SCHEMA:
        raise LabelsError(f"{source} has schema {schema!r}; handlfd reads {SCHEMA!r}.")
    raw = data.get("segments")
    if not isinstance(raw, list) or not raw:
        raise LabelsError(f"{source} has no segments; it needs a non-empty 'segments' list.")
    segments: list[Segment] = []
    for i, item in enumerate(raw):
        where = f"{source} segment {i + 1}"
        if not isinstance(item, dict):
            raise LabelsError(f"{where} must be a JSON object with skill, object, start, end.")
        for key in ("skill", "start", "end"):
            if key not in item:
                raise LabelsError(f"{where} has no '{key}'.")
        skill = item["skill"]
        if skill is None:
            if not allow_null_skill:
                raise LabelsError(f"{where} has skill null; ground-truth labels need a skill name.")
        elif not isinstance(skill, str) or (skill not in known and skill != UNKNOWN_SKILL):
            raise LabelsError(
                f"{where} names unknown skill {skill!r}; known skills are "
                f"{', '.join(known)} (add new skills to the skill config)."
            )
        obj = _as_int_or_none(item.get("object"), where)
        start = _as_time(item["start"], "start", where)
        end = _as_time(item["end"], "end", where)
        if end <= start:
            raise LabelsError(
                f"{where} ends at {end:.3f} s, not after its start {start:.3f} s; "
                "every segment needs end > start."
            )
        extra = {k: v for k, v in item.items() if k not in ("skill", "object", "start", "end")}
        segments.append(Segment(skill, obj, start, end, extra))
    for i in range(1, len(segments)):
        prev, cur = segments[i - 1], segments[i]
        where = f"{source} segments {i} and {i + 1}"
        if cur.start < prev.end - JOIN_TOL_S:
            raise LabelsError(
                f"{where} overlap ({prev.skill} ends at {prev.end:.3f} s, {cur.skill} starts at "
                f"{cur.start:.3f} s); each segment must start where the previous one ends."
            )
        if cur.start > prev.end + JOIN_TOL_S:
            raise LabelsError(
                f"{where} leave a gap from {prev.end:.3f} s to {cur.start:.3f} s; every hand "
                "sample belongs to one segment: make each start equal the previous end."
            )
    extra = {k: v for k, v in data.items() if k not in ("schema", "recording", "segments")}
    return Labels(tuple(segments), str(data.get("recording", "")), extra)


def read_labels(
    path: str | Path,
    *,
    known_skills: Collection[str] | None = None,
    allow_null_skill: bool = False,
) -> Labels:
    """Read and check a labels/segments JSON file."""
    path = Path(path)
    if not path.is_file():
        raise LabelsError(f"{path} does not exist; check the path.")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise LabelsError(f"{path} is not UTF-8 text; it must be a JSON file.") from None
    except json.JSONDecodeError as exc:
        raise LabelsError(
            f"{path} is not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})."
        ) from None
    return labels_from_json(
        data, known_skills=known_skills, allow_null_skill=allow_null_skill, source=str(path)
    )


def write_labels(labels: Labels, path: str | Path) -> None:
    """Write ``labels`` as JSON atomically."""
    from handlfd.recording.csvtable import write_text_atomic

    write_text_atomic(Path(path), json.dumps(labels.to_json(), indent=2) + "\n")


def labels_from_segments(
    segments: Sequence[tuple[str | None, int | None, float, float]], recording: str = ""
) -> Labels:
    """Convenience: :class:`Labels` from ``(skill, object, start, end)`` tuples."""
    return Labels(tuple(Segment(s, o, a, b) for s, o, a, b in segments), recording)
