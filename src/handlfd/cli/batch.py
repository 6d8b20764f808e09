"""The verb that runs many recordings: batch."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from handlfd.cli.common import (
    MOVE_METAVAR,
    _note,
    _parse_moves,
    _progress,
    app,
    out_console,
    styled,
)


class EngineChoice(StrEnum):
    auto = "auto"
    inline = "inline"
    processes = "processes"
    ray = "ray"


DirsArg = Annotated[
    list[Path],
    typer.Argument(
        metavar="DIR...", help="Folders of recordings: every recording folder under each."
    ),
]
BatchOut = Annotated[
    Path,
    typer.Option(
        "--out",
        "-o",
        help="Folder of the run folders (one per recording), summary.csv and summary.json "
        "(created; run again to finish a batch: complete run folders are skipped).",
    ),
]
BatchMove = Annotated[
    list[str] | None,
    typer.Option(
        "--move",
        metavar=MOVE_METAVAR,
        help="ID=DX,DY[,DYAW_DEG]: also run every task with object ID moved by DX, DY [m] and "
        "turned [deg], as handlfd adapt does; repeatable.",
    ),
]
Workers = Annotated[
    int | None, typer.Option(help="Recordings run at a time, a process each (default: the CPUs).")
]
Address = Annotated[
    str | None,
    typer.Option(help="Join the Ray cluster at this address, e.g. HOST:6379 (handlfd[cluster])."),
]
EngineOption = Annotated[
    EngineChoice,
    typer.Option(
        help="auto (local processes; one worker: this process; with --address: the Ray "
        "cluster), inline (this process), processes (local processes) or ray (a local Ray)."
    ),
]


@app.command("batch")
def batch_cmd(
    dirs: DirsArg,
    out: BatchOut,
    move: BatchMove = None,
    workers: Workers = None,
    address: Address = None,
    engine: EngineOption = EngineChoice.auto,
) -> None:
    """Process, segment, program and simulate every recording of folders: a run folder each
    and a summary (summary.csv, summary.json); exit 3 when a recording or its task failed."""
    from handlfd import workflow

    moves = _parse_moves(move or [])
    with _progress() as bar:
        task = bar.add_task("finding recordings", total=None)

        def progress(done: int, total: int, row: dict[str, Any]) -> None:
            bar.update(task, completed=done, total=total, description=f"batch: {row['run']}")

        result = workflow.batch(
            dirs,
            out,
            moves=moves,
            workers=workers,
            address=address,
            engine=engine.value,  # type: ignore[arg-type]
            progress=progress,
            say=_note,
        )
        bar.update(task, description="batch")
    _print_batch(result, out, bool(moves))
    if any(r["error"] or False in (r["success"], r["moved_success"]) for r in result.rows):
        raise typer.Exit(3)


def _print_batch(result: Any, out: Path, moved: bool) -> None:
    """A line per recording (what was found, whether its task ran, its worst object
    error, its time, its error sentence) and where the summary is."""
    table = Table(title=f"batch -> {out}")
    cols = ["run", "duration [s]", "skills", "success", "worst error [mm]"]
    cols += ["moved", "worst moved [mm]"] if moved else []
    for col in [*cols, "time [s]", "error"]:
        table.add_column(col)
    for row in result.rows:
        cells = [row["run"], _cell(row["duration_s"]), str(row["skills"])]
        cells += [_ok(row["success"]), _worst(row["object_errors_mm"])]
        if moved:
            cells += [_ok(row["moved_success"]), _worst(row["moved_object_errors_mm"])]
        table.add_row(*cells, f"{row['total_s']:.1f}", row["error"])
    out_console.print(table)
    failed = len(result.failed)
    out_console.print(
        styled(
            f"summary -> {out / 'summary.csv'}, {out / 'summary.json'}: "
            f"{_count(len(result.rows), 'recording')}, {result.ran} run, {result.skipped} "
            "skipped (complete), ",
            (f"{failed} failed", "red") if failed else ("none failed", "green"),
            f"; {result.engine}, {result.workers} worker(s), {result.wall_s:.1f} s",
        )
    )


def _count(n: int, what: str) -> str:
    return f"{n} {what}" + ("" if n == 1 else "s")


def _cell(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def _ok(value: bool | None) -> str:
    return "-" if value is None else ("yes" if value else "no")


def _worst(errors: dict[str, float] | None) -> str:
    return f"{max(errors.values()):.1f}" if errors else "-"
