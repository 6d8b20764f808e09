"""The whole pipeline on the bundled demonstration, into one run folder (``handlfd demo``)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from handlfd.workflow.robot import adapt, run, simulate, write_adapted
from handlfd.workflow.taught import Moves, Say, Taught, _quiet
from handlfd.workflow.teach import process, program, read, segment

if TYPE_CHECKING:
    from handlfd.processing import Processed
    from handlfd.recording import Labels, Recording
    from handlfd.simulation.executor import ExecutionResult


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
    processed.save(stage)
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
