"""What every group of verbs shares: the application, consoles, options, printing."""

from __future__ import annotations

import copy
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer
import typer.core
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table
from rich.text import Text

from handlfd.errors import HandlfdError


def bundled_demo_path() -> Path:
    """The bundled demonstration recording (:func:`handlfd.workflow.bundled_demo_path`),
    its stage loaded when asked for: ``handlfd --help`` loads no numerical module."""
    from handlfd.workflow import bundled_demo_path as path

    return path()


class LiteralGroup(typer.core.TyperGroup):
    """The command tree whose help shows every text as written.

    Typer's rich help reads help texts as console markup, so that a bracketed lowercase unit
    ("[m]", "[deg]", "[x, y, z]") vanished; the texts of every verb, group and option are
    escaped here, once, as the tree is built. Flags get no type column ("--help <bool>"):
    their names say all.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        _literal_help(self)

    def get_params(self, ctx: Any) -> list[Any]:
        # Typer appends the completion options after the tree is built.
        params = super().get_params(ctx)
        for param in params:
            _literal_param(param)
        return params


def _literal_help(command: Any) -> None:
    """Escape the help texts of ``command`` and of everything under it, in place (once)."""
    if getattr(command, "_handlfd_literal", False):
        return
    command._handlfd_literal = True
    for attr in ("help", "short_help", "epilog"):
        if getattr(command, attr, None):
            setattr(command, attr, escape(getattr(command, attr)))
    help_option = command.get_help_option(typer.Context(command, **command.context_settings))
    for param in [*command.params, *([help_option] if help_option is not None else [])]:
        _literal_param(param)
    for sub in getattr(command, "commands", {}).values():
        _literal_help(sub)


def _literal_param(param: Any) -> None:
    """Escape an option's help text (once); a flag gets no type column."""
    if getattr(param, "_handlfd_literal", False):
        return
    param._handlfd_literal = True
    if getattr(param, "help", None):
        param.help = escape(param.help)
    if getattr(param, "is_flag", False) and not getattr(param, "count", False):
        param.metavar = ""
    kind = getattr(param, "type", None)  # click's type (typer < 0.29, as pinned)
    repeated = getattr(param, "multiple", False) or getattr(param, "nargs", 1) == -1
    if kind is not None and repeated and not hasattr(kind, "choices"):
        # A repeatable value reads as its element's type and "...", not as the bare type.
        if param.param_type_name == "option":
            param.metavar = param.metavar or f"<{_type_word(kind)}>..."
        else:  # an argument's type column is its type's metavar (a copy: types are shared)
            shown = f"<{_type_word(kind)}>..."
            param.type = copy.copy(kind)
            param.type.get_metavar = lambda *args, shown=shown, **kwargs: shown


def _type_word(kind: Any) -> str:
    """The word a value's (click) type reads as: path, str, int, float."""
    name = str(getattr(kind, "name", "str"))
    return {"text": "str", "integer": "int", "float": "float"}.get(name, name)


app = typer.Typer(
    name="handlfd",
    cls=LiteralGroup,
    help="Teach a robot table-top manipulation by showing it with your hand.\n\n"
    "Exit status: 0 success, 2 bad input (one sentence on stderr), 3 the simulated task "
    "ran and failed, 1 internal error.",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    rich_markup_mode="rich",
)


# Everything handlfd prints goes through these two consoles, and they read no markup: a
# bracketed unit in a table header ("final [m]"), a note or an error sentence ("'position'
# [x, y, z]") is shown as written. What is styled is styled with rich.text.Text.
out_console = Console(markup=False)


err_console = Console(stderr=True, markup=False)


def styled(*parts: str | tuple[str, str]) -> Text:
    """A line of plain strings and (text, style) pairs, e.g. ``styled(("note:", "bold"), " x")``."""
    return Text.assemble(*parts)


class HandFilter(StrEnum):
    adaptive = "adaptive"
    butterworth = "butterworth"


