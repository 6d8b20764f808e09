"""The ``handlfd`` command: a thin layer over the stages.

Exit status: 0 success, 2 bad input (one sentence on stderr), 1 internal error.
Progress bars and messages go to stderr; results (tables, JSON) to stdout.
"""

from __future__ import annotations

import json
import shutil
import sys
from enum import StrEnum
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from handlfd.errors import HandlfdError

app = typer.Typer(
    name="handlfd",
    help="Teach a robot table-top manipulation by showing it with your hand.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
out_console = Console()
err_console = Console(stderr=True)


class HandFilter(StrEnum):
    adaptive = "adaptive"
    butterworth = "butterworth"


class Noise(StrEnum):
    clean = "clean"
    realistic = "realistic"
    harsh = "harsh"


def _progress() -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err_console,
        transient=False,
    )


# ---------------------------------------------------------------------------
# synth


@app.command()
def synth(
    what: Annotated[
        str,
        typer.Argument(
            metavar="SCENARIO|SEQUENCE|templates",
            help="scenario1..scenario4, a skill sequence such as "
            "'pick_up@3,place,pick_up@5,stack@5:3' (rises are inserted when none is named), "
            "or 'templates' for the per-skill template sets.",
        ),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder (created).")],
    seed: Annotated[int, typer.Option(help="Seed of every random draw.")] = 0,
    noise: Annotated[
        Noise, typer.Option(help="Camera faults: clean, realistic or harsh.")
    ] = Noise.realistic,
    hand_rate: Annotated[
        float | None,
        typer.Option(
            "--hand-rate",
            help="Hand estimator rate [Hz], 4-30 typical (the thesis's: about 4). "
            "Default 15; for 'templates' each recording draws one from 4-30.",
        ),
    ] = None,
    marker_rate: Annotated[
        float, typer.Option("--marker-rate", help="Marker tracker rate [Hz].")
    ] = 30.0,
    speed: Annotated[
        float | None, typer.Option(help="Demonstrator speed factor (drawn from 0.5-1.5 if unset).")
    ] = None,
    objects: Annotated[
        str | None, typer.Option(help="Marker ids of the cubes, e.g. '3,4,5' (drawn if unset).")
    ] = None,
    without: Annotated[
        list[str] | None,
        typer.Option(
            "--without",
            help="Switch off a noise component (repeatable): keypoint_noise, deformation, "
            "keypoint_nans, marker_noise, marker_oscillation, orientation_outliers, "
            "marker_dropouts, reference_dropouts, timing_jitter.",
        ),
    ] = None,
    plus: Annotated[
        list[str] | None,
        typer.Option(
            "--with",
            help="Switch on a noise component (repeatable), e.g. sparse_markers: the hand as "
            "optical motion capture sees it (markers on 8 keypoints, each lost at times).",
        ),
    ] = None,
    hand_scale: Annotated[
        float | None,
        typer.Option(help="Hand size against the model hand, e.g. 0.75 (drawn from 0.85-1.15)."),
    ] = None,
    camera_distance: Annotated[
        float | None,
        typer.Option(help="Camera distance from the table centre [m] (drawn from 0.55-0.95)."),
    ] = None,
    camera_elevation: Annotated[
        float | None,
        typer.Option(help="Camera elevation above the table [deg], 90: overhead (drawn 35-70)."),
    ] = None,
    per_skill: Annotated[int, typer.Option(help="Recordings per skill for 'templates'.")] = 9,
    force: Annotated[bool, typer.Option(help="Replace an existing output folder.")] = False,
) -> None:
    """Synthesize a demonstration (recording, labels.json, truth.npz) with ground truth."""
    from handlfd.outputs import staged_output
    from handlfd.synth import noise_preset, synthesize, synthesize_templates

    model = noise_preset(noise.value)
    try:
        model = model.without(*(without or ())).plus(*(plus or ()))
    except ValueError as exc:
        raise HandlfdError(f"--without/--with: {exc}.") from None
    if what.strip().lower() == "templates":
        from handlfd.synth.scenarios import TEMPLATE_CONTEXTS

        if per_skill < 1:
            raise HandlfdError("--per-skill must be at least 1.")
        total = per_skill * len(TEMPLATE_CONTEXTS)
        with staged_output(out, force=force) as stage, _progress() as bar:
            task = bar.add_task("synthesizing templates", total=total)
            paths = synthesize_templates(
                stage,
                per_skill=per_skill,
                seed=seed,
                noise=model,
                hand_rate_hz=hand_rate,
                progress=lambda: bar.advance(task),
            )
            index = {
                "schema": "handlfd.template_set/1",
                "seed": seed,
                "noise": noise.value,
                "per_skill": per_skill,
                "recordings": [str(p.relative_to(stage)) for p in paths],
            }
            (stage / "index.json").write_text(json.dumps(index, indent=2) + "\n")
        err_console.print(f"wrote {len(paths)} labelled recordings to {out}")
        return
    ids = None
    if objects:
        try:
            ids = [int(x) for x in objects.split(",") if x.strip()]
        except ValueError:
            raise HandlfdError(
                f"--objects {objects!r} must be comma-separated marker ids, e.g. 3,4,5."
            ) from None
    demo = synthesize(
        what,
        seed=seed,
        noise=model,
        hand_rate_hz=hand_rate if hand_rate is not None else 15.0,
        marker_rate_hz=marker_rate,
        speed=speed,
        objects=ids,
        hand_scale=hand_scale,
        camera_distance_m=camera_distance,
        camera_elevation_deg=camera_elevation,
    )
    with staged_output(out, force=force) as stage:
        demo.write(stage)
    err_console.print(
        f"wrote {out}: {demo.recording.duration:.1f} s, {demo.recording.n_hand_samples} hand "
        f"samples, skills: {' -> '.join(str(s) for s in demo.labels.skills)}"
    )


# ---------------------------------------------------------------------------
# inspect
def _note(text: str) -> None:
    """A note on stderr (how the reference frame was found, an optional package missing)."""
    err_console.print(f"note: {escape(text)}")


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
        err_console.print(f"[bold]note:[/] {escape(limit)}")
    for problem in summary["problems"]:
        err_console.print(f"[bold red]problem:[/] {escape(problem)}")


@app.command()
def inspect(
    rec: Annotated[Path, typer.Argument(metavar="REC", help="Recording folder.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    axis_remap: Annotated[
        str | None, typer.Option(help="Camera axis remap while reading: 'thesis' (eq. 3.1).")
    ] = None,
) -> None:
    """Summarize a recording: duration, stream rates, marker visibility and gaps, repairs, labels.

    Exits 2 when the recording cannot be processed (the problems are listed).
    """
    from handlfd.recording import read_recording, summarize

    recording = read_recording(rec, axis_remap=axis_remap)  # type: ignore[arg-type]
    summary = summarize(recording)
    if as_json:
        out_console.print_json(json.dumps(summary))
    else:
        _print_summary(summary)
    if summary["problems"]:
        raise typer.Exit(2)


# ---------------------------------------------------------------------------
# process


@app.command()
def process(
    rec: Annotated[Path, typer.Argument(metavar="REC", help="Recording folder.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Run folder (created).")],
    rate: Annotated[float, typer.Option(help="Rate of the uniform output time base [Hz].")] = 30.0,
    tcp_cutoff: Annotated[
        float, typer.Option(help="Smoother cut-off for the hand keypoints [Hz].")
    ] = 1.7,
    orientation_cutoff: Annotated[
        float, typer.Option(help="Smoother cut-off for the TCP orientation [Hz].")
    ] = 1.0,
    object_cutoff: Annotated[
        float, typer.Option(help="Smoother cut-off for moving objects [Hz].")
    ] = 2.0,
    max_gap: Annotated[
        float, typer.Option(help="Longest gap [s] the smoother fills; longer ones stay missing.")
    ] = 2.0,
    axis_remap: Annotated[
        str | None, typer.Option(help="Camera axis remap while reading: 'thesis' (eq. 3.1).")
    ] = None,
    hand_filter: Annotated[
        HandFilter,
        typer.Option(help="adaptive (penalised, speed-adaptive) or butterworth (the thesis's)."),
    ] = "adaptive",  # type: ignore[assignment]
    plots: Annotated[bool, typer.Option(help="Write the PNG plots.")] = True,
    force: Annotated[bool, typer.Option(help="Replace an existing run folder.")] = False,
) -> None:
    """Clean a recording: reference frame, gap repair, filtering, TCP pose, features.

    Writes demonstration.npz, processing.json and plots (trajectories_3d.png,
    euler_angles.png, tcp_kinematics.png, features.png) into the run folder.
    """
    from handlfd.outputs import staged_output
    from handlfd.processing import DEMONSTRATION_FILE, ProcessingConfig
    from handlfd.recording import read_recording

    config = ProcessingConfig(
        rate_hz=rate,
        tcp_cutoff_hz=tcp_cutoff,
        hand_cutoff_hz=tcp_cutoff,
        orientation_cutoff_hz=orientation_cutoff,
        object_cutoff_hz=object_cutoff,
        max_gap_s=max_gap,
        axis_remap=axis_remap,
        hand_filter=HandFilter(hand_filter).value,  # type: ignore[arg-type]
    )
    recording = read_recording(rec, axis_remap=axis_remap)  # type: ignore[arg-type]
    with staged_output(out, force=force) as stage, _progress() as bar:
        task = bar.add_task("processing", total=3 if plots else 2)
        processed = _process_noted(recording, config)
        bar.advance(task)
        processed.demonstration.save(stage / DEMONSTRATION_FILE)
        (stage / "processing.json").write_text(json.dumps(processed.report, indent=2) + "\n")
        bar.advance(task)
        if plots:
            from handlfd.processing.plots import write_all

            bar.update(task, description="plotting")
            write_all(processed, stage, recording.labels)
            bar.advance(task)
    _print_processing(processed.report, out)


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
            f"seen {100 * info['seen_share']:.0f} %, {info['position_outliers']} position / "
            f"{info['orientation_outliers']} orientation outliers, "
            f"longest gap {info['longest_gap_s']:.2f} s, "
            f"filled from the hand {info['filled_from_hand_s']:.2f} s, "
            f"missing {info['missing_s']:.2f} s",
        )
    out_console.print(table)


# ---------------------------------------------------------------------------
# segment, evaluate, templates, bench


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


@app.command("segment")
def segment_cmd(
    rec: Annotated[Path, typer.Argument(metavar="REC", help="Recording folder.")],
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Segments file to write (labels schema).")
    ],
    method: Annotated[
        Method, typer.Option(help="hmm (templates), rules, finger or proximity.")
    ] = Method.hmm,
    search: Annotated[
        Search,
        typer.Option(help="hmm search: optimal (dynamic programming) or greedy (the thesis's)."),
    ] = Search.optimal,
    templates: Annotated[
        Path | None,
        typer.Option(help="Template file or folder (default: the templates shipped with handlfd)."),
    ] = None,
    dtw: Annotated[
        bool, typer.Option(help="DTW-align segments to the template means before scoring.")
    ] = False,
    force: Annotated[bool, typer.Option(help="Replace an existing segments file.")] = False,
) -> None:
    """Cut a demonstration into skills; writes the segments (labels schema) and a chart."""
    from handlfd import workflow
    from handlfd.processing.plots import plot_features
    from handlfd.recording import Labels, read_recording, write_labels
    from handlfd.segmentation.api import load_templates

    _refuse_existing(out, force)
    recording = read_recording(rec)
    tpl = load_templates(templates) if method == Method.hmm else None
    with _progress() as bar:
        task = bar.add_task("processing", total=3)
        processed = _process_noted(recording)
        bar.update(task, advance=1, description="segmenting")
        labels = workflow.segment(
            processed.demonstration,
            method=method.value,
            search=search.value,  # type: ignore[arg-type]
            templates=tpl,
            dtw=dtw,
        )

        labels = Labels(labels.segments, recording=rec.name, extra=labels.extra)
        bar.update(task, advance=1, description="writing")
        write_labels(labels, out)
        chart = out.with_suffix(".png")
        plot_features(processed, chart, labels)
        bar.advance(task)
    table = Table(title=f"{method.value} segments -> {out}")
    for col in ("#", "skill", "object", "start [s]", "end [s]", "score"):
        table.add_column(col)
    for i, seg in enumerate(labels, 1):
        label = str(seg.skill) if seg.skill is not None else str(seg.extra.get("state"))
        table.add_row(
            str(i),
            label,
            str(seg.object),
            f"{seg.start:.2f}",
            f"{seg.end:.2f}",
            str(seg.extra.get("score", "")),
        )
    out_console.print(table)
    err_console.print(f"chart: {chart}")


