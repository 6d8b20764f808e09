"""The task on the robot: adapted to moved objects (relocation, generated motions), run on
the simulated arm, and written into a run folder."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from handlfd.errors import HandlfdError
from handlfd.workflow.taught import MOTIONS, Adapted, Motion, Moves, Taught
from handlfd.workflow.teach import program

if TYPE_CHECKING:
    from handlfd.generalization.relocation import GoalError, SegmentGoal
    from handlfd.generalization.tpgmm import TaskModel
    from handlfd.processing import Demonstration
    from handlfd.recording import Labels
    from handlfd.simulation.executor import ExecutionResult, MotionSource
    from handlfd.simulation.scene import SceneConfig
    from handlfd.skills.program import Program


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
