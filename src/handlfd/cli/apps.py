"""Verbs for people: report, ui, demo."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Annotated

import typer

from handlfd.cli.common import (
    ForceRun,
    RunOut,
    _note,
    _print_execution,
    _print_processing,
    _print_summary,
    _progress,
    _refuse_existing,
    app,
    bundled_demo_path,
    err_console,
    out_console,
)
from handlfd.errors import HandlfdError


@app.command("report")
def report_cmd(
    run: Annotated[
        Path, typer.Argument(metavar="RUN", help="Run folder (of demo, process, simulate, adapt).")
    ],
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="HTML file (default RUN/report.html).")
    ] = None,
    force: Annotated[
        bool, typer.Option(help="Replace an existing report (--out, or RUN/report.html).")
    ] = False,
) -> None:
    """One self-contained HTML report of a run: plots, skills, program, runs, videos."""
    from handlfd.report import write_report

    _refuse_existing(out if out is not None else run / "report.html", force)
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
    out: RunOut = Path("handlfd-demo"),
    force: ForceRun = False,
) -> None:
    """Run handlfd on the bundled demonstration (scenario 1) and summarize it."""
    from handlfd import workflow
    from handlfd.outputs import staged_output

    with staged_output(out, force=force) as stage, _progress() as bar:
        task = bar.add_task("demo", total=8)
        done: list[str] = []

        def step(what: str) -> None:
            bar.update(task, advance=1 if done else 0, description=f"demo: {what}")
            done.append(what)

        run = workflow.demo(stage, out, step=step, say=_note)
        bar.update(task, completed=8)
    summary, segments, metrics = run.summary, run.taught.labels, run.metrics
    execution, adapted_execution, processed = run.execution, run.adapted, run.taught.processed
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
        for k, (dx, dy, yaw) in run.moves.items()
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