@app.command("evaluate")
def evaluate_cmd(
    truth: Annotated[Path, typer.Option("--truth", help="Ground-truth labels.json.")],
    pred: Annotated[Path, typer.Option("--pred", help="Predicted segments.json.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the metrics as JSON.")] = False,
) -> None:
    """Compare predicted segments with the truth: frame accuracy, edit score, F1@k, boundaries."""
    from handlfd.recording import read_labels
    from handlfd.segmentation.metrics import evaluate

    metrics = evaluate(read_labels(truth), read_labels(pred, allow_null_skill=True))
    if as_json:
        out_console.print_json(json.dumps(metrics))
        return
    table = Table(title=f"{pred} vs {truth}")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for k, v in metrics.items():
        table.add_row(k, f"{v:.3f}" if k != "edit" else f"{v:.1f}")
    out_console.print(table)


import_app = typer.Typer(
    help="Import foreign files as a recording folder (recording-format.md).", no_args_is_help=True
)
app.add_typer(import_app, name="import")


def _write_imported(recording: Any, out: Path, force: bool) -> None:
    from handlfd.outputs import staged_output
    from handlfd.recording import read_recording, summarize, write_recording

    with staged_output(out, force=force) as stage:
        write_recording(recording, stage)
        read_recording(stage)  # what was written reads back
    summary = summarize(read_recording(out))
    summary["source"] = str(out)
    _print_summary(summary)


