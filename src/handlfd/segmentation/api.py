"""Segmentation by one method: what `handlfd segment` and the workflow call."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from handlfd.errors import HandlfdError
from handlfd.processing.pipeline import Demonstration
from handlfd.recording import Labels
from handlfd.segmentation.baselines import finger_segments, proximity_segments, rule_segments
from handlfd.segmentation.segmenter import SegmenterConfig, segment
from handlfd.segmentation.templates import Templates, default_templates_path
from handlfd.vocabulary import SkillConfig, default_skill_config

Method = Literal["hmm", "rules", "finger", "proximity"]
METHODS: tuple[str, ...] = ("hmm", "rules", "finger", "proximity")


def load_templates(path: str | Path | None) -> Templates:
    """The templates at ``path``, or the default ones shipped with handlfd."""
    return Templates.load(path if path is not None else default_templates_path())


def segment_demonstration(
    demo: Demonstration,
    *,
    method: Method = "hmm",
    search: Literal["greedy", "optimal"] = "optimal",
    templates: Templates | None = None,
    dtw: bool = False,
    t_end: float | None = None,
    skill_config: SkillConfig | None = None,
) -> Labels:
    """Segments of a processed demonstration by one method; the last one ends at ``t_end``
    (default: where the recording ends, ``demo.t_end``)."""
    t_end = demo.end if t_end is None else t_end
    if method == "finger":
        return finger_segments(demo, t_end=t_end)
    if method == "proximity":
        return proximity_segments(demo, t_end=t_end)
    if method == "rules":
        return rule_segments(demo, t_end=t_end)
    if method != "hmm":
        raise HandlfdError(f"unknown method {method!r}; use one of {', '.join(METHODS)}.")
    return segment(
        demo,
        templates or load_templates(None),
        config=SegmenterConfig(search=search, dtw=dtw),
        skill_config=skill_config or default_skill_config(),
        t_end=t_end,
    )
