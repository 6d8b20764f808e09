"""Many recordings through the chain, a run folder each and one summary (``handlfd batch``).

Every recording folder under the folders given (one holding ``hand_trajectory.csv``) is
read, processed, segmented, turned into its task program (with the segments' DMPs), run
segmented on the simulated arm and, with ``moves``, adapted to the moved objects and run
again. Each recording's run folder ``OUT/<name>/`` holds what ``handlfd process``,
``segment``, ``program``, ``simulate`` (and ``adapt``, in ``adapted/``) write:
demonstration.npz, processing.json, segments.json, program.json, execution.json,
joint_trajectory.csv, and run.json last. A run folder is staged and renamed into place
whole, and its run.json, the completion marker, is written last and atomically: a second
call skips the recordings whose folder holds it. ``OUT/summary.csv`` and
``OUT/summary.json`` hold a row per recording (:data:`SUMMARY_COLUMNS`); a recording that
fails gets its error sentence there and the others go on.

Where the recordings run (this process, local processes, a Ray cluster) is
:mod:`handlfd.workflow.parallel`'s.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from handlfd.errors import HandlfdError
from handlfd.recording.csvtable import write_text_atomic
from handlfd.workflow.parallel import Engine, check_workers, run_all
from handlfd.workflow.robot import adapt, run, simulate, write_adapted
from handlfd.workflow.taught import Moves, Say, Taught, _quiet
from handlfd.workflow.teach import process, program, read, segment

if TYPE_CHECKING:
    from handlfd.simulation.executor import ExecutionResult

#: The file that marks a run folder complete (written last, atomically).
COMPLETE_FILE = "run.json"
SUMMARY_CSV = "summary.csv"
SUMMARY_JSON = "summary.json"
#: The stages timed in every row, in order (``<stage>_s``, seconds of wall time).
STAGES = ("read", "process", "segment", "program", "simulate", "adapt")
#: The columns of summary.csv: the recording (its folder) and its run folder (under OUT),
#: its duration [s], the skills found (how many, and their sequence), whether the
#: segmented run succeeded and each object's final error [mm] (``marker=mm`` separated by
#: spaces), the same of the relocated run (with moves), the time of each stage [s], the
#: total [s], the error sentence (empty when it went through).
SUMMARY_COLUMNS = (
    "recording",
    "run",
    "duration_s",
    "skills",
    "sequence",
    "success",
    "object_errors_mm",
    "moved_success",
    "moved_object_errors_mm",
    *(f"{s}_s" for s in STAGES),
    "total_s",
    "error",
)
#: The columns that hold timings (what may differ between two runs of the same batch).
TIMING_COLUMNS = (*(f"{s}_s" for s in STAGES), "total_s")


@dataclass(frozen=True)
class BatchJob:
    """One recording of a batch: its folder, its run folder, the relocation to run."""

    source: str
    run: str
    name: str
    moves: Moves = field(default_factory=dict)


@dataclass(frozen=True)
class BatchResult:
    """What :func:`batch` did: a row per recording (in the order found; the skipped ones'
    read back from their run folders), how many ran and were skipped, where they ran."""

    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    engine: str
    workers: int
    wall_s: float

    @property
    def failed(self) -> list[dict[str, Any]]:
        """The rows of the recordings that did not go through (an error sentence)."""
        return [r for r in self.rows if r["error"]]


def find_recordings(dirs: Sequence[str | Path], out: str | Path | None = None) -> list[Path]:
    """Every recording folder (one holding hand_trajectory.csv) under each of ``dirs`` (a
    folder given may be one itself), in sorted order; hidden folders and ``out`` are not
    searched. One sentence for a folder that does not exist or holds no recording."""
    from handlfd.recording import FRAME_FILE, HAND_FILE, OBJECT_FILE

    skip = Path(out).resolve() if out is not None else None
    found: list[Path] = []
    for d in map(Path, dirs):
        if not d.is_dir():
            raise HandlfdError(f"{d} is not a folder; give folders that hold recordings.")
        here = sorted(
            p.parent
            for p in d.rglob(HAND_FILE)
            if not any(part.startswith(".") for part in p.parent.relative_to(d).parts)
            and (skip is None or not p.parent.resolve().is_relative_to(skip))
        )
        if not here:
            raise HandlfdError(
                f"{d} holds no recording folder (one with {HAND_FILE}, {OBJECT_FILE} and "
                f"{FRAME_FILE}); give the folder of your recordings."
            )
        found += [p for p in here if p not in found]
    return found


def run_names(recordings: Sequence[Path], dirs: Sequence[str | Path]) -> list[str]:
    """Each recording's run folder under OUT: its path under the folder given (that
    folder's name first when several are given; its own name when it is one)."""
    roots = [Path(d) for d in dirs]
    names = []
    for rec in recordings:
        root = next(r for r in roots if rec == r or rec.is_relative_to(r))
        rel = rec.relative_to(root).as_posix()
        name = root.resolve().name if rel == "." else rel
        if len(roots) > 1 and rel != ".":
            name = f"{root.resolve().name}/{rel}"
        names.append(name)
    clash = sorted({n for n in names if names.count(n) > 1})
    if clash:
        raise HandlfdError(
            f"two recordings would share the run folder {clash[0]!r}; give folders with "
            "different names."
        )
    inside = [(a, b) for a in names for b in names if b.startswith(a + "/")]
    if inside:
        raise HandlfdError(
            f"recording {inside[0][1]!r} is inside recording {inside[0][0]!r}; move it out, "
            "or give the folders to run one by one."
        )
    return names