class Noise(StrEnum):
    clean = "clean"
    realistic = "realistic"
    harsh = "harsh"


def _progress() -> Progress:
    return Progress(
        TextColumn("{task.description}", style="bold", markup=False),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err_console,
        transient=False,
    )


def _note(text: str) -> None:
    """A note on stderr (how the reference frame was found, an optional package missing)."""
    err_console.print(f"note: {text}")


def _process_noted(recording: Any, config: Any = None) -> Any:
    """Process a recording; say once on stderr how its reference frame was found when it is
    not marker 0's (a recording without marker 0, or without any marker)."""
    from handlfd import workflow

    return workflow.process(recording, config, say=_note)


def _fmt(value: float | None, unit: str = "", digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}{unit}"


def _print_summary(summary: dict[str, Any]) -> None:
    hand = summary["hand"]
    markers = summary["markers"]
    head = Table(title=f"recording {summary['source']}", show_header=False, box=None)
    head.add_row("duration", f"{summary['duration_s']:.2f} s")
    head.add_row("hand samples", f"{hand['samples']} at {_fmt(hand['rate_hz'], ' Hz')}")
    head.add_row("hand keypoints missing", f"{100 * hand['keypoints_missing_share']:.1f} %")
    head.add_row("samples without B, I or T", str(hand["samples_without_B_I_T"]))
    head.add_row(
        "marker rows",
        f"{markers['rows_coordinate_frame']} poses, {markers['rows_object_trajectory']} positions "
        f"at {_fmt(markers['rate_hz'], ' Hz')}",
    )
    out_console.print(head)
    table = Table(title="markers")
    for col in ("marker", "role", "pose seen", "position seen", "longest gap"):
        table.add_column(col, justify="right" if col != "role" else "left")
    for m, info in summary["markers"]["per_marker"].items():
        table.add_row(
            m,
            info["role"],
            f"{100 * info['pose_seen_share']:.1f} %",
            f"{100 * info['position_seen_share']:.1f} %",
            f"{info['longest_gap_s']:.2f} s",
        )
    out_console.print(table)
    repairs = {k: v for k, v in summary["repairs"].items() if v}
    if repairs:
        rt = Table(title="repaired into missing observations")
        rt.add_column("glitch")
        rt.add_column("count", justify="right")
        for k, v in repairs.items():
            rt.add_row(k.replace("_", " "), str(v))
        out_console.print(rt)
    labels = summary["labels"]
    if labels:
        out_console.print(
            f"labels: {labels['segments']} segments: " + " -> ".join(map(str, labels["sequence"]))
        )
    for limit in summary["limits"]:
        err_console.print(styled(("note:", "bold"), f" {limit}"))
    for problem in summary["problems"]:
        err_console.print(styled(("problem:", "bold red"), f" {problem}"))


#: The columns of a segment in what ``segment`` (its table) and ``record --live`` (a line
#: each) print.
SEGMENT_COLUMNS = ("#", "skill", "object", "start [s]", "end [s]", "score")


def segment_cells(n: int, seg: Any) -> tuple[str, ...]:
    """Segment ``n``'s cells under SEGMENT_COLUMNS: its skill (or state), object, start and
    end [s], score."""
    label = str(seg.skill) if seg.skill is not None else str(seg.extra.get("state"))
    if seg.unknown:  # no skill explains it
        label = f"unknown (nearest: {label})"
    score = str(seg.extra.get("score", ""))
    return str(n), label, str(seg.object), f"{seg.start:.2f}", f"{seg.end:.2f}", score


