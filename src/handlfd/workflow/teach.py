"""The demonstration: read, processed (processing -> mapping -> features), segmented, and
turned into its task program with each segment's DMP."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from handlfd.workflow.taught import Say, Taught, _quiet

if TYPE_CHECKING:
    from handlfd.generalization.dmp import SegmentDMP
    from handlfd.processing import Demonstration, Processed, ProcessingConfig
    from handlfd.recording import Labels, Recording
    from handlfd.segmentation.online import OnlineSegmenter
    from handlfd.segmentation.templates import Templates
    from handlfd.skills.program import Program
    from handlfd.vocabulary import SkillConfig


def read(path: str | Path) -> Recording:
    """A recording folder, read and checked (one sentence for what is wrong with it)."""
    from handlfd.recording import read_recording, validate_recording

    return validate_recording(read_recording(Path(path)))


def process(
    recording: Recording, config: ProcessingConfig | None = None, *, say: Say = _quiet
) -> Processed:
    """The recording processed, its hand mapped to the TCP, its features computed: the
    chain processing -> mapping -> features, written here once. How its reference frame was
    found is said once when it is not marker 0's (a recording without marker 0, or without
    any marker)."""
    import numpy as np

    from handlfd.features import FEATURE_NAMES, FEATURE_UNITS, compute_features
    from handlfd.mapping import hand_in_object_frames, raw_tcp, tcp_track
    from handlfd.processing import Demonstration, Processed, ProcessingConfig
    from handlfd.processing import pipeline as steps
    from handlfd.processing.reference import estimate_reference
    from handlfd.recording import validate_recording

    config = config or ProcessingConfig()
    validate_recording(recording)
    ref = estimate_reference(recording, camera_up=config.camera_up)
    t_hand, T_ref_cam = recording.hand_t, ref.T_ref_cam
    grid = steps.uniform_time_base(float(t_hand[0]), float(t_hand[-1]), config.rate_hz)
    tcp = tcp_track(t_hand, recording.keypoints, grid, config, T_ref_cam)
    obj = steps.track_objects(
        recording, T_ref_cam, grid, tcp.p, tcp.R, config, aperture=tcp.aperture
    )
    p_obj_tcp, q_obj_tcp = hand_in_object_frames(tcp.p, tcp.q, obj.p, obj.q)
    feats = compute_features(
        grid, tcp.p, tcp.v, tcp.aperture, obj.object_ids, obj.p, obj.q,
        object_speed_threshold=config.object_speed_threshold,
    )  # fmt: skip
    demo = Demonstration(
        t=grid, p_ref_tcp=tcp.p, q_ref_tcp=tcp.q, euler_ref_tcp=tcp.euler, v_ref_tcp=tcp.v,
        a_ref_tcp=tcp.a, aperture=tcp.aperture, grip_closed=tcp.grip_closed,
        hand_valid=tcp.hand.valid, keypoints_ref=tcp.hand.keypoints, hand_fast=tcp.hand.fast,
        object_ids=obj.object_ids, p_ref_obj=obj.p, q_ref_obj=obj.q, obj_observed=obj.observed,
        obj_source=obj.source, p_obj_tcp=p_obj_tcp, q_obj_tcp=q_obj_tcp, features=feats.values,
        feature_names=np.array(FEATURE_NAMES), target_object=feats.target_object,
        obj_speed=feats.obj_speed, proximity=feats.proximity, obj_height=feats.obj_height,
        tcp_in_obj=feats.tcp_in_obj, T_ref_cam=T_ref_cam, t_end=float(t_hand[-1]),
    )  # fmt: skip
    units = {name: FEATURE_UNITS[name] for name in FEATURE_NAMES}
    report = steps.processing_report(recording, config, grid, ref, tcp.hand, obj.tracks, units)
    raw_cam, raw_ref, raw_euler = raw_tcp(recording.keypoints, T_ref_cam)
    processed = Processed(demo, report, ref, obj.tracks, raw_cam, raw_ref, raw_euler, t_hand)
    if processed.reference.note:
        say(processed.reference.note)
    return processed


def train_templates(
    recordings: Sequence[str | Path],
    *,
    skill_config: SkillConfig | None = None,
    processing: ProcessingConfig | None = None,
    progress: Callable[[], None] | None = None,
    seed: int = 0,
) -> Templates:
    """One HMM per skill and feature, fitted to the labelled segments of recordings (folders
    with labels.json, or their parents), each read and processed; ``progress()`` after each."""
    from handlfd.recording import read_recording
    from handlfd.segmentation.training import find_labelled_recordings, fit_templates
    from handlfd.vocabulary import default_skill_config

    skill_config = skill_config or default_skill_config()
    folders = find_labelled_recordings(recordings)

    def demonstrations() -> Iterator[tuple[Demonstration, Labels]]:
        for folder in folders:
            rec = read_recording(folder, known_skills=skill_config.names)
            assert rec.labels is not None
            yield process(rec, processing).demonstration, rec.labels
            if progress is not None:
                progress()

    return fit_templates(demonstrations(), skill_config=skill_config, seed=seed)


def segment(
    demo: Demonstration,
    *,
    method: str = "hmm",
    search: Literal["greedy", "optimal"] = "optimal",
    templates: Templates | None = None,
    dtw: bool = False,
) -> Labels:
    """The demonstration cut into skills; its last segment ends where the recording does."""
    from handlfd.segmentation.api import segment_demonstration

    return segment_demonstration(
        demo,
        method=method,  # type: ignore[arg-type]
        search=search,
        templates=templates,
        dtw=dtw,
    )


def online_segmenter(templates: Templates | None = None, **settings: Any) -> OnlineSegmenter:
    """An OnlineSegmenter (its ``settings``: update_s, settle_s, ...) whose processing is
    this chain's (:func:`process`): fed samples as they arrive, each segment once final."""
    from handlfd.segmentation.online import OnlineSegmenter

    return OnlineSegmenter(lambda rec: process(rec).demonstration, templates, **settings)