@import_app.command("fpha")
def import_fpha_cmd(
    src: Annotated[Path, typer.Argument(metavar="SKELETON", help="FPHA skeleton.txt.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Recording folder (created).")],
    fps: Annotated[float, typer.Option(help="Frame rate of the file [Hz].")] = 30.0,
    force: Annotated[bool, typer.Option(help="Replace an existing recording folder.")] = False,
) -> None:
    """FPHA hand skeletons (mm, FPHA joint order) -> a hand-only recording (no markers)."""
    from handlfd.capture import import_fpha

    _write_imported(import_fpha(src, fps=fps), out, force)


@import_app.command("mocap")
def import_mocap_cmd(
    src: Annotated[Path, typer.Argument(metavar="TSV", help="Qualisys TSV export (3D).")],
    mapping: Annotated[
        Path,
        typer.Option(help="YAML: hand keypoint -> marker, object id -> three markers, reference."),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Recording folder (created).")],
    force: Annotated[bool, typer.Option(help="Replace an existing recording folder.")] = False,
) -> None:
    """Motion capture (Qualisys TSV) -> a recording, markers named by a YAML mapping."""
    from handlfd.capture import import_mocap

    _write_imported(import_mocap(src, mapping), out, force)


def _parse_topics(items: list[str]) -> dict[int, str]:
    out: dict[int, str] = {}
    for item in items:
        key, sep, topic = item.partition("=")
        if not sep or not key.strip().isdigit() or not topic.startswith("/"):
            raise HandlfdError(f"--pose-topic {item!r} must be ID=/topic, e.g. 3=/aruco/cube3.")
        out[int(key)] = topic
    return out


@import_app.command("rosbag")
def import_rosbag_cmd(
    src: Annotated[Path, typer.Argument(metavar="BAG", help="ROS 1 .bag file or ROS 2 folder.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Recording folder (created).")],
    hand_topic: Annotated[
        str, typer.Option(help="geometry_msgs/PoseArray topic with the 21 keypoints [m].")
    ] = "/handlfd/hand",
    pose_topic: Annotated[
        list[str] | None,
        typer.Option(help="ID=/topic: marker ID's poses (PoseStamped) instead of /tf marker_ID."),
    ] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing recording folder.")] = False,
) -> None:
    """A ROS bag (hand keypoints, marker poses from /tf or pose topics) -> a recording."""
    from handlfd.capture.rosbag import import_rosbag

    rec = import_rosbag(src, hand_topic=hand_topic, pose_topics=_parse_topics(pose_topic or []))
    _write_imported(rec, out, force)


@app.command("record")
def record_cmd(
    out: Annotated[Path, typer.Option("--out", "-o", help="Recording folder (created).")],
    video: Annotated[
        Path | None, typer.Option(help="Video file to record from (mp4, avi, ...).")
    ] = None,
    camera: Annotated[
        int | None,
        typer.Option(help="Camera index to record from live (Ctrl-C or q ends, all is kept)."),
    ] = None,
    realsense: Annotated[
        str | None,
        typer.Option(
            help="RealSense: a recording (.db3/.bag) or 'device' (the camera, Ctrl-C ends)."
        ),
    ] = None,
    markers: Annotated[str, typer.Option(help="ArUco dictionary of the markers.")] = "DICT_4X4_50",
    marker_size: Annotated[
        float, typer.Option(help="Side of the printed markers (black square) [m].")
    ] = 0.05,
    calibration: Annotated[
        Path | None, typer.Option(help="calibration.json (camera matrix, distortion, size).")
    ] = None,
    hfov: Annotated[
        float, typer.Option(help="Without --calibration: horizontal field of view [deg].")
    ] = 60.0,
    force: Annotated[bool, typer.Option(help="Replace an existing recording folder.")] = False,
) -> None:
    """Hand keypoints (MediaPipe) and marker poses (ArUco) from a video or camera -> a recording."""
    from handlfd.capture.record import Camera, record_camera, record_video
    from handlfd.outputs import staged_output
    from handlfd.recording import read_recording, summarize

    if sum(x is not None for x in (video, camera, realsense)) != 1:
        raise HandlfdError(
            "record needs one source: --video FILE, --camera INDEX or --realsense FILE."
        )
    intrinsics = Camera.load(calibration) if calibration is not None else None
    options = {"camera": intrinsics, "hfov_deg": hfov, "dictionary": markers}
    with staged_output(out, force=force) as stage:
        if video is not None:
            with _progress() as bar:
                task = bar.add_task("recording: hand and markers", total=None)

                def progress(i: int, n: int) -> None:
                    bar.update(task, completed=i, total=n or None)

                meta = record_video(
                    video, stage, marker_size_m=marker_size, progress=progress, **options
                )
        elif realsense is not None:
            from handlfd.capture.record import record_realsense

            with _progress() as bar:
                task = bar.add_task("recording: RealSense colour + depth", total=None)
                meta = record_realsense(
                    realsense,
                    stage,
                    dictionary=markers,
                    marker_size_m=marker_size,
                    progress=lambda i, n: bar.update(task, completed=i),
                )
        else:
            err_console.print(f"recording from camera {camera}: Ctrl-C (or q) ends it")
            meta = record_camera(camera, stage, marker_size_m=marker_size, **options)  # type: ignore[arg-type]
    summary = summarize(read_recording(out))
    summary["source"] = str(out)
    _print_summary(summary)
    out_console.print(
        f"hand in {100 * meta['seen']['hand']:.0f} % of {meta['frames']} frames; camera "
        f"{meta['camera']['from']}"
    )


class BoardKind(StrEnum):
    chessboard = "chessboard"
    charuco = "charuco"


@app.command("calibrate")
def calibrate_cmd(
    images: Annotated[list[Path], typer.Argument(metavar="IMAGES...", help="Views of the board.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="calibration.json to write.")],
    board: Annotated[BoardKind, typer.Option(help="The printed board.")] = BoardKind.chessboard,
    cols: Annotated[
        int, typer.Option(help="Chessboard: inner corners across; ChArUco: squares across.")
    ] = 9,
    rows: Annotated[int, typer.Option(help="Inner corners (chessboard) or squares down.")] = 6,
    square: Annotated[float, typer.Option(help="Side of a square [m].")] = 0.025,
    marker: Annotated[
        float | None, typer.Option(help="ChArUco: side of a marker [m] (default 0.75 square).")
    ] = None,
    markers: Annotated[str, typer.Option(help="ChArUco: ArUco dictionary.")] = "DICT_4X4_50",
    force: Annotated[bool, typer.Option(help="Replace an existing file.")] = False,
) -> None:
    """Camera intrinsics from images of a chessboard or ChArUco board -> calibration.json."""
    from handlfd.capture.calibrate import calibrate, write_calibration

    _refuse_existing(out, force)
    result = calibrate(
        images,
        board=board.value,  # type: ignore[arg-type]
        cols=cols,
        rows=rows,
        square_m=square,
        marker_m=marker,
        dictionary=markers,
    )
    write_calibration(result, out)
    K = result["camera_matrix"]
    out_console.print(
        f"{out}: fx {K[0][0]:.1f} fy {K[1][1]:.1f} cx {K[0][2]:.1f} cy {K[1][2]:.1f} px, "
        f"reprojection RMS {result['rms_px']:.3f} px from {len(result['images'])} views"
    )


export_app = typer.Typer(help="Export a recording to other tools' formats.", no_args_is_help=True)
app.add_typer(export_app, name="export")


@export_app.command("rosbag")
def export_rosbag_cmd(
    rec: Annotated[Path, typer.Argument(metavar="REC", help="Recording folder.")],
    out: Annotated[
        Path, typer.Option("--out", "-o", help="FILE.bag (ROS 1) or a folder (ROS 2), created.")
    ],
    ros: Annotated[int, typer.Option(help="ROS version: 1 or 2 (default: 1 for .bag).")] = 0,
) -> None:
    """A recording -> a ROS bag: PoseArray /handlfd/hand, /tf marker_<id> in frame camera."""
    from handlfd.capture.rosbag import export_rosbag
    from handlfd.recording import read_recording

    version = ros or (1 if out.suffix == ".bag" else 2)
    path = export_rosbag(read_recording(rec), out, ros=version)
    out_console.print(f"ROS {version} bag: {path}")


templates_app = typer.Typer(help="Skill templates (HMMs) for the segmenter.", no_args_is_help=True)
app.add_typer(templates_app, name="templates")


@templates_app.command("train")
def templates_train(
    recordings: Annotated[
        list[Path],
        typer.Argument(
            metavar="RECORDINGS...", help="Labelled recording folders, or folders of them."
        ),
    ],
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Folder (gets templates.json) or a .json file.")
    ],
    skills: Annotated[
        Path | None, typer.Option(help="Skill config (TOML) with the skills to train.")
    ] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing template file.")] = False,
) -> None:
    """Train one HMM per skill and feature from labelled recordings (JSON output, never pickle)."""
    from handlfd.segmentation.training import find_labelled_recordings, train_templates
    from handlfd.skills import load_skill_config

    target = out if out.suffix == ".json" else out / "templates.json"
    _refuse_existing(target, force)
    config = load_skill_config(skills)
    folders = find_labelled_recordings(recordings)
    import logging

    logging.getLogger("hmmlearn").setLevel(logging.ERROR)
    with _progress() as bar:
        task = bar.add_task("training templates", total=len(folders))
        tpl = train_templates(folders, skill_config=config, progress=lambda: bar.advance(task))
    target.parent.mkdir(parents=True, exist_ok=True)
    tpl.save(target)
    err_console.print(
        f"wrote {target}: {len(tpl.skill_names)} skills x {len(tpl.features)} features "
        f"from {len(folders)} recordings"
    )


bench_app = typer.Typer(
    help="Benchmarks that synthesize their data and print tables.", no_args_is_help=True
)
app.add_typer(bench_app, name="bench")


@bench_app.command("segmentation")
def bench_segmentation_cmd(
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Folder for the tables and charts (created).")
    ],
    per_scenario: Annotated[int, typer.Option(help="Recordings per scenario.")] = 6,
    noise: Annotated[
        Noise, typer.Option(help="Noise of the synthesized recordings.")
    ] = Noise.realistic,
    seed_base: Annotated[
        int, typer.Option(help="First seed (never used for templates or tuning).")
    ] = 9000,
    templates: Annotated[
        Path | None, typer.Option(help="Template file (default: shipped).")
    ] = None,
    charts: Annotated[bool, typer.Option(help="Write one chart per recording.")] = True,
    force: Annotated[bool, typer.Option(help="Replace an existing output folder.")] = False,
) -> None:
    """All segmentation methods on the four scenarios against ground truth (thesis chapter 4)."""
    import logging

    from handlfd.benches.segmentation import bench_segmentation, write_bench
    from handlfd.outputs import staged_output
    from handlfd.segmentation.api import load_templates

    logging.getLogger("hmmlearn").setLevel(logging.ERROR)
    tpl = load_templates(templates)
    with staged_output(out, force=force) as stage, _progress() as bar:
        task = bar.add_task("segmentation benchmark", total=4 * per_scenario)
        result = bench_segmentation(
            stage,
            recordings_per_scenario=per_scenario,
            noise=noise.value,
            seed_base=seed_base,
            templates=tpl,
            charts=charts,
            progress=lambda: bar.advance(task),
        )
        text = write_bench(result, stage, noise.value)
    typer.echo(text)


@bench_app.command("simulation")
def bench_simulation_cmd(
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for the tables (created).")],
    per_scenario: Annotated[int, typer.Option(help="Recordings per scenario.")] = 3,
    noise: Annotated[
        Noise, typer.Option(help="Noise of the synthesized recordings.")
    ] = Noise.realistic,
    seed_base: Annotated[int, typer.Option(help="First seed.")] = 9500,
    force: Annotated[bool, typer.Option(help="Replace an existing output folder.")] = False,
) -> None:
    """Replay vs segmented execution of the four scenarios: path lengths, success (table 4.1)."""
    from handlfd.benches.simulation import bench_simulation, write_bench_simulation
    from handlfd.outputs import staged_output
    from handlfd.simulation.video import ensure_offscreen_gl

    ensure_offscreen_gl()
    with staged_output(out, force=force) as stage, _progress() as bar:
        task = bar.add_task("simulation benchmark", total=4 * per_scenario)
        rows = bench_simulation(
            stage,
            per_scenario=per_scenario,
            noise=noise.value,
            seed_base=seed_base,
            progress=lambda: bar.advance(task),
        )
        text = write_bench_simulation(rows, stage, noise.value)
    typer.echo(text)


# ---------------------------------------------------------------------------
# simulate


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


@app.command()
def simulate(
    rec: Annotated[
        Path, typer.Argument(metavar="REC|PROGRAM", help="Recording folder or program.json.")
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Run folder (created).")],
    mode: Annotated[
        Mode, typer.Option(help="segmented (skills) or replay (the raw trajectory).")
    ] = Mode.segmented,
    segments: Annotated[
        Path | None, typer.Option(help="Segments to execute (default: segment the recording now).")
    ] = None,
    video: Annotated[bool, typer.Option(help="Render video.mp4 (640x480, offscreen).")] = False,
    base: Annotated[
        str | None, typer.Option(help="Robot base X,Y[,YAW_DEG] in the reference frame [m, deg].")
    ] = None,
    robot: Annotated[
        Path | None,
        typer.Option(
            help="Another MJCF arm (site tcp, joints joint1..7, fingers); "
            "relative paths are looked up in $MENAGERIE_ROOT."
        ),
    ] = None,
    flange_site: Annotated[
        str, typer.Option(help="Site of --robot where handlfd's gripper is attached.")
    ] = "attachment_site",
    motion: Annotated[Motion, typer.Option(help=MOTION_HELP)] = Motion.planner,
    model: Annotated[
        Path | None, typer.Option(help="TP-GMM task model (handlfd learn) for --motion tpgmm.")
    ] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing run folder.")] = False,
) -> None:
    """Reproduce the demonstration on the simulated KUKA iiwa 14 (MuJoCo physics)."""
    from handlfd import workflow
    from handlfd.outputs import staged_output
    from handlfd.recording import read_labels, read_recording, write_labels
    from handlfd.simulation.video import VideoRecorder, ensure_offscreen_gl

    ensure_offscreen_gl()
    scene = _scene_config(base, robot, flange_site)
    task_model = _task_model(model)
    if motion != Motion.planner and mode == Mode.replay:
        raise HandlfdError("--motion applies to segmented execution; replay follows the hand.")
    recorder = VideoRecorder() if video else None
    if rec.suffix == ".json":  # a task program
        from handlfd.skills.program import Program

        program = Program.load(rec)
        with staged_output(out, force=force) as stage, _progress() as bar:
            task = bar.add_task("simulating the program", total=1)
            result = workflow.run(
                program, motion=motion.value, task_model=task_model, scene=scene, video=recorder
            )
            program.save(stage / "program.json")
            write_execution(stage, result, recorder)
            bar.advance(task)
        _print_execution(result, out)
        if not result.success:
            raise typer.Exit(3)
        return
    recording = read_recording(rec)
    with staged_output(out, force=force) as stage, _progress() as bar:
        task = bar.add_task("processing and segmenting", total=3)
        taught = workflow.teach(
            recording,
            segments=read_labels(segments) if segments is not None else None,
            with_program=mode == Mode.segmented,
            motions=motion == Motion.dmp,
            source=str(rec),
            say=_note,
        )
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
    _print_execution(result, out)
    if not result.success:
        raise typer.Exit(3)


def _task_model(model: Path | None) -> Any:
    """The TP-GMM task model of ``--model`` (None without)."""
    if model is None:
        return None
    from handlfd.generalization.tpgmm import load_task_model

    return load_task_model(model)


def _teach(rec: Path, segments: Path | None = None) -> Any:
    """A recording taught: processed, segmented (unless ``segments`` are given), its task
    program with the segments' DMPs."""
    from handlfd import workflow
    from handlfd.recording import read_labels, read_recording

    return workflow.teach(
        read_recording(rec),
        segments=read_labels(segments) if segments is not None else None,
        source=str(rec),
        say=_note,
    )


@app.command("program")
def program_cmd(
    rec: Annotated[Path, typer.Argument(metavar="REC", help="Recording folder.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="program.json to write.")],
    segments: Annotated[
        Path | None, typer.Option(help="Segments to use (default: segment the recording now).")
    ] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing program file.")] = False,
) -> None:
    """Turn a demonstration into an editable task program (skills with reusable parameters)."""
    _refuse_existing(out, force)
    with _progress() as bar:
        task = bar.add_task("processing and segmenting", total=1)
        program = _teach(rec, segments).program
        bar.advance(task)
    program.save(out)
    table = Table(title=f"task program -> {out}")
    for col in ("#", "skill", "object", "parameters"):
        table.add_column(col)
    for i, step in enumerate(program.steps, 1):
        table.add_row(str(i), step.skill, str(step.object), ", ".join(step.params))
    out_console.print(table)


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


@app.command("learn")
def learn_cmd(
    recordings: Annotated[
        list[Path], typer.Argument(metavar="REC...", help="Demonstrations of one task (>= 2).")
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Model folder (created).")],
    force: Annotated[bool, typer.Option(help="Replace an existing model folder.")] = False,
) -> None:
    """Learn a TP-GMM per skill from several demonstrations of the same task."""
    from handlfd import workflow
    from handlfd.generalization.tpgmm import learn_task_model, save_task_model
    from handlfd.outputs import staged_output
    from handlfd.recording import read_recording

    if len(recordings) < 2:
        raise HandlfdError("learn needs at least two demonstrations of the task; got one.")
    with _progress() as bar:
        task = bar.add_task("processing and segmenting", total=len(recordings))
        runs = []
        for rec in recordings:
            taught = workflow.teach(read_recording(rec), with_program=False, say=_note)
            runs.append((rec, taught.demo, taught.labels))
            bar.advance(task)
    steps = learn_task_model(runs)
    with staged_output(out, force=force) as stage:
        save_task_model(stage, steps, [str(r) for r in recordings])
    table = Table(title=f"TP-GMM task model -> {out}")
    for col in ("#", "skill", "object", "frames", "components", "training error [mm]"):
        table.add_column(col)
    for i, s in enumerate(steps, 1):
        table.add_row(
            str(i),
            s["skill"],
            str(s["object"]),
            str(s["model"].n_frames),
            str(s["model"].priors.size),
            f"{1000 * s['error_m']:.1f}",
        )
    out_console.print(table)


@app.command("adapt")
def adapt_cmd(
    source: Annotated[
        Path, typer.Argument(metavar="REC|PROGRAM", help="Recording folder or program.json.")
    ],
    move: Annotated[
        list[str],
        typer.Option(
            "--move",
            help="ID=DX,DY[,DYAW_DEG]: move object ID by DX, DY [m] and turn it [deg]; repeatable.",
        ),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Run folder (created).")],
    video: Annotated[bool, typer.Option(help="Render video.mp4.")] = False,
    model: Annotated[
        Path | None,
        typer.Option(help="TP-GMM task model (handlfd learn) to generalize with beside the DMPs."),
    ] = None,
    motion: Annotated[Motion, typer.Option(help=MOTION_HELP)] = Motion.dmp,
    force: Annotated[bool, typer.Option(help="Replace an existing run folder.")] = False,
) -> None:
    """Move objects and run the task again: the adapted program, its execution, its video."""
    from handlfd.outputs import staged_output
    from handlfd.simulation.video import VideoRecorder, ensure_offscreen_gl
    from handlfd.skills.program import Program

    ensure_offscreen_gl()
    moves = _parse_moves(move)
    if model is not None and source.suffix == ".json":
        raise HandlfdError("--model needs the recording (REC), not a program: give REC.")
    task_model = _task_model(model)
    with staged_output(out, force=force) as stage, _progress() as bar:
        task = bar.add_task("adapting", total=2)
        taught = Program.load(source) if source.suffix == ".json" else _teach(source)
        recorder = VideoRecorder() if video else None
        result = _adapt_into(
            stage, taught, moves, recorder, bar, task, task_model=task_model, motion=motion
        )
    _print_execution(result, out)
    if not result.success:
        raise typer.Exit(3)


def _adapt_into(  # type: ignore[no-untyped-def]
    stage: Path, taught, moves, recorder, bar, task, task_model=None, motion: Motion = Motion.dmp
) -> Any:
    """The task (a taught demonstration or a program) adapted to ``moves`` and run: the
    adapted program, the DMPs' plot (from a demonstration), the execution into ``stage``."""
    from handlfd import workflow

    adapted = workflow.adapt(taught, moves, motion=motion.value, task_model=task_model)
    adapted.program.save(stage / "program.json")
    if adapted.dmp_paths is not None:
        from handlfd.generalization.dmp import plot_dmps

        plot_dmps(adapted.dmp_paths, stage / "dmp.png")
    bar.update(task, advance=1, description="simulating the adapted task")
    result = workflow.run(adapted, video=recorder)
    write_execution(stage, result, recorder)
    bar.advance(task)
    return result


def _print_execution(result: Any, out: Path) -> None:
    table = Table(
        title=f"{result.mode} execution -> {out}: "
        + ("[green]success[/]" if result.success else "[red]failed[/]")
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
    travels = [e["generated"] for e in result.events if "generated" in e]
    if travels:
        out_console.print(f"  generated motions: {sum(travels)} of {len(travels)} travels")
    for st in result.steps:
        motion = st["motion"] or ""
        if motion.endswith("(corrected)"):
            out_console.print(
                f"  step {st['step']} ({st['what']}): its generated motion ended "
                f"{1000 * st['generated_end_error_m']:.1f} mm from the goal: bent onto it"
            )
        elif st["motion_note"]:
            out_console.print(
                f"  step {st['step']} ({st['what']}): the planner's motion instead of the "
                f"generated one: {st['motion_note']}"
            )
        if not st["reached"]:
            out_console.print(
                f"  [red]step {st['step']} ({st['what']}) did not reach its goal[/]: the TCP "
                f"came no nearer than {1000 * st['end_error_m']:.1f} mm"
            )
    clearances = [e for e in result.events if e["event"] == "clearance"]
    if clearances:
        worst = min(clearances, key=lambda e: e["least_m"])
        out_console.print(
            f"  least clearance to cubes not handled: {1000 * worst['least_m']:.1f} mm "
            f"({worst['phase']} {worst['object']}; {len(clearances)} motions measured)"
        )
    for e in result.events:
        if e["event"] == "clearance":
            continue
        if e["event"] == "dmp goal errors":
            worst = max(s["goal_error_m"] for s in e["segments"])
            out_console.print(
                f"  DMPs of {len(e['segments'])} segments reach their relocated goals "
                f"within {1000 * worst:.2f} mm"
            )
        elif e["event"] == "tpgmm goal errors":
            out_console.print(
                "  TP-GMM end points from the relocated goals: "
                + ", ".join(
                    f"{s['skill']} {1000 * s['goal_error_m']:.1f} mm" for s in e["segments"]
                )
            )
        elif e["event"] == "corrective push":
            out_console.print(
                f"  {e['t']:.2f} s: cube {e['object']} pushed {1000 * e['error_m']:.1f} mm off "
                f"its target: pushed again (attempt {e['attempt']})"
            )
        elif e["event"] == "push result":
            out_console.print(
                f"  {e['t']:.2f} s: cube {e['object']} pushed to within "
                f"{1000 * e['error_m']:.1f} mm of its target"
                + (f" after {e['corrections']} correction(s)" if e["corrections"] else "")
            )
        elif e["event"] == "clamped to reach":
            what = []
            if e["shortened_m"]:
                what.append(f"glide shortened by {1000 * e['shortened_m']:.0f} mm")
            if e["poses"]:
                what.append(
                    f"{e['poses']} poses pulled into reach by up to {1000 * e['moved_m']:.0f} mm"
                )
            out_console.print(
                f"  {e['t']:.2f} s: step {e['step']} ({e['phase']}) out of the arm's reach: "
                + ", ".join(what)
            )
        elif e["event"] == "correction out of reach":
            out_console.print(
                f"  {e['t']:.2f} s: cube {e['object']}: no {e['correction']} (out of the arm's "
                "reach from its base)"
            )
        elif e["event"] == "correction blocked":
            out_console.print(
                f"  {e['t']:.2f} s: cube {e['object']}: no {e['correction']} ({e['reason']}); "
                f"left {1000 * e['error_m']:.0f} mm off"
            )
        elif e["event"] == "grasp retry":
            out_console.print(
                f"  {e['t']:.2f} s: grasp of cube {e['object']} does not hold ({e['reason']}): "
                f"grasping again (attempt {e['attempt']})"
            )
        elif not e["event"].startswith("start"):
            out_console.print(f"  {e['t']:.2f} s: {e['event']}")


# ---------------------------------------------------------------------------
# report


@app.command("report")
def report_cmd(
    run: Annotated[
        Path, typer.Argument(metavar="RUN", help="Run folder (of demo, process, simulate, adapt).")
    ],
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="HTML file (default RUN/report.html).")
    ] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing --out file.")] = False,
) -> None:
    """One self-contained HTML report of a run: plots, skills, program, runs, videos."""
    from handlfd.report import write_report

    if out is not None:
        _refuse_existing(out, force)
    path = write_report(run, out)
    out_console.print(f"report: {path} ({path.stat().st_size / 1e6:.1f} MB; open it in a browser)")


# ---------------------------------------------------------------------------
# demo


#: The relocation the demo shows: cube 3 moved 8 cm in x, -5 cm in y and turned 25 degrees.
DEMO_MOVE = {3: (0.08, -0.05, 25.0)}
ADAPT_FILES = ("program.json", "dmp.png", "execution.json", "joint_trajectory.csv", "video.mp4")


@app.command("ui")
def ui_cmd(
    path: Annotated[
        Path | None,
        typer.Argument(
            metavar="[REC|RUN]",
            help="Recording or run folder to open (default: a copy of the bundled demonstration).",
        ),
    ] = None,
    port: Annotated[int, typer.Option(help="Port of the web application.")] = 8080,
    host: Annotated[
        str, typer.Option(help="Address to listen on (0.0.0.0: reachable from other machines).")
    ] = "127.0.0.1",
    home: Annotated[
        Path,
        typer.Option(help="Folder for uploads, new recordings (and the demo copy)."),
    ] = Path("handlfd-ui"),
    resegment: Annotated[
        bool, typer.Option(help="Segment anew instead of using the recording's labels.json.")
    ] = False,
) -> None:
    """Serve the web application: see the demonstration and its skills, correct them, move
    objects, run the robot, export. Open the printed address in a browser; Ctrl-C stops."""
    from handlfd.ui.app import require_viser, serve

    require_viser()
    if path is None:
        path = home / "demo-recording"
        if not path.exists():
            home.mkdir(parents=True, exist_ok=True)
            shutil.copytree(bundled_demo_path(), path)
        err_console.print(f"opening a copy of the bundled demonstration: {path}")

    def ready(url: str) -> None:
        err_console.print(f"handlfd ui: open {url} in a browser (Ctrl-C stops)")

    try:
        serve(path, host=host, port=port, home=home, resegment=resegment, on_ready=ready)
    except KeyboardInterrupt:
        err_console.print("handlfd ui stopped")
    except OSError as exc:
        raise HandlfdError(
            f"cannot listen on {host}:{port} ({exc.strerror}); choose another --port."
        ) from None


def bundled_demo_path() -> Path:
    """The recording shipped with the package (scenario 1, realistic noise)."""
    return Path(str(resources.files("handlfd").joinpath("data", "demo")))


@app.command()
def demo(
    out: Annotated[Path, typer.Option("--out", "-o", help="Run folder (created).")] = Path(
        "handlfd-demo"
    ),
    force: Annotated[bool, typer.Option(help="Replace an existing run folder.")] = False,
) -> None:
    """Run handlfd on the bundled demonstration (scenario 1) and summarize it."""
    from handlfd.outputs import staged_output
    from handlfd.processing import DEMONSTRATION_FILE
    from handlfd.processing.plots import plot_features, write_all
    from handlfd.recording import read_recording, summarize, validate_recording

    source = bundled_demo_path()
    with staged_output(out, force=force) as stage, _progress() as bar:
        task = bar.add_task("demo: inspect", total=8)
        shutil.copytree(source, stage / "recording")
        recording = validate_recording(read_recording(stage / "recording"))
        summary = summarize(recording)
        bar.update(task, advance=1, description="demo: process")
        processed = _process_noted(recording)
        processed.report["source"] = str(out / "recording")  # not the staging folder's name
        processed.demonstration.save(stage / DEMONSTRATION_FILE)
        (stage / "processing.json").write_text(json.dumps(processed.report, indent=2) + "\n")
        bar.update(task, advance=1, description="demo: plots")
        plots = write_all(processed, stage, recording.labels)
        bar.update(task, advance=1, description="demo: segment")
        from handlfd import workflow
        from handlfd.recording import Labels, write_labels
        from handlfd.segmentation.metrics import evaluate
        from handlfd.segmentation.plots import plot_segmentations

        segments = workflow.segment(processed.demonstration)
        segments = Labels(segments.segments, recording="recording", extra=segments.extra)
        write_labels(segments, stage / "segments.json")
        plot_features(processed, stage / "segments.png", segments)
        rows = [("ground truth", recording.labels), ("handlfd (hmm)", segments)]
        for method in ("rules", "finger", "proximity"):
            rows.append((method, workflow.segment(processed.demonstration, method=method)))
        plot_segmentations(rows, stage / "segmentation_methods.png", title="bundled demonstration")
        metrics = evaluate(recording.labels, segments) if recording.labels is not None else None
        program, dmps = workflow.program(
            processed.demonstration, segments, source="recording", say=_note
        )
        taught = workflow.Taught(recording, processed, segments, program, dmps)
        bar.update(task, advance=1, description="demo: simulate (video)")
        from handlfd.simulation.video import VideoRecorder, ensure_offscreen_gl

        ensure_offscreen_gl()
        recorder = VideoRecorder()
        execution = workflow.simulate(taught, video=recorder)
        sim_files = write_execution(stage, execution, recorder)
        bar.update(task, advance=1, description="demo: relocate an object")
        # The learned task with one cube moved and turned: adapted program, DMPs, new run.
        program.save(stage / "program.json")
        (stage / "adapted").mkdir()
        adapted_execution = _adapt_into(
            stage / "adapted", taught, DEMO_MOVE, VideoRecorder(), bar, task
        )
        run_info = {
            "command": "demo",
            "recording": "recording",
            "summary": summary,
            "segmentation": metrics,
            "execution": execution.to_json(),
            "outputs": [
                DEMONSTRATION_FILE,
                "processing.json",
                *(p.name for p in plots),
                "segments.json",
                "segments.png",
                "segmentation_methods.png",
                *sim_files,
                "program.json",
                *(f"adapted/{name}" for name in ADAPT_FILES),
            ],
            "relocation": {
                "moves": {str(k): list(v) for k, v in DEMO_MOVE.items()},
                "execution": adapted_execution.to_json(),
            },
        }
        run_info["summary"] = {**summary, "source": "recording"}
        run_info["outputs"].append("report.html")
        (stage / "run.json").write_text(json.dumps(run_info, indent=2) + "\n")
        bar.update(task, advance=1, description="demo: report")
        from handlfd.report import write_report

        write_report(stage, title=out.name)
    summary["source"] = str(out / "recording")
    _print_summary(summary)
    _print_processing(processed.report, out)
    out_console.print(
        "skills found: "
        + " -> ".join(f"{s.skill}({s.object}) {s.start:.1f}-{s.end:.1f}s" for s in segments)
    )
    if metrics:
        out_console.print(
            f"against the true labels: frame accuracy {metrics['frame_accuracy']:.3f}, "
            f"edit {metrics['edit']:.1f}, F1@50 {metrics['f1@50']:.3f}"
        )
    _print_execution(execution, out)
    moved = ", ".join(
        f"cube {k} by {dx * 100:+.0f} cm, {dy * 100:+.0f} cm, {yaw:+.0f} deg"
        for k, (dx, dy, yaw) in DEMO_MOVE.items()
    )
    out_console.print(f"relocated: {moved}")
    _print_execution(adapted_execution, out / "adapted")
    err_console.print(
        f"demo run folder: {out} (videos: {out / 'video.mp4'}, {out / 'adapted' / 'video.mp4'})"
    )
    err_console.print(f"report: {out / 'report.html'} (one file; open it in a browser)")
    err_console.print(
        f"web application: handlfd ui {out} (then open http://localhost:8080 in a browser)"
    )
    if not (execution.success and adapted_execution.success):
        raise typer.Exit(3)


# ---------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    try:
        status = app(args=argv, standalone_mode=False)
    except HandlfdError as exc:
        err_console.print(f"[bold red]handlfd: error:[/] {exc}", highlight=False, soft_wrap=True)
        return 2
    except typer.Exit as exc:
        return int(exc.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        err_console.print("aborted")
        return 130
    except Exception as exc:
        # Usage errors of typer's (vendored) click carry their own message and exit code.
        if callable(getattr(exc, "show", None)) and isinstance(
            getattr(exc, "exit_code", None), int
        ):
            exc.show(file=sys.stderr)
            return int(exc.exit_code)
        err_console.print_exception()
        err_console.print(
            "[bold red]handlfd: internal error[/] (please report it with the trace above)"
        )
        return 1
    return status if isinstance(status, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
