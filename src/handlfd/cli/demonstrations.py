"""Verbs on a demonstration: process, segment, evaluate, templates."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from handlfd.cli.common import (
    SEGMENT_COLUMNS,
    AxisRemapOption,
    ForceRun,
    HandFilter,
    Method,
    RecArg,
    RunOut,
    Search,
    TemplatesOption,
    _print_processing,
    _process_noted,
    _progress,
    _refuse_existing,
    app,
    err_console,
    out_console,
    segment_cells,
)

# -- process's options

Rate = Annotated[float, typer.Option(help="Rate of the uniform output time base [Hz].")]
TcpCutoff = Annotated[float, typer.Option(help="Smoother cut-off for the hand keypoints [Hz].")]
OrientationCutoff = Annotated[
    float, typer.Option(help="Smoother cut-off for the TCP orientation [Hz].")
]
ObjectCutoff = Annotated[float, typer.Option(help="Smoother cut-off for moving objects [Hz].")]
MaxGap = Annotated[
    float, typer.Option(help="Longest gap [s] the smoother fills; longer ones stay missing.")
]
HandFilterOption = Annotated[
    HandFilter,
    typer.Option(help="adaptive (penalised, speed-adaptive) or butterworth (the thesis's)."),
]


@app.command()
def process(
    rec: RecArg,
    out: RunOut,
    rate: Rate = 30.0,
    tcp_cutoff: TcpCutoff = 1.7,
    orientation_cutoff: OrientationCutoff = 1.0,
    object_cutoff: ObjectCutoff = 2.0,
    max_gap: MaxGap = 2.0,
    axis_remap: AxisRemapOption = None,
    hand_filter: HandFilterOption = "adaptive",  # type: ignore[assignment]
    plots: Annotated[bool, typer.Option(help="Write the PNG plots.")] = True,
    force: ForceRun = False,
) -> None:
    """Clean a recording: reference frame, gap repair, filtering, TCP pose, features.

    Writes demonstration.npz, processing.json and plots (trajectories_3d.png,
    euler_angles.png, tcp_kinematics.png, features.png) into the run folder.
    """
    from handlfd.processing import ProcessingConfig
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
    processed = _process_into(out, recording, config, plots=plots, force=force)
    _print_processing(processed.report, out)


def _process_into(out: Path, recording: Any, config: Any, *, plots: bool, force: bool) -> Any:
    """The recording processed; demonstration.npz, processing.json (and the plots) into
    the run folder ``out``."""
    from handlfd.outputs import staged_output

    if plots:
        from handlfd.features.plots import PLOT_FILES, write_all
    steps = 2 + (len(PLOT_FILES) if plots else 0)  # processing, writing, each plot
    with staged_output(out, force=force) as stage, _progress() as bar:
        task = bar.add_task("processing", total=steps)
        processed = _process_noted(recording, config)
        bar.update(task, advance=1, description="writing")
        processed.save(stage)
        bar.advance(task)
        if plots:

            def plotting(name: str) -> None:
                done = 2 + PLOT_FILES.index(name)
                bar.update(task, completed=done, description=f"plotting {name}")

            write_all(processed, stage, recording.labels, progress=plotting)
        bar.update(task, completed=steps, description="processed")
    return processed


# -- segment's options

SegmentsOut = Annotated[
    Path, typer.Option("--out", "-o", help="Segments file to write (labels schema).")
]
MethodOption = Annotated[Method, typer.Option(help="hmm (templates), rules, finger or proximity.")]
SearchOption = Annotated[
    Search,
    typer.Option(help="hmm search: optimal (dynamic programming) or greedy (the thesis's)."),
]
Dtw = Annotated[bool, typer.Option(help="DTW-align segments to the template means before scoring.")]


Chart = Annotated[
    bool, typer.Option(help="Draw the chart: the features and the segments, OUT.png.")
]
Online = Annotated[
    bool,
    typer.Option(
        help="Replay the recording through the online segmenter (hmm): each "
        'segment with "final_at" [s], when it was final.'
    ),
]


@app.command("segment")
def segment_cmd(
    rec: RecArg,
    out: SegmentsOut,
    method: MethodOption = Method.hmm,
    search: SearchOption = Search.optimal,
    templates: TemplatesOption = None,
    dtw: Dtw = False,
    chart: Chart = True,
    force: Annotated[bool, typer.Option(help="Replace an existing segments file.")] = False,
    online: Online = False,
) -> None:
    """Cut a demonstration into skills; writes the segments (labels schema) and a chart."""
    from handlfd.errors import HandlfdError
    from handlfd.recording import Labels, read_recording, write_labels
    from handlfd.segmentation.api import load_templates

    _refuse_existing(out, force)
    if online and (method != Method.hmm or dtw):
        raise HandlfdError("--online segments with the hmm method without --dtw; drop the other.")
    recording = read_recording(rec)
    tpl = load_templates(templates) if method == Method.hmm else None
    with _progress() as bar:
        task = bar.add_task("processing", total=3)
        processed = _process_noted(recording)
        bar.update(task, advance=1, description="segmenting")
        labels = _segments(recording, processed, method, search, tpl, dtw, online)
        labels = Labels(labels.segments, recording=rec.name, extra=labels.extra)
        bar.update(task, advance=1, description="writing")
        write_labels(labels, out)
        if chart:
            from handlfd.features.plots import plot_features

            plot_features(processed, out.with_suffix(".png"), labels)
        bar.advance(task)
    _print_segments(labels, f"{method.value} segments -> {out}")
    if chart:
        err_console.print(f"chart: {out.with_suffix('.png')}")


def _segments(  # type: ignore[no-untyped-def]
    recording, processed, method: Method, search: Search, tpl, dtw: bool, online: bool
) -> Any:
    """The recording's segments: the chosen method on its processed demonstration, or the
    recording replayed through the online segmenter."""
    from handlfd import workflow

    if online:
        return workflow.segment_online(recording, templates=tpl, search=search.value)
    return workflow.segment(
        processed.demonstration, method=method.value, search=search.value,  # type: ignore[arg-type]
        templates=tpl, dtw=dtw,
    )  # fmt: skip


def _print_segments(labels: Any, title: str) -> None:
    """The segments as a table: skill (or state), object, start and end [s], score."""
    table = Table(title=title)
    for col in SEGMENT_COLUMNS:
        table.add_column(col)
    for i, seg in enumerate(labels, 1):
        table.add_row(*segment_cells(i, seg))
    out_console.print(table)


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
    from handlfd.segmentation.training import find_labelled_recordings
    from handlfd.skills import load_skill_config
    from handlfd.workflow import train_templates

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