def segment_online(
    recording: Recording, *, templates: Templates | None = None, **settings: Any
) -> Labels:
    """The recording replayed at its own time stamps through an :func:`online_segmenter`:
    its final segments, each with ``final_at``."""
    from handlfd.segmentation.online import replay

    return replay(recording, online_segmenter(templates, **settings))


def program(
    demo: Demonstration,
    labels: Labels,
    *,
    source: str = "",
    motions: bool = True,
    say: Say = _quiet,
) -> tuple[Program, list[SegmentDMP] | None]:
    """The task program of a demonstration and its segments, and (``motions``) each
    segment's demonstrated motion learned as a DMP and attached to its step; without
    movement-primitives, said once, the program has none and the planner moves the arm."""
    from handlfd.skills.program import program_from_demonstration

    made = program_from_demonstration(demo, labels, source=source)
    if not motions:
        return made, None
    from handlfd.extras import missing

    absent = missing("movement_primitives", "sim", "learned motions (DMPs)")
    if absent is not None:
        say(f"{absent}; the robot plans its own motions.")
        return made, None
    from handlfd.generalization.dmp import attach_motions

    return made, attach_motions(made, demo, labels)


def teach(
    recording: Recording,
    *,
    segments: Labels | None = None,
    templates: Templates | None = None,
    processing: ProcessingConfig | None = None,
    with_program: bool = True,
    motions: bool = True,
    source: str = "",
    say: Say = _quiet,
) -> Taught:
    """A recording processed, segmented (unless ``segments`` are given) and, with
    ``with_program``, turned into its task program with the segments' DMPs."""
    processed = process(recording, processing, say=say)
    demo = processed.demonstration
    labels = segments if segments is not None else segment(demo, templates=templates)
    if not with_program:
        return Taught(recording, processed, labels)
    made, dmps = program(demo, labels, source=source, motions=motions, say=say)
    return Taught(recording, processed, labels, made, dmps)
