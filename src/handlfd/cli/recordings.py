"""Verbs that make and look at recordings: synth, inspect, import, record, calibrate, export."""

from __future__ import annotations

import json
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from handlfd.cli.common import (
    SEGMENT_COLUMNS,
    AxisRemapOption,
    ForceRecording,
    Noise,
    RecArg,
    RecordingOut,
    _note,
    _print_summary,
    _progress,
    _refuse_existing,
    app,
    err_console,
    out_console,
    segment_cells,
)
from handlfd.errors import HandlfdError

# -- synth's options

SynthWhat = Annotated[
    str,
    typer.Argument(
        metavar="SCENARIO|SEQUENCE|templates",
        help="scenario1..scenario4, a skill sequence such as "
        "'pick_up@3,place,pick_up@5,stack@5:3' (rises are inserted when none is named), "
        "or 'templates' for the per-skill template sets.",
    ),
]
SynthOut = Annotated[Path, typer.Option("--out", "-o", help="Output folder (created).")]
SynthNoise = Annotated[Noise, typer.Option(help="Camera faults: clean, realistic or harsh.")]
HandRate = Annotated[
    float | None,
    typer.Option(
        "--hand-rate",
        help="Hand estimator rate [Hz], 4-30 typical (the thesis's: about 4). "
        "Default 15; for 'templates' each recording draws one from 4-30.",
    ),
]
MarkerRate = Annotated[float, typer.Option("--marker-rate", help="Marker tracker rate [Hz].")]
Speed = Annotated[
    float | None, typer.Option(help="Demonstrator speed factor (drawn from 0.5-1.5 if unset).")
]
Objects = Annotated[
    str | None, typer.Option(help="Marker ids of the cubes, e.g. '3,4,5' (drawn if unset).")
]
NoiseWithout = Annotated[
    list[str] | None,
    typer.Option(
        "--without",
        help="Switch off a noise component (repeatable): keypoint_noise, deformation, "
        "keypoint_nans, marker_noise, marker_oscillation, orientation_outliers, "
        "marker_dropouts, reference_dropouts, timing_jitter.",
    ),
]
NoiseWith = Annotated[
    list[str] | None,
    typer.Option(
        "--with",
        help="Switch on a noise component (repeatable), e.g. sparse_markers: the hand as "
        "optical motion capture sees it (markers on 8 keypoints, each lost at times).",
    ),
]
HandScale = Annotated[
    float | None,
    typer.Option(help="Hand size against the model hand, e.g. 0.75 (drawn from 0.85-1.15)."),
]
CameraDistance = Annotated[
    float | None,
    typer.Option(help="Camera distance from the table centre [m] (drawn from 0.55-0.95)."),
]
CameraElevation = Annotated[
    float | None,
    typer.Option(help="Camera elevation above the table [deg], 90: overhead (drawn 35-70)."),
]
PerSkill = Annotated[int, typer.Option(help="Recordings per skill for 'templates'.")]
Foreign = Annotated[
    str | None,
    typer.Option(
        help="Motions that are no skill to insert after move_to steps, comma-separated: "
        "wave, shake, circle, pause (a pause with the hand away); labelled skill 'unknown'."
    ),
]
ForceOutput = Annotated[bool, typer.Option(help="Replace an existing output folder.")]


@app.command()
def synth(
    what: SynthWhat,
    out: SynthOut,
    seed: Annotated[int, typer.Option(min=0, help="Seed of every random draw.")] = 0,
    noise: SynthNoise = Noise.realistic,
    hand_rate: HandRate = None,
    marker_rate: MarkerRate = 30.0,
    speed: Speed = None,
    objects: Objects = None,
    without: NoiseWithout = None,
    plus: NoiseWith = None,
    hand_scale: HandScale = None,
    camera_distance: CameraDistance = None,
    camera_elevation: CameraElevation = None,
    per_skill: PerSkill = 9,
    foreign: Foreign = None,
    force: ForceOutput = False,
) -> None:
    """Synthesize a demonstration (recording, labels.json, truth.npz) with ground truth."""
    from handlfd.outputs import staged_output
    from handlfd.synth import synthesize

    model = _noise_model(noise, without, plus)
    if what.strip().lower() == "templates":
        _synth_templates(out, noise, model, per_skill, seed=seed, hand_rate=hand_rate, force=force)
        return
    demo = synthesize(
        what,
        seed=seed,
        noise=model,
        hand_rate_hz=hand_rate if hand_rate is not None else 15.0,
        marker_rate_hz=marker_rate,
        speed=speed,
        objects=_marker_ids(objects),
        hand_scale=hand_scale,
        camera_distance_m=camera_distance,
        camera_elevation_deg=camera_elevation,
        foreign=[k.strip() for k in foreign.split(",") if k.strip()] if foreign else (),
    )
    with staged_output(out, force=force) as stage:
        demo.write(stage)
    err_console.print(
        f"wrote {out}: {demo.recording.duration:.1f} s, {demo.recording.n_hand_samples} hand "
        f"samples, skills: {' -> '.join(str(s) for s in demo.labels.skills)}"
    )


