"""Verbs for people: report, ui, demo."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Annotated

import typer

from handlfd.cli.common import (
    ADAPT_FILES,
    DEMO_MOVE,
    _note,
    _print_execution,
    _print_processing,
    _print_summary,
    _process_noted,
    _progress,
    _refuse_existing,
    app,
    bundled_demo_path,
    err_console,
    out_console,
    write_execution,
)
from handlfd.cli.robot import _adapt_into
from handlfd.errors import HandlfdError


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
