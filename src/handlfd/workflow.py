"""The chain of stages, written once: a demonstration taught, adapted and run.

read -> process -> segment -> task program (+ each segment's DMP) -> adapt (relocation,
generated motions) -> simulate. The command line, the web application and the benchmarks
call these functions; the stages do the work. ::

    from handlfd import workflow

    taught = workflow.teach(workflow.read("rec1"))      # process, segment, program, DMPs
    result = workflow.simulate(taught)                  # segmented execution
    adapted = workflow.adapt(taught, {3: (0.05, 0.0, 0.0)})
    result = workflow.run(adapted)                      # the moved task on the robot
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from handlfd.errors import HandlfdError

if TYPE_CHECKING:
    from handlfd.generalization.dmp import SegmentDMP
    from handlfd.generalization.relocation import GoalError, SegmentGoal
    from handlfd.generalization.tpgmm import TaskModel
    from handlfd.processing import Demonstration, Processed, ProcessingConfig
    from handlfd.recording import Labels, Recording
    from handlfd.segmentation.templates import Templates
    from handlfd.simulation.executor import ExecutionResult, MotionSource
    from handlfd.simulation.scene import SceneConfig
    from handlfd.skills.program import Program
    from handlfd.vocabulary import SkillConfig

Motion = Literal["planner", "dmp", "tpgmm"]
MOTIONS: tuple[Motion, ...] = ("planner", "dmp", "tpgmm")
#: Where a step says something once (a note for stderr): how the reference frame was
#: found, an optional package missing.
Say = Callable[[str], None]
#: marker -> (dx, dy [m], dyaw [deg])
Moves = dict[int, tuple[float, float, float]]


def _quiet(_: str) -> None:
    return None


@dataclass(frozen=True)
class Taught:
    """A demonstration turned into a task: what each stage made of it.

    ``program``: None when not asked for; ``dmps``: the segments' DMPs, attached to the
    program's steps (None when not learned: not asked for, or movement-primitives is
    missing; the planner then moves the arm)."""

    recording: Recording
    processed: Processed
    labels: Labels
    program: Program | None = None
    dmps: list[SegmentDMP] | None = None

    @property
    def demo(self) -> Demonstration:
        return self.processed.demonstration


@dataclass(frozen=True)
class Adapted:
    """A task program moved to new object poses, and what moves the arm in it.

    ``original``: the program before the moves; ``motions``: the generated motions (None:
    the planner's), named ``motion``. With the demonstration at hand, ``dmp_goal_errors``
    and ``tpgmm_goal_errors``: each segment's generated end point against its relocated
    goal (thesis eq. 3.7), and ``dmp_paths``: (DMP, generated path) per segment."""

    original: Program
    program: Program
    moves: Moves
    motion: Motion
    motions: MotionSource | None
    dmp_goal_errors: list[GoalError] | None = None
    tpgmm_goal_errors: list[GoalError] | None = None
    dmp_paths: list[tuple[SegmentDMP, Any]] | None = None


# -- the demonstration ------------------------------------------------------------------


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
    obj = steps.track_objects(recording, T_ref_cam, grid, tcp.p, tcp.R, config)
    p_obj_tcp, q_obj_tcp = hand_in_object_frames(tcp.p, tcp.q, obj.p, obj.q)
    feats = compute_features(
        grid, tcp.p, tcp.v, tcp.aperture, obj.object_ids, obj.p, obj.q,
        object_speed_threshold=config.object_speed_threshold,
    )  # fmt: skip
    demo = Demonstration(
        t=grid, p_ref_tcp=tcp.p, q_ref_tcp=tcp.q, euler_ref_tcp=tcp.euler, v_ref_tcp=tcp.v,
        a_ref_tcp=tcp.a, aperture=tcp.aperture, grip_closed=tcp.grip_closed,
        hand_valid=tcp.hand.valid, keypoints_ref=tcp.hand.keypoints, object_ids=obj.object_ids,
        p_ref_obj=obj.p, q_ref_obj=obj.q, obj_observed=obj.observed, obj_source=obj.source,
        p_obj_tcp=p_obj_tcp, q_obj_tcp=q_obj_tcp, features=feats.values,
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


def segment_online(
    recording: Recording, *, templates: Templates | None = None, **settings: Any
) -> Labels:
    """The recording replayed at its own time stamps through an OnlineSegmenter (its
    ``settings``: update_s, settle_s, ...): its final segments, each with ``final_at``."""
    from handlfd.segmentation.online import OnlineSegmenter, replay

    online = OnlineSegmenter(lambda rec: process(rec).demonstration, templates, **settings)
    return replay(recording, online)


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


# -- adapting and running ---------------------------------------------------------------


def check_same_task(task_model: TaskModel, program: Program) -> None:
    """One sentence when a TP-GMM task model was learned on another task than the program."""
    wanted = [(s.skill, s.object) for s in program.steps]
    got = task_model.task
    if wanted != got:
        raise HandlfdError(
            "the TP-GMM model was learned on another task: "
            + " -> ".join(f"{a}({b})" for a, b in got)
            + "; this program is "
            + " -> ".join(f"{a}({b})" for a, b in wanted)
            + "."
        )


def motion_source(
    program: Program, motion: Motion, task_model: TaskModel | None = None
) -> MotionSource | None:
    """What moves the arm between contacts in ``program`` (None: the planner's motions)."""
    if motion == "planner":
        return None
    if motion == "tpgmm":
        if task_model is None:
            raise HandlfdError("--motion tpgmm needs --model MODEL (a task model: handlfd learn).")
        from handlfd.generalization.tpgmm import tpgmm_motions

        check_same_task(task_model, program)
        return tpgmm_motions(task_model, program)
    if motion != "dmp":
        raise HandlfdError(f"unknown motion {motion!r}; use one of {', '.join(MOTIONS)}.")
    if not any(s.motion is not None for s in program.steps):
        raise HandlfdError(
            "the program has no learned motions ('motion' in its steps): re-create it with "
            "`handlfd program REC` (with the sim extra: its DMPs need movement-primitives), "
            "or run with --motion planner."
        )
    from handlfd.generalization.dmp import dmp_motions

    return dmp_motions(program)


def adapt(
    source: Taught | Program,
    moves: Moves,
    *,
    motion: Motion = "dmp",
    task_model: TaskModel | None = None,
) -> Adapted:
    """The task moved: every object of ``moves`` shifted and turned before it starts (one
    sentence when it may not be moved so), and its motions. From a demonstration taught
    with its DMPs, each segment's DMP is also sent to its relocated goal and its end point
    reported (and the TP-GMM's, with ``task_model``)."""
    from handlfd.generalization.relocation import relocation_problems

    taught = source if isinstance(source, Taught) else None
    original = source.program if isinstance(source, Taught) else source
    if original is None:
        raise HandlfdError("no task program to adapt: teach the demonstration with its program.")
    problems = relocation_problems(original, moves)  # the web application's words too
    if problems:
        raise HandlfdError(problems[0])
    moved = original.relocated(moves)
    motions = motion_source(moved, motion, task_model)
    if taught is None or taught.dmps is None:  # no demonstration, or no DMPs learned
        return Adapted(original, moved, dict(moves), motion, motions)
    # The demonstrated motion of every segment as a DMP, sent to the relocated goals.
    from handlfd.generalization.relocation import adapt_with_dmps

    adaptation = adapt_with_dmps(taught.demo, taught.labels, original, moved, dmps=taught.dmps)
    dmp_errors = [a.error for a in adaptation]
    tpgmm_errors = None if task_model is None else _tpgmm_goal_errors(task_model, moved, adaptation)
    return Adapted(
        original,
        moved,
        dict(moves),
        motion,
        motions,
        dmp_errors,
        tpgmm_errors,
        [(a.dmp, a.generated) for a in adaptation],
    )


def _tpgmm_goal_errors(
    task_model: TaskModel, adapted: Program, adaptation: list[SegmentGoal]
) -> list[GoalError]:
    """Each step's TP-GMM end point against the relocated goal (eq. 3.7)."""
    import numpy as np

    from handlfd.generalization.relocation import GoalError
    from handlfd.generalization.tpgmm import program_frames
    from handlfd.geometry import transform_from_pq

    check_same_task(task_model, adapted)
    first = adaptation[0].dmp
    starts = [transform_from_pq(first.p[0], first.q[0])] + [a.goal for a in adaptation[:-1]]
    report = []
    for step, frames, a in zip(
        task_model, program_frames(adapted, starts), adaptation, strict=True
    ):
        m = step.model
        _, x = m.reproduce(frames[: m.n_frames])
        report.append(
            GoalError(step.skill, step.object, float(np.linalg.norm(x[-1] - a.goal[:3, 3])))
        )
    return report


def run(
    task: Adapted | Program,
    *,
    motion: Motion = "planner",
    task_model: TaskModel | None = None,
    scene: SceneConfig | None = None,
    video: Any = None,
) -> ExecutionResult:
    """A task program (moved or not) on the simulated arm; success: every object within 2
    cm of where the program leaves it. ``motion``/``task_model`` for a plain program; an
    adapted one brings its motions, and its goal errors become events of the result."""
    from handlfd.simulation.executor import simulate_program

    if isinstance(task, Adapted):
        program, motions, name = task.program, task.motions, task.motion
    else:
        program, motions, name = task, motion_source(task, motion, task_model), motion
    from handlfd.simulation.events import DmpGoalErrors, TpgmmGoalErrors

    result = simulate_program(program, scene=scene, video=video, motions=motions, motion_name=name)
    if isinstance(task, Adapted) and task.dmp_goal_errors is not None:
        result.events.append(DmpGoalErrors(t=0.0, segments=tuple(task.dmp_goal_errors)))
    if isinstance(task, Adapted) and task.tpgmm_goal_errors is not None:
        result.events.append(TpgmmGoalErrors(t=0.0, segments=tuple(task.tpgmm_goal_errors)))
    return result


def simulate(
    source: Taught | Demonstration,
    labels: Labels | None = None,
    *,
    mode: Literal["segmented", "replay"] = "segmented",
    motion: Motion = "planner",
    task_model: TaskModel | None = None,
    scene: SceneConfig | None = None,
    video: Any = None,
) -> ExecutionResult:
    """A demonstration reproduced on the simulated arm: its task program (``segmented``:
    a taught one's, or that of a processed demonstration and its ``labels``) or the
    demonstrated TCP path (``replay``); success: every object within 2 cm of where the
    demonstration left it."""
    from handlfd.simulation.executor import simulate_demonstration

    taught = source if isinstance(source, Taught) else None
    demo = taught.demo if taught is not None else source
    if mode == "replay":
        if motion != "planner":
            raise HandlfdError("--motion applies to segmented execution; replay follows the hand.")
        return simulate_demonstration(demo, None, scene=scene, video=video)  # type: ignore[arg-type]
    if mode != "segmented":
        raise HandlfdError(f"unknown mode {mode!r}; use replay or segmented.")
    made = taught.program if taught is not None else None
    if made is None:  # the program of the segments
        labels = taught.labels if taught is not None else labels
        if labels is None:
            raise HandlfdError("segmented execution needs the segments (run `handlfd segment`).")
        made, _ = program(demo, labels, motions=motion == "dmp")  # type: ignore[arg-type]
    motions = motion_source(made, motion, task_model)
    return simulate_demonstration(
        demo,  # type: ignore[arg-type]
        made,
        motions=motions,
        motion_name=motion,
        scene=scene,
        video=video,
    )


# -- run folders ------------------------------------------------------------------------


def write_adapted(
    stage: Path, adapted: Adapted, result: ExecutionResult, video: Any = None
) -> list[str]:
    """An adapted task's run into folder ``stage``: program.json (the moved program),
    dmp.png (the DMPs sent to their relocated goals, from a demonstration), execution.json,
    joint_trajectory.csv (and video.mp4); the names written."""
    from handlfd.simulation.executor import write_execution

    adapted.program.save(stage / "program.json")
    written = ["program.json"]
    if adapted.dmp_paths is not None:
        from handlfd.generalization.dmp import plot_dmps

        plot_dmps(adapted.dmp_paths, stage / "dmp.png")
        written.append("dmp.png")
    return written + write_execution(stage, result, video)


#: The bundled demonstration's relocation: cube 3 moved 8 cm, -5 cm and turned 25 degrees.
DEMO_MOVE: Moves = {3: (0.08, -0.05, 25.0)}


@dataclass(frozen=True)
class DemoRun:
    """What :func:`demo` made of the bundled demonstration (all of it is in its folder)."""

    summary: dict[str, Any]
    taught: Taught
    metrics: dict[str, float] | None  # the segments against the recording's true labels
    execution: ExecutionResult  # the segmented reproduction
    adapted: ExecutionResult  # the task with DEMO_MOVE
    moves: Moves


def demo(
    stage: Path,
    out: Path,
    *,
    step: Callable[[str], None] = _quiet,
    say: Say = _quiet,
) -> DemoRun:
    """The whole pipeline on the bundled demonstration, into folder ``stage`` (what it
    writes names the folder ``out``, where the caller puts it): the recording,
    demonstration.npz, processing.json and its plots, segments.json and its chart against
    the baselines, the segmented run (with its video), program.json, the task relocated by
    DEMO_MOVE in ``adapted/``, run.json and report.html. ``step`` is told each stage as it
    starts."""
    import json
    import shutil

    from handlfd.features.plots import write_all
    from handlfd.processing import DEMONSTRATION_FILE
    from handlfd.recording import summarize
    from handlfd.report import write_report
    from handlfd.simulation.executor import write_execution
    from handlfd.simulation.video import VideoRecorder, ensure_offscreen_gl

    step("inspect")
    shutil.copytree(bundled_demo_path(), stage / "recording")
    recording = read(stage / "recording")
    summary = summarize(recording)
    step("process")
    processed = process(recording, say=say)
    processed.report["source"] = str(out / "recording")  # not the staging folder's name
    processed.demonstration.save(stage / DEMONSTRATION_FILE)
    (stage / "processing.json").write_text(json.dumps(processed.report, indent=2) + "\n")
    step("plots")
    plots = write_all(processed, stage, recording.labels)
    step("segment")
    labels, metrics = _demo_segments(stage, recording, processed)
    made, dmps = program(processed.demonstration, labels, source="recording", say=say)
    taught = Taught(recording, processed, labels, made, dmps)
    step("simulate (video)")
    ensure_offscreen_gl()
    recorder = VideoRecorder()
    execution = simulate(taught, video=recorder)
    sim_files = write_execution(stage, execution, recorder)
    made.save(stage / "program.json")
    step("relocate an object")
    (stage / "adapted").mkdir()
    moved = adapt(taught, DEMO_MOVE)
    moved_video = VideoRecorder()
    adapted = run(moved, video=moved_video)
    adapted_files = write_adapted(stage / "adapted", moved, adapted, moved_video)
    info = _demo_run_info(
        summary, metrics, (execution, adapted), [p.name for p in plots], (sim_files, adapted_files)
    )
    (stage / "run.json").write_text(json.dumps(info, indent=2) + "\n")
    step("report")
    write_report(stage, title=out.name)
    return DemoRun(
        {**summary, "source": str(out / "recording")},
        taught,
        metrics,
        execution,
        adapted,
        DEMO_MOVE,
    )


def _demo_run_info(
    summary: dict[str, Any],
    metrics: dict[str, float] | None,
    runs: tuple[ExecutionResult, ExecutionResult],
    plots: list[str],
    files: tuple[list[str], list[str]],
) -> dict[str, Any]:
    """run.json of the demo: what ran on what, the results (the segmented run and the
    relocated one), every file written (the plots, each run's)."""
    execution, adapted = runs
    return {
        "command": "demo",
        "recording": "recording",
        "summary": {**summary, "source": "recording"},
        "segmentation": metrics,
        "execution": execution.to_json(),
        "outputs": [
            "demonstration.npz",
            "processing.json",
            *plots,
            "segments.json",
            "segments.png",
            "segmentation_methods.png",
            *files[0],
            "program.json",
            *(f"adapted/{f}" for f in files[1]),
            "report.html",
        ],
        "relocation": {
            "moves": {str(k): list(v) for k, v in DEMO_MOVE.items()},
            "execution": adapted.to_json(),
        },
    }


def _demo_segments(
    stage: Path, recording: Recording, processed: Processed
) -> tuple[Labels, dict[str, float] | None]:
    """The demo's segments (segments.json, segments.png), the baselines beside them
    (segmentation_methods.png) and their scores against the recording's true labels."""
    from handlfd.features.plots import plot_features
    from handlfd.recording import Labels, write_labels
    from handlfd.segmentation.metrics import evaluate
    from handlfd.segmentation.plots import plot_segmentations

    found = segment(processed.demonstration)
    labels = Labels(found.segments, recording="recording", extra=found.extra)
    write_labels(labels, stage / "segments.json")
    plot_features(processed, stage / "segments.png", labels)
    rows = [("ground truth", recording.labels), ("handlfd (hmm)", labels)]
    for method in ("rules", "finger", "proximity"):
        rows.append((method, segment(processed.demonstration, method=method)))
    plot_segmentations(rows, stage / "segmentation_methods.png", title="bundled demonstration")
    metrics = evaluate(recording.labels, labels) if recording.labels is not None else None
    return labels, metrics


def bundled_demo_path() -> Path:
    """The recording shipped with the package (scenario 1, realistic noise)."""
    from importlib import resources

    return Path(str(resources.files("handlfd").joinpath("data", "demo")))