def _noise_model(noise: Noise, without: list[str] | None, plus: list[str] | None) -> Any:
    """The noise preset ``noise`` with the components of --without off and of --with on."""
    from handlfd.synth import noise_preset

    model = noise_preset(noise.value)
    try:
        return model.without(*(without or ())).plus(*(plus or ()))
    except ValueError as exc:
        raise HandlfdError(f"--without/--with: {exc}.") from None


def _marker_ids(objects: str | None) -> list[int] | None:
    """The marker ids of --objects ('3,4,5'); None when unset (the synthesizer draws them)."""
    if not objects:
        return None
    try:
        return [int(x) for x in objects.split(",") if x.strip()]
    except ValueError:
        raise HandlfdError(
            f"--objects {objects!r} must be comma-separated marker ids, e.g. 3,4,5."
        ) from None


def _synth_templates(
    out: Path,
    noise: Noise,
    model: Any,
    per_skill: int,
    *,
    seed: int,
    hand_rate: float | None,
    force: bool,
) -> None:
    """The per-skill template sets: ``per_skill`` labelled recordings per skill context,
    drawn with noise ``model`` (the preset ``noise``), and their ``index.json``."""
    from handlfd.outputs import staged_output
    from handlfd.synth import synthesize_templates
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


@app.command()
def inspect(
    rec: RecArg,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    axis_remap: AxisRemapOption = None,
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


@app.command()
def formats() -> None:
    """Print the recording format: the files of a recording folder, their columns, units."""
    from handlfd.recording.format import format_text

    typer.echo(format_text(), nl=False)


import_app = typer.Typer(
    help="Import foreign files as a recording folder (the layout: handlfd formats).",
    no_args_is_help=True,
)
app.add_typer(import_app, name="import")


def _write_imported(recording: Any, out: Path, force: bool) -> None:
    from handlfd.outputs import staged_output
    from handlfd.recording import read_recording, write_recording

    with staged_output(out, force=force) as stage:
        write_recording(recording, stage)
        read_recording(stage)  # what was written reads back
    _print_written(out)


def _print_written(out: Path) -> None:
    """The summary of the recording folder ``out`` just written."""
    from handlfd.recording import read_recording, summarize

    summary = summarize(read_recording(out))
    summary["source"] = str(out)
    _print_summary(summary)


@import_app.command("fpha")
def import_fpha_cmd(
    src: Annotated[Path, typer.Argument(metavar="SKELETON", help="FPHA skeleton.txt.")],
    out: RecordingOut,
    fps: Annotated[
        float, typer.Option(min=1.0, max=1000.0, help="Frame rate of the file [Hz].")
    ] = 30.0,
    force: ForceRecording = False,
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
    out: RecordingOut,
    force: ForceRecording = False,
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
    out: RecordingOut,
    hand_topic: Annotated[
        str, typer.Option(help="geometry_msgs/PoseArray topic with the 21 keypoints [m].")
    ] = "/handlfd/hand",
    pose_topic: Annotated[
        list[str] | None,
        typer.Option(help="ID=/topic: marker ID's poses (PoseStamped) instead of /tf marker_ID."),
    ] = None,
    force: ForceRecording = False,
) -> None:
    """A ROS bag (hand keypoints, marker poses from /tf or pose topics) -> a recording."""
    from handlfd.capture.rosbag import import_rosbag

    rec = import_rosbag(src, hand_topic=hand_topic, pose_topics=_parse_topics(pose_topic or []))
    _write_imported(rec, out, force)


VideoFile = Annotated[Path | None, typer.Option(help="Video file to record from (mp4, avi, ...).")]
CameraIndex = Annotated[
    int | None,
    typer.Option(help="Camera index to record from live (Ctrl-C or q ends, all is kept)."),
]
RealSense = Annotated[
    str | None,
    typer.Option(help="RealSense: a recording (.db3/.bag) or 'device' (the camera, Ctrl-C ends)."),
]
MarkerSize = Annotated[float, typer.Option(help="Side of the printed markers (black square) [m].")]
Calibration = Annotated[
    Path | None, typer.Option(help="calibration.json (camera matrix, distortion, size).")
]
Hfov = Annotated[float, typer.Option(help="Without --calibration: horizontal field of view [deg].")]


LiveOption = Annotated[
    bool,
    typer.Option(
        help="Segment while recording: each skill is printed as soon as it is final, the rest "
        "at the end (the columns of handlfd segment), and the segments are written to "
        'OUT/segments.json (labels schema, each with "final_at" [s]: when it was final).'
    ),
]


@app.command("record")
def record_cmd(
    out: RecordingOut,
    video: VideoFile = None,
    camera: CameraIndex = None,
    realsense: RealSense = None,
    markers: Annotated[str, typer.Option(help="ArUco dictionary of the markers.")] = "DICT_4X4_50",
    marker_size: MarkerSize = 0.05,
    calibration: Calibration = None,
    hfov: Hfov = 60.0,
    live: LiveOption = False,
    force: ForceRecording = False,
) -> None:
    """Hand keypoints (MediaPipe) and marker poses (ArUco) from a video or camera -> a recording."""
    from handlfd.capture.record import Camera
    from handlfd.outputs import staged_output

    if sum(x is not None for x in (video, camera, realsense)) != 1:
        raise HandlfdError(
            "record needs one source: --video FILE, --camera INDEX or --realsense FILE."
        )
    intrinsics = Camera.load(calibration) if calibration is not None else None
    options = {"camera": intrinsics, "hfov_deg": hfov, "dictionary": markers}
    segmenter = _live_segmentation(threaded=video is None) if live else None
    if segmenter is not None:
        options["on_sample"] = segmenter.add
    with staged_output(out, force=force) as stage:
        meta = _record_into(stage, video, camera, realsense, marker_size, options)
        written = _finish_live(segmenter, stage, out)
    _print_written(out)
    out_console.print(
        f"hand in {100 * meta['seen']['hand']:.0f} % of {meta['frames']} frames; camera "
        f"{meta['camera']['from']}"
    )
    if written is not None:
        err_console.print(f"segments found while recording: {written}")


def _record_into(
    stage: Path,
    video: Path | None,
    camera: int | None,
    realsense: str | None,
    marker_size: float,
    options: dict[str, Any],
) -> dict[str, Any]:
    """The recording of the one source given (a video file, a RealSense recording or
    device, a camera) written into ``stage``; its meta."""
    from handlfd.capture.record import record_camera, record_video

    if video is not None:
        with _progress() as bar:
            task = bar.add_task("recording: hand and markers", total=None)

            def progress(i: int, n: int) -> None:
                bar.update(task, completed=i, total=n or None)

            return record_video(
                video, stage, marker_size_m=marker_size, progress=progress, **options
            )
    if realsense is not None:
        from handlfd.capture.record import record_realsense

        with _progress() as bar:
            task = bar.add_task("recording: RealSense colour + depth", total=None)
            return record_realsense(
                realsense,
                stage,
                dictionary=options["dictionary"],
                marker_size_m=marker_size,
                progress=lambda i, n: bar.update(task, completed=i),
                on_sample=options.get("on_sample"),
            )
    err_console.print(f"recording from camera {camera}: Ctrl-C (or q) ends it")
    return record_camera(camera, stage, marker_size_m=marker_size, **options)  # type: ignore[arg-type]


#: The columns of a segment's line while recording: those of ``segment``'s table, and when
#: the segment was final.
LIVE_COLUMNS = (*SEGMENT_COLUMNS, "final at [s]")


def _live_line(*cells: object) -> str:
    """One line of the segments printed while recording (the header with LIVE_COLUMNS)."""
    widths = (3, -10, 6, 9, 7, 8, 12)  # negative: left-aligned
    text = [f"{c!s:<{-w}}" if w < 0 else f"{c!s:>{w}}" for c, w in zip(cells, widths, strict=True)]
    return "  ".join(text).rstrip()


def _live_cells(n: int, seg: Any, now: float) -> tuple[object, ...]:
    """Segment ``n``'s cells under LIVE_COLUMNS (as ``segment``'s table shows them)."""
    final_at = float(seg.extra.get("final_at", now))
    return (*segment_cells(n, seg), f"{final_at:.2f}")


def _live_segmentation(*, threaded: bool) -> Any:
    """The segmentation while recording: a line per segment once it is final (on stdout,
    under a header); ``threaded`` for a camera (its frames never wait)."""
    from handlfd import workflow
    from handlfd.capture.live import LiveSegmentation

    # On a terminal the lines go where the progress bar is drawn, so that they show above
    # it (stdout's console would write into the bar's line); else to stdout.
    lines = err_console if out_console.is_terminal and err_console.is_terminal else out_console
    printed: list[Any] = []

    def print_segments(segments: list[Any], now: float) -> None:
        for seg in segments:
            printed.append(seg)
            lines.print(_live_line(*_live_cells(len(printed), seg, now)))

    err_console.print("segmenting while recording: each skill is printed once it is final")
    lines.print(_live_line(*LIVE_COLUMNS))
    return LiveSegmentation(workflow.online_segmenter(), print_segments, threaded=threaded)


def _finish_live(segmenter: Any, stage: Path, out: Path) -> Path | None:
    """The end of the segmentation while recording (None: there was none): the rest printed,
    the segments written to ``stage/segments.json``; the file they will be in, or None and a
    note why the segmentation stopped (the recording is kept all the same)."""
    from handlfd.capture.live import LIVE_SEGMENTS

    if segmenter is None:
        return None
    if segmenter.write(stage, recording=out.name) is not None:
        return out / LIVE_SEGMENTS
    at = "" if segmenter.failed_at is None else f" at {segmenter.failed_at:.2f} s"
    _note(
        f"the segmentation while recording stopped{at} ({segmenter.failure}); the recording "
        f"is kept: segment it with handlfd segment {out} --online --out SEGMENTS.json"
    )
    return None


class BoardKind(StrEnum):
    chessboard = "chessboard"
    charuco = "charuco"


@app.command("calibrate")
def calibrate_cmd(
    images: Annotated[list[Path], typer.Argument(metavar="IMAGES...", help="Views of the board.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="calibration.json to write.")],
    board: Annotated[BoardKind, typer.Option(help="The printed board.")] = BoardKind.chessboard,
    cols: Annotated[
        int,
        typer.Option(
            min=2, max=100, help="Chessboard: inner corners across; ChArUco: squares across."
        ),
    ] = 9,
    rows: Annotated[
        int, typer.Option(min=2, max=100, help="Inner corners (chessboard) or squares down.")
    ] = 6,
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
    ros: Annotated[
        int | None,
        typer.Option(help="ROS version, 1 or 2 (default: 1 for FILE.bag, 2 for a folder)."),
    ] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing bag.")] = False,
) -> None:
    """A recording -> a ROS bag: PoseArray /handlfd/hand, /tf marker_<id> in frame camera."""
    from handlfd.recording import read_recording

    version = ros if ros is not None else (1 if out.suffix == ".bag" else 2)
    if version not in (1, 2):
        raise HandlfdError(f"--ros must be 1 or 2, not {version}.")
    recording = read_recording(rec)
    _export_bag(recording, out, version, force)
    out_console.print(f"ROS {version} bag: {out}")


def _export_bag(recording: Any, out: Path, version: int, force: bool) -> None:
    """The recording written as a ROS ``version`` bag at ``out``, staged beside it and moved
    into place when complete; an existing bag replaced only with ``force``, and never
    something that is not a bag."""
    import shutil
    import tempfile

    from handlfd.capture.rosbag import export_rosbag
    from handlfd.errors import OutputExistsError

    if out.exists():
        _refuse_existing(out, force)
        is_bag = (out / "metadata.yaml").is_file() if out.is_dir() else out.suffix == ".bag"
        if not is_bag:
            raise OutputExistsError(
                f"{out} is not a ROS bag; refusing to replace it even with --force: "
                "choose another --out."
            )
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    try:
        export_rosbag(recording, staging / out.name, ros=version)
        old = staging / ".old"
        if out.exists():
            out.rename(old)
        (staging / out.name).rename(out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