def _print_processing(report: dict[str, Any], out: Path) -> None:
    hand = report["hand"]
    ref = report["reference"]
    table = Table(title=f"processed -> {out}", show_header=False, box=None)
    table.add_row(
        "time base",
        f"{report['time_base']['samples']} samples at {report['time_base']['rate_hz']:g} Hz",
    )
    if ref["kind"] == "marker0":
        table.add_row(
            "reference marker 0",
            f"{ref['observations']} observations, {ref['outliers']} outliers, "
            f"spread {1000 * ref['position_spread_m']:.1f} mm / "
            f"{ref['rotation_spread_deg']:.2f} deg",
        )
    else:
        table.add_row(
            "reference frame",
            "the table plane of the object markers"
            if ref["kind"] == "table_plane"
            else "the camera frame, z up (no marker)",
        )
    table.add_row(
        "hand",
        f"{hand['deformations_removed']} deformed keypoints removed, "
        f"{hand['keypoints_not_estimated']} not estimated, "
        f"longest gap {hand['longest_gap_s']:.2f} s",
    )
    for marker, info in report["objects"].items():
        table.add_row(
            f"object {marker}",
            f"seen {100 * info['seen_share']:.1f} %, {info['position_outliers']} position / "
            f"{info['orientation_outliers']} orientation outliers, "
            f"longest gap {info['longest_gap_s']:.2f} s, "
            f"filled from the hand {info['filled_from_hand_s']:.2f} s, "
            f"missing {info['missing_s']:.2f} s",
        )
    out_console.print(table)


class Method(StrEnum):
    hmm = "hmm"
    rules = "rules"
    finger = "finger"
    proximity = "proximity"


class Search(StrEnum):
    optimal = "optimal"
    greedy = "greedy"


def _refuse_existing(path: Path, force: bool) -> None:
    from handlfd.errors import OutputExistsError

    if path.exists() and not force:
        raise OutputExistsError(
            f"{path} exists; choose another --out or pass --force to replace it."
        )


class Mode(StrEnum):
    segmented = "segmented"
    replay = "replay"


class Motion(StrEnum):
    planner = "planner"
    dmp = "dmp"
    tpgmm = "tpgmm"


MOTION_HELP = (
    "What moves the arm between contacts: planner (straight motions), dmp (the demonstrated "
    "motion of each segment as a DMP) or tpgmm (a task model from handlfd learn, --model). "
    "All keep 2 cm from the cubes they do not handle."
)

# -- options that several verbs take: declared once, so that their help reads the same

RecArg = Annotated[Path, typer.Argument(metavar="REC", help="Recording folder.")]
RecOrProgramArg = Annotated[
    Path, typer.Argument(metavar="REC|PROGRAM", help="Recording folder or program.json.")
]
RunOut = Annotated[Path, typer.Option("--out", "-o", help="Run folder (created).")]
RecordingOut = Annotated[Path, typer.Option("--out", "-o", help="Recording folder (created).")]
ForceRun = Annotated[bool, typer.Option(help="Replace an existing run folder.")]
ForceRecording = Annotated[bool, typer.Option(help="Replace an existing recording folder.")]
AxisRemapOption = Annotated[
    str | None, typer.Option(help="Camera axis remap while reading: 'thesis' (eq. 3.1).")
]
MotionOption = Annotated[Motion, typer.Option(help=MOTION_HELP)]
TemplatesOption = Annotated[
    Path | None,
    typer.Option(help="Template file or folder (default: the templates shipped with handlfd)."),
]


def _scene_config(base: str | None, robot: Path | None, flange_site: str = "attachment_site"):  # type: ignore[no-untyped-def]
    import os

    from handlfd.simulation.scene import SceneConfig

    kwargs: dict[str, Any] = {}
    if base:
        try:
            parts = [float(x) for x in base.split(",")]
        except ValueError:
            raise HandlfdError(
                f"--base {base!r} must be X,Y[,YAW_DEG] in metres and degrees."
            ) from None
        if len(parts) not in (2, 3):
            raise HandlfdError(f"--base {base!r} must be X,Y[,YAW_DEG].")
        kwargs["base_xyz"] = (parts[0], parts[1], 0.0)
        if len(parts) == 3:
            import math

            kwargs["base_yaw"] = math.radians(parts[2])
    if robot is not None:
        path = robot
        if not path.is_absolute() and not path.exists() and os.environ.get("MENAGERIE_ROOT"):
            path = Path(os.environ["MENAGERIE_ROOT"]) / path
        kwargs["robot_xml"] = str(path)
        kwargs["flange_site"] = flange_site
    return SceneConfig(**kwargs)