def is_complete(run_folder: Path) -> bool:
    """Whether a run folder was written to its end (its completion marker is there)."""
    return (run_folder / COMPLETE_FILE).is_file()


def batch(
    dirs: Sequence[str | Path],
    out: str | Path,
    *,
    moves: Moves | None = None,
    workers: int | None = None,
    address: str | None = None,
    engine: Engine = "auto",
    progress: Callable[[int, int, dict[str, Any]], None] | None = None,
    say: Say = _quiet,
) -> BatchResult:
    """Every recording under ``dirs`` through the chain into ``out`` (a run folder each,
    summary.csv and summary.json): ``workers`` at a time (default: the CPUs), where
    ``engine`` says (:func:`handlfd.workflow.parallel.run_all`; ``address``: a Ray
    cluster's). Recordings whose run folder is complete are skipped and their rows read
    back; ``progress(done, total, row)`` is called as each recording is done (skipped ones
    first)."""
    out = Path(out)
    check_workers(workers)  # before any recording is looked for
    if out.exists() and not out.is_dir():
        raise HandlfdError(f"{out} is a file; --out must be a folder (created).")
    if moves:
        _check_moves(moves)
    recordings = find_recordings(dirs, out)
    names = run_names(recordings, dirs)
    jobs = [
        BatchJob(str(rec), str(out / name), name, dict(moves or {}))
        for rec, name in zip(recordings, names, strict=True)
    ]
    rows: dict[int, dict[str, Any]] = {}

    def done(i: int, row: dict[str, Any]) -> None:
        rows[i] = row
        if progress is not None:
            progress(len(rows), len(jobs), row)

    for i, job in enumerate(jobs):
        stored = _stored_row(job) if is_complete(Path(job.run)) else None
        if stored is not None:
            done(i, stored)
    todo = [i for i in range(len(jobs)) if i not in rows]
    start = time.perf_counter()
    pool = run_all(
        run_recording, [jobs[i] for i in todo], workers=workers, address=address, engine=engine,
        crashed=_crashed, say=say,
    )  # fmt: skip
    for k, row in pool.results:
        done(todo[k], row)
    result = BatchResult(
        [rows[i] for i in range(len(jobs))],
        len(todo),
        len(jobs) - len(todo),
        pool.engine,
        pool.workers,
        time.perf_counter() - start,
    )
    write_summary(out, result, moves or {})
    return result


def _check_moves(moves: Moves) -> None:
    """One sentence for moves that are no numbers, before anything runs."""
    from handlfd.generalization.relocation import move_value_problems

    for problem in move_value_problems(moves):
        raise HandlfdError(problem)


def _stored_row(job: BatchJob) -> dict[str, Any] | None:
    """The summary row a complete run folder keeps in its run.json (the run folder named
    as this batch names it); None when it ran other moves, or its run.json is not a
    batch's (the recording runs again)."""
    try:
        info = json.loads((Path(job.run) / COMPLETE_FILE).read_text())
        if info.get("command") != "batch" or info.get("moves") != _moves_json(job.moves):
            return None
        return {**info["batch"], "recording": job.source, "run": job.name}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def _moves_json(moves: Moves) -> dict[str, list[float]]:
    """Moves as run.json and summary.json keep them."""
    return {str(k): [float(x) for x in v] for k, v in moves.items()}


def run_recording(job: BatchJob) -> dict[str, Any]:
    """One recording through the chain into its run folder (what a worker runs): its
    summary row, with the error sentence when it failed (bad input: the sentence; anything
    else: what went wrong, as an internal error)."""
    from handlfd.outputs import staged_output

    times: dict[str, float] = {}
    notes: list[str] = []
    row = _row(job)
    start = time.perf_counter()
    try:
        _clear_stale_stages(Path(job.run))
        with staged_output(job.run, force=True) as stage:
            _chain(job, stage, row, times, notes.append)
            _timings(row, times, start)
            info = {
                "command": "batch",
                "recording": job.source,
                "moves": _moves_json(job.moves),
                "notes": notes,
                "outputs": [*_written(stage), COMPLETE_FILE],
                "batch": row,
            }
            write_text_atomic(stage / COMPLETE_FILE, json.dumps(info, indent=2) + "\n")
    except HandlfdError as exc:
        row["error"] = str(exc)
    except Exception as exc:  # the rest of the batch goes on; the row says what happened
        row["error"] = f"internal error: {type(exc).__name__}: {exc}"
    if row["error"]:
        _timings(row, times, start)
    return row


