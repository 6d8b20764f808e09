"""Verbs that turn a demonstration into robot motion: program, simulate, learn, adapt."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from handlfd.cli.common import (
    MOVE_METAVAR,
    ForceRun,
    Mode,
    Motion,
    MotionOption,
    RecArg,
    RecOrProgramArg,
    RunOut,
    TemplatesOption,
    _note,
    _parse_moves,
    _print_execution,
    _progress,
    _refuse_existing,
    _scene_config,
    _task_model,
    _teach,
    _templates,
    app,
    out_console,
    write_execution,
)
from handlfd.errors import HandlfdError

# -- simulate's options

ModeOption = Annotated[
    Mode, typer.Option(help="segmented (skills) or replay (the raw trajectory).")
]
SegmentsToRun = Annotated[
    Path | None, typer.Option(help="Segments to execute (default: segment the recording now).")
]
Base = Annotated[
    str | None, typer.Option(help="Robot base X,Y[,YAW_DEG] in the reference frame [m, deg].")
]
Robot = Annotated[
    Path | None,
    typer.Option(
        help="Another MJCF arm (site tcp, joints joint1..7, fingers); "
        "relative paths are looked up in $MENAGERIE_ROOT."
    ),
]
FlangeSite = Annotated[
    str, typer.Option(help="Site of --robot where handlfd's gripper is attached.")
]
TaskModel = Annotated[
    Path | None, typer.Option(help="TP-GMM task model (handlfd learn) for --motion tpgmm.")
]


@app.command()
def simulate(
    rec: RecOrProgramArg,
    out: RunOut,
    mode: ModeOption = Mode.segmented,
    segments: SegmentsToRun = None,
    video: Annotated[bool, typer.Option(help="Render video.mp4 (640x480, offscreen).")] = False,
    base: Base = None,
    robot: Robot = None,
    flange_site: FlangeSite = "attachment_site",
    motion: MotionOption = Motion.planner,
    model: TaskModel = None,
    force: ForceRun = False,
    templates: TemplatesOption = None,
) -> None:
    """Reproduce the demonstration on the simulated KUKA iiwa 14 (MuJoCo physics)."""
    from handlfd.simulation.video import VideoRecorder, ensure_offscreen_gl

    ensure_offscreen_gl()
    scene = _scene_config(base, robot, flange_site)
    _check_base(base, scene)
    task_model = _task_model(model)
    tpl = _templates(templates, segments, rec)
    if motion != Motion.planner and mode == Mode.replay:
        raise HandlfdError("--motion applies to segmented execution; replay follows the hand.")
    recorder = VideoRecorder() if video else None
    how = {"motion": motion, "task_model": task_model, "scene": scene, "recorder": recorder}
    if rec.suffix == ".json":  # a task program
        result = _simulate_program(rec, out, force, **how)
    else:
        result = _simulate_recording(
            rec, out, force, mode=mode, segments=segments, templates=tpl, **how
        )
    _print_execution(result, out)
    if not result.success:
        raise typer.Exit(3)


def _check_base(base: str | None, scene: Any) -> None:
    """``--base`` of finite numbers (a NaN base leaves the physics diverging for ever)."""
    import math

    values = [*(scene.base_xyz or ()), scene.base_yaw]
    if not all(math.isfinite(v) for v in values):
        raise HandlfdError(
            f"--base {base!r} must be finite numbers X,Y[,YAW_DEG] in metres and degrees."
        )


def _simulate_program(  # type: ignore[no-untyped-def]
    path: Path, out: Path, force: bool, *, motion: Motion, task_model, scene, recorder
) -> Any:
    """The task program ``path`` run; the program and its execution into the run folder."""
    from handlfd import workflow
    from handlfd.outputs import staged_output
    from handlfd.skills.program import Program

    program = Program.load(path)
    with staged_output(out, force=force) as stage, _progress() as bar:
        task = bar.add_task("simulating the program", total=1)
        result = workflow.run(
            program, motion=motion.value, task_model=task_model, scene=scene, video=recorder
        )
        program.save(stage / "program.json")
        write_execution(stage, result, recorder)
        bar.advance(task)
    return result


def _simulate_recording(  # type: ignore[no-untyped-def]
    rec: Path,
    out: Path,
    force: bool,
    *,
    mode: Mode,
    segments: Path | None,
    motion: Motion,
    task_model,
    scene,
    recorder,
    templates=None,
) -> Any:
    """The recording ``rec`` taught (its ``segments``, or segmented now) and run in ``mode``;
    the demonstration, the segments (segmented) and the execution into the run folder."""
    from handlfd import workflow
    from handlfd.outputs import staged_output
    from handlfd.processing import DEMONSTRATION_FILE
    from handlfd.recording import read_labels, read_recording, write_labels

    recording = read_recording(rec)
    with staged_output(out, force=force) as stage, _progress() as bar:
        task = bar.add_task("processing and segmenting", total=3)
        taught = workflow.teach(
            recording,
            segments=read_labels(segments) if segments is not None else None,
            templates=templates,
            with_program=mode == Mode.segmented,
            motions=motion == Motion.dmp,
            source=str(rec),
            say=_note,
        )
        taught.processed.demonstration.save(stage / DEMONSTRATION_FILE)
        if mode == Mode.segmented:
            write_labels(taught.labels, stage / "segments.json")
        bar.update(task, advance=1, description="simulating")
        result = workflow.simulate(
            taught,
            mode=mode.value,  # type: ignore[arg-type]
            motion=motion.value,
            task_model=task_model,
            scene=scene,
            video=recorder,
        )
        bar.update(task, advance=1, description="writing")
        write_execution(stage, result, recorder)
        bar.advance(task)
    return result


@app.command("program")
def program_cmd(
    rec: RecArg,
    out: Annotated[Path, typer.Option("--out", "-o", help="program.json to write.")],
    segments: Annotated[
        Path | None, typer.Option(help="Segments to use (default: segment the recording now).")
    ] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing program file.")] = False,
    templates: TemplatesOption = None,
) -> None:
    """Turn a demonstration into an editable task program (skills with reusable parameters)."""
    _refuse_existing(out, force)
    tpl = _templates(templates, segments)
    with _progress() as bar:
        task = bar.add_task("processing and segmenting", total=1)
        program = _teach(rec, segments, tpl).program
        bar.advance(task)
    program.save(out)
    table = Table(title=f"task program -> {out}")
    for col in ("#", "skill", "object", "parameters"):
        table.add_column(col)
    for i, step in enumerate(program.steps, 1):
        table.add_row(str(i), step.skill, str(step.object), ", ".join(step.params.names()))
    out_console.print(table)


@app.command("learn")
def learn_cmd(
    recordings: Annotated[
        list[Path], typer.Argument(metavar="REC...", help="Demonstrations of one task (>= 2).")
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Model folder (created).")],
    force: Annotated[bool, typer.Option(help="Replace an existing model folder.")] = False,
    templates: TemplatesOption = None,
) -> None:
    """Learn a TP-GMM per skill from several demonstrations of the same task."""
    from handlfd import workflow
    from handlfd.generalization.tpgmm import learn_task_model, save_task_model
    from handlfd.outputs import staged_output
    from handlfd.recording import read_recording

    if len(recordings) < 2:
        raise HandlfdError("learn needs at least two demonstrations of the task; got one.")
    tpl = _templates(templates)
    with _progress() as bar:
        task = bar.add_task("processing and segmenting", total=len(recordings))
        runs = []
        for rec in recordings:
            taught = workflow.teach(
                read_recording(rec), templates=tpl, with_program=False, say=_note
            )
            runs.append((rec, taught.demo, taught.labels))
            bar.advance(task)
    steps = learn_task_model(runs)
    with staged_output(out, force=force) as stage:
        save_task_model(stage, steps)
    table = Table(title=f"TP-GMM task model -> {out}")
    for col in ("#", "skill", "object", "frames", "components", "training error [mm]"):
        table.add_column(col)
    for i, s in enumerate(steps, 1):
        table.add_row(
            str(i),
            s.skill,
            str(s.object),
            str(s.model.n_frames),
            str(s.model.priors.size),
            f"{1000 * s.training_error_m:.1f}",
        )
    out_console.print(table)


@app.command("adapt")
def adapt_cmd(
    source: RecOrProgramArg,
    move: Annotated[
        list[str],
        typer.Option(
            "--move",
            metavar=MOVE_METAVAR,
            help="ID=DX,DY[,DYAW_DEG]: move object ID by DX, DY [m] and turn it [deg]; repeatable.",
        ),
    ],
    out: RunOut,
    video: Annotated[bool, typer.Option(help="Render video.mp4.")] = False,
    model: Annotated[
        Path | None,
        typer.Option(help="TP-GMM task model (handlfd learn) to generalize with beside the DMPs."),
    ] = None,
    motion: MotionOption = Motion.dmp,
    force: ForceRun = False,
    base: Base = None,
    robot: Robot = None,
    flange_site: FlangeSite = "attachment_site",
    segments: SegmentsToRun = None,
    templates: TemplatesOption = None,
) -> None:
    """Move objects and run the task again: the adapted program, its execution, its video."""
    from handlfd.outputs import staged_output
    from handlfd.simulation.video import VideoRecorder, ensure_offscreen_gl
    from handlfd.skills.program import Program

    ensure_offscreen_gl()
    moves = _adapt_moves(move, source, model, segments)
    task_model = _task_model(model)
    tpl = _templates(templates, segments, source)
    scene = _scene_config(base, robot, flange_site)
    with staged_output(out, force=force) as stage, _progress() as bar:
        task = bar.add_task("adapting", total=2)
        is_program = source.suffix == ".json"
        taught = Program.load(source) if is_program else _teach(source, segments, tpl)
        recorder = VideoRecorder() if video else None
        result = _adapt_into(
            stage, taught, moves, recorder, bar, task, task_model, motion, scene=scene
        )
    _print_execution(result, out)
    if not result.success:
        raise typer.Exit(3)


def _adapt_moves(
    move: list[str], source: Path, model: Path | None, segments: Path | None
) -> dict[int, tuple[float, float, float]]:
    """The parsed ``--move`` values, refused before anything is taught when they are no
    numbers, or when an option asks for a recording and a program is given."""
    from handlfd.generalization.relocation import move_value_problems

    moves = _parse_moves(move)
    for problem in move_value_problems(moves):  # before the demonstration is taught
        raise HandlfdError(problem)
    if model is not None and source.suffix == ".json":
        raise HandlfdError("--model needs the recording (REC), not a program: give REC.")
    if segments is not None and source.suffix == ".json":
        raise HandlfdError("--segments cut a recording (REC); a program is already cut.")
    return moves


def _adapt_into(  # type: ignore[no-untyped-def]
    stage: Path,
    taught,
    moves,
    recorder,
    bar,
    task,
    task_model=None,
    motion: Motion = Motion.dmp,
    scene=None,
) -> Any:
    """The task (a taught demonstration or a program) adapted to ``moves`` and run: the
    adapted program, the DMPs' plot (from a demonstration), the execution into ``stage``."""
    from handlfd import workflow

    adapted = workflow.adapt(taught, moves, motion=motion.value, task_model=task_model)
    bar.update(task, advance=1, description="simulating the adapted task")
    result = workflow.run(adapted, scene=scene, video=recorder)
    workflow.write_adapted(stage, adapted, result, recorder)
    bar.advance(task)
    return result