def write_execution(stage: Path, result: Any, video: Any) -> list[str]:
    """execution.json, joint_trajectory.csv (and video.mp4) of a run into ``stage``."""
    from handlfd.simulation.executor import write_execution as write

    return write(stage, result, video)


def _task_model(model: Path | None) -> Any:
    """The TP-GMM task model of ``--model`` (None without)."""
    if model is None:
        return None
    from handlfd.generalization.tpgmm import load_task_model

    return load_task_model(model)


def _templates(
    templates: Path | None, segments: Path | None = None, source: Path | None = None
) -> Any:
    """The templates of ``--templates`` (None without: the shipped ones); one sentence when
    nothing is segmented with them (``--segments`` given, or a program as ``source``)."""
    if templates is None:
        return None
    if segments is not None:
        raise HandlfdError("--templates segments the recording; with --segments drop one of them.")
    if source is not None and source.suffix == ".json":
        raise HandlfdError("--templates segments a recording (REC); a program is already cut.")
    from handlfd.segmentation.api import load_templates

    return load_templates(templates)


def _teach(rec: Path, segments: Path | None = None, templates: Any = None) -> Any:
    """A recording taught: processed, segmented (unless ``segments`` are given; with
    ``templates``, loaded ones, or the shipped ones), its task program with the segments'
    DMPs."""
    from handlfd import workflow
    from handlfd.recording import read_labels, read_recording

    return workflow.teach(
        read_recording(rec),
        segments=read_labels(segments) if segments is not None else None,
        templates=templates,
        source=str(rec),
        say=_note,
    )


#: How a relocation is typed (``--move`` of adapt and batch, read by :func:`_parse_moves`).
MOVE_METAVAR = "<ID=DX,DY[,DYAW]>"


def _parse_moves(moves: list[str]) -> dict[int, tuple[float, float, float]]:
    out: dict[int, tuple[float, float, float]] = {}
    for m in moves:
        try:
            key, _, value = m.partition("=")
            parts = [float(x) for x in value.split(",")]
            if len(parts) not in (2, 3):
                raise ValueError
            out[int(key)] = (parts[0], parts[1], parts[2] if len(parts) == 3 else 0.0)
        except ValueError:
            raise HandlfdError(
                f"--move {m!r} must be ID=DX,DY[,DYAW_DEG], e.g. 3=0.05,-0.02,30 (metres, degrees)."
            ) from None
    return out


def _print_execution(result: Any, out: Path) -> None:
    """A run on the simulated arm: where every object ended, its path, what each step ran
    and what happened (the events worth a line)."""
    from handlfd.simulation.events import Clearance, PhaseStart

    table = Table(
        title=styled(
            f"{result.mode} execution -> {out}: ",
            ("success", "green") if result.success else ("failed", "red"),
        )
    )
    for col in ("object", "final [m]", "expected [m]", "error [mm]"):
        table.add_column(col)
    for marker, info in result.objects.items():
        table.add_row(
            marker,
            " ".join(f"{v:.3f}" for v in info["final_position"]),
            " ".join(f"{v:.3f}" for v in info["expected_position"]),
            f"{1000 * info['error_m']:.1f}",
        )
    out_console.print(table)
    out_console.print(
        f"TCP path {result.path_length_m:.3f} m, simulated {result.sim_time_s:.1f} s "
        f"in {result.wall_time_s:.1f} s"
    )
    travels = [
        e.generated for e in result.events if isinstance(e, PhaseStart) and e.generated is not None
    ]
    if travels:
        out_console.print(f"  generated motions: {sum(travels)} of {len(travels)} travels")
    for st in result.steps:
        for line in _step_lines(st):
            out_console.print(line)
    clearances = [e for e in result.events if isinstance(e, Clearance)]
    if clearances:
        worst = min(clearances, key=lambda e: e.least_m)
        out_console.print(
            f"  least clearance to cubes not handled: {1000 * worst.least_m:.1f} mm "
            f"({worst.phase} {worst.object}; {len(clearances)} motions measured)"
        )
    for e in result.events:
        line = _event_line(e)
        if line is not None:
            out_console.print(line)