def _crashed(job: BatchJob, exc: BaseException) -> dict[str, Any]:
    """The row of a recording whose worker died under it."""
    row = _row(job)
    row["error"] = f"the worker running it ended abruptly ({type(exc).__name__}: {exc})"
    _timings(row, {}, time.perf_counter())
    return row


def _timings(row: dict[str, Any], times: dict[str, float], start: float) -> None:
    """Each stage's time and the total [s, to the ms] into ``row``."""
    row.update({f"{s}_s": round(times.get(s, 0.0), 3) for s in STAGES})
    row["total_s"] = round(time.perf_counter() - start, 3)


def _row(job: BatchJob) -> dict[str, Any]:
    """The row of a recording before it ran: nothing found yet, no error."""
    row: dict[str, Any] = {c: "" for c in SUMMARY_COLUMNS}
    row.update({"recording": job.source, "run": job.name, "duration_s": None, "skills": 0})
    row.update({"success": False, "object_errors_mm": {}})
    if job.moves:
        row.update({"moved_success": False, "moved_object_errors_mm": {}})
    else:
        row.update({"moved_success": None, "moved_object_errors_mm": None})
    return row


def _chain(
    job: BatchJob, stage: Path, row: dict[str, Any], times: dict[str, float], say: Say
) -> None:
    """read -> process -> segment -> program -> simulate (-> adapt) of one recording into
    ``stage``; what each finds into ``row`` as it is found (a later stage's error leaves
    it), the time of each into ``times``."""
    from handlfd.recording import Labels, write_labels
    from handlfd.simulation.executor import write_execution

    t = time.perf_counter

    def lap(name: str, since: float) -> float:
        now = t()
        times[name] = now - since
        return now

    since = t()
    recording = read(job.source)
    since = lap("read", since)
    row["duration_s"] = round(float(recording.duration), 3)
    processed = process(recording, say=say)
    processed.save(stage)
    since = lap("process", since)
    found = segment(processed.demonstration)
    labels = Labels(found.segments, recording=job.source, extra=found.extra)
    write_labels(labels, stage / "segments.json")
    since = lap("segment", since)
    row["skills"] = len(labels.skills)
    row["sequence"] = " -> ".join(str(s) for s in labels.skills)
    made, dmps = program(processed.demonstration, labels, source=job.source, say=say)
    made.save(stage / "program.json")
    since = lap("program", since)
    taught = Taught(recording, processed, labels, made, dmps)
    execution = simulate(taught)
    write_execution(stage, execution, None)
    since = lap("simulate", since)
    row.update(_results(execution, ""))
    if job.moves:
        (stage / "adapted").mkdir()
        moved = adapt(taught, job.moves)
        adapted = run(moved)
        write_adapted(stage / "adapted", moved, adapted)
        lap("adapt", since)
        row.update(_results(adapted, "moved_"))


def _results(result: ExecutionResult, prefix: str) -> dict[str, Any]:
    """A run's success and each object's final error [mm, to 0.01 mm]."""
    errors = {m: round(1000 * float(o["error_m"]), 2) for m, o in result.objects.items()}
    return {f"{prefix}success": bool(result.success), f"{prefix}object_errors_mm": errors}


def _written(stage: Path) -> list[str]:
    """The files in ``stage`` (paths under it, sorted)."""
    return sorted(p.relative_to(stage).as_posix() for p in stage.rglob("*") if p.is_file())


def _clear_stale_stages(run_folder: Path) -> None:
    """The staging folders a run killed before its end left beside ``run_folder``."""
    import shutil

    parent = run_folder.parent
    if parent.is_dir():
        for p in parent.glob(f".{run_folder.name}.*.partial"):
            shutil.rmtree(p, ignore_errors=True)


def summary_cells(row: dict[str, Any]) -> dict[str, str]:
    """A row's cells as summary.csv writes them (errors ``marker=mm`` by spaces, ``None``
    empty)."""

    def cell(value: Any) -> str:
        if value is None:
            return ""
        if isinstance(value, dict):
            return " ".join(f"{k}={v:.2f}" for k, v in value.items())
        return str(value)

    return {c: cell(row.get(c)) for c in SUMMARY_COLUMNS}


def write_summary(out: Path, result: BatchResult, moves: Moves) -> None:
    """summary.csv (a row per recording) and summary.json (the rows, and how the batch ran:
    the moves, the engine, the workers, how many ran and were skipped, its wall time)."""
    import csv
    import io

    out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in result.rows:
        writer.writerow(summary_cells(row))
    write_text_atomic(out / SUMMARY_CSV, buf.getvalue())
    info = {
        "command": "batch",
        "moves": _moves_json(moves),
        "engine": result.engine,
        "workers": result.workers,
        "ran": result.ran,
        "skipped": result.skipped,
        "wall_s": round(result.wall_s, 3),
        "recordings": result.rows,
    }
    write_text_atomic(out / SUMMARY_JSON, json.dumps(info, indent=2) + "\n")
