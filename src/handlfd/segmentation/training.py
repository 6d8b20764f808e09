"""Train skill templates from labelled recordings (the thesis: 9 per skill).

Reading and processing the recordings is :func:`handlfd.workflow.train_templates`'s."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.processing.pipeline import Demonstration
from handlfd.recording import Labels
from handlfd.segmentation.segmenter import segment
from handlfd.segmentation.templates import Templates, object_features
from handlfd.segmentation.unknown import calibrate
from handlfd.vocabulary import SkillConfig, default_skill_config

FloatArray = NDArray[np.float64]
Examples = dict[str, list[tuple[FloatArray, float]]]


def segment_examples(
    demo: Demonstration, labels: Labels, examples: Examples | None = None
) -> Examples:
    """Add the labelled segments of one demonstration to ``examples`` (per skill).

    Each example is the segment's feature matrix for its target object (the
    label's object; for a ``move_to`` without one, the object nearest the TCP)
    and its duration [s].
    """
    examples = examples if examples is not None else {}
    X = object_features(demo)
    ids = [int(i) for i in demo.object_ids]
    for seg in labels:
        i, j = np.searchsorted(demo.t, [seg.start, seg.end])
        j = min(int(j), demo.t.size - 1)
        i = min(int(i), j - 1)
        if j - i < 2 or seg.skill is None:
            continue
        if seg.object in ids:
            k = ids.index(int(seg.object))
        else:
            mid = (i + j) // 2
            k = int(np.argmin(np.nan_to_num(demo.proximity[mid], nan=np.inf)))
        examples.setdefault(str(seg.skill), []).append(
            (X[i : j + 1, k], float(seg.end - seg.start))
        )
    return examples


def find_labelled_recordings(paths: Iterable[str | Path]) -> list[Path]:
    """Recording folders with labels.json, given folders or parents of folders."""
    found: list[Path] = []
    for p in map(Path, paths):
        if (p / "labels.json").is_file() and (p / "hand_trajectory.csv").is_file():
            found.append(p)
        elif p.is_dir():
            found += sorted(
                q.parent
                for q in p.rglob("labels.json")
                if (q.parent / "hand_trajectory.csv").is_file()
            )
        else:
            raise HandlfdError(f"{p} is neither a labelled recording folder nor a folder of them.")
    if not found:
        raise HandlfdError(
            "no labelled recordings (folders with labels.json) found; label some or "
            "make them with `handlfd synth templates`."
        )
    return found


def fit_templates(
    demonstrations: Iterable[tuple[Demonstration, Labels]],
    *,
    skill_config: SkillConfig | None = None,
    seed: int = 0,
) -> Templates:
    """Fit one HMM per skill and feature to the labelled segments of processed
    demonstrations (:func:`handlfd.workflow.train_templates` reads and processes them)."""
    skill_config = skill_config or default_skill_config()
    examples: Examples = {}
    demos: list[Demonstration] = []
    for demo, labels in demonstrations:
        segment_examples(demo, labels, examples)
        demos.append(demo)
    missing = [s for s in skill_config.names if s not in examples]
    if missing:
        raise HandlfdError(
            f"no labelled segment of skill(s) {', '.join(missing)} in the recordings; "
            "add recordings that show them."
        )
    templates = Templates(features=skill_config.features or Templates().features)
    templates.fit({s: examples[s] for s in skill_config.names}, seed=seed)
    templates.meta = {
        "recordings": len(demos),
        "segments": {s: len(v) for s, v in examples.items()},
    }
    return calibrate_templates(templates, demos, skill_config=skill_config)


def calibrate_templates(
    templates: Templates,
    demos: Iterable[Demonstration],
    *,
    skill_config: SkillConfig | None = None,
) -> Templates:
    """Set ``templates.unknown`` (when a segment is no skill) from what the segmenter makes
    of the training demonstrations with these templates; the HMMs stay as they are."""
    skill_config = skill_config or default_skill_config()
    templates.unknown = calibrate(_segmented(list(demos), templates, skill_config))
    return templates


def _segmented(
    demos: list[Demonstration], templates: Templates, skill_config: SkillConfig
) -> Iterator[tuple[Demonstration, Labels]]:
    """Each demonstration with the segmenter's labels (those it finds no path for left out)."""
    for demo in demos:
        try:
            yield demo, segment(demo, templates, skill_config=skill_config)
        except HandlfdError:
            continue