def _step_lines(st: Any) -> list[str | Text]:
    """What a program step's record (a StepRecord) is worth saying: a generated motion bent
    or replaced, the step's goal not reached."""
    lines: list[str | Text] = []
    motion = st.motion or ""
    if motion.endswith("(corrected)"):
        lines.append(
            f"  step {st.step} ({st.what}): its generated motion ended "
            f"{1000 * st.generated_end_error_m:.1f} mm from the goal: bent onto it"
        )
    elif st.motion_note:
        lines.append(
            f"  step {st.step} ({st.what}): the planner's motion instead of the "
            f"generated one: {st.motion_note}"
        )
    if not st.reached:
        lines.append(
            styled(
                "  ",
                (f"step {st.step} ({st.what}) did not reach its goal", "red"),
                f": the TCP came no nearer than {1000 * st.end_error_m:.1f} mm",
            )
        )
    return lines


def _event_line(e: Any) -> str | None:
    """The line an event (a handlfd.simulation.events.Event) gets, None for the ones not
    printed one by one (phase starts, clearances)."""
    from handlfd.simulation import events as ev

    match e:
        case ev.PhaseStart() | ev.Clearance():
            return None
        case ev.DmpGoalErrors():
            worst = max(s.goal_error_m for s in e.segments)
            return (
                f"  DMPs of {len(e.segments)} segments reach their relocated goals "
                f"within {1000 * worst:.2f} mm"
            )
        case ev.TpgmmGoalErrors():
            return "  TP-GMM end points from the relocated goals: " + ", ".join(
                f"{s.skill} {1000 * s.goal_error_m:.1f} mm" for s in e.segments
            )
        case ev.CorrectivePush():
            leaned = (
                f", the fingers leaned {e.leaned_deg:.0f} deg towards the robot base to reach it"
                if e.leaned_deg
                else ""
            )
            return (
                f"  {e.t:.2f} s: cube {e.object} pushed {1000 * e.error_m:.1f} mm off "
                f"its target: pushed again (attempt {e.attempt}{leaned})"
            )
        case ev.CorrectivePlace():
            return (
                f"  {e.t:.2f} s: cube {e.object} pushed {1000 * e.error_m:.1f} mm off "
                "its target, where no push can correct it: picked up and set down on it"
            )
        case ev.PushReplanned():
            return (
                f"  {e.t:.2f} s: cube {e.object} is {1000 * e.moved_m:.1f} mm from where the "
                "plan expects it: its push planned again from there"
            )
        case ev.PushResult():
            return (
                f"  {e.t:.2f} s: cube {e.object} pushed to within "
                f"{1000 * e.error_m:.1f} mm of its target"
                + (f" after {e.corrections} correction(s)" if e.corrections else "")
            )
        case ev.ClampedToReach() | ev.PushLeaned():
            return f"  {e.t:.2f} s: {e.sentence()}"
        case ev.CorrectionOutOfReach():
            return (
                f"  {e.t:.2f} s: cube {e.object}: no {e.correction} (out of the arm's "
                "reach from its base)"
            )
        case ev.CorrectionBlocked():
            return (
                f"  {e.t:.2f} s: cube {e.object}: no {e.correction} ({e.reason}); "
                f"left {1000 * e.error_m:.0f} mm off"
            )
        case ev.GraspRetry():
            return (
                f"  {e.t:.2f} s: grasp of cube {e.object} does not hold ({e.reason}): "
                f"grasping again (attempt {e.attempt})"
            )
    return f"  {e.t:.2f} s: {e.name}"
