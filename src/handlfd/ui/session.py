"""What the web application does, without the web: open, correct, relocate, run, export.

A :class:`Session` holds one recording, its processed demonstration, its
segments (its ``labels.json``, else the ``segments.json`` found while it was
recorded, else handlfd's segmentation) and the task program derived from them.
Corrections of the segments are checked (grammar, lengths, a program must
follow from them), saved to the recording's ``labels.json`` (an existing one is
kept once as ``labels.orig.json``) and the program is re-derived into the
session's work folder. Relocations are kept as moves; :meth:`Session.run` adapts the program
and simulates it into a fresh run folder of the work folder.
"""

from __future__ import annotations

import json
import shutil
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from handlfd.capture.live import LIVE_SEGMENTS
from handlfd.errors import HandlfdError
from handlfd.recording import Labels, read_labels, read_recording, write_labels
from handlfd.segmentation import edit
from handlfd.skills import default_skill_config

#: Marks labels.json files the application wrote.
UI_SOURCE = "handlfd ui"

Progress = Callable[[float, str], None]


@dataclass
class RunOutcome:
    """One Run: its folder, the execution result and the robot's motion for playback."""

    folder: Path
    result: Any
    robot: Any  # robot_view.RobotRun
    moves: dict[int, tuple[float, float, float]]


def _is_recording(path: Path) -> bool:
    return (path / "hand_trajectory.csv").is_file()


def locate(path: Path) -> tuple[Path, Path | None]:
    """The recording folder of ``path`` (a recording or a run folder) and the run's segments."""
    path = Path(path)
    if not path.is_dir():
        raise HandlfdError(f"{path} is not a folder; give a recording folder or a run folder.")
    if _is_recording(path):
        return path, None
    info_file = path / "run.json"
    rec = path / "recording"
    if info_file.is_file():
        try:
            info = json.loads(info_file.read_text(encoding="utf-8"))
            named = info.get("recording")
        except (OSError, ValueError):
            named = None
        if named:
            candidate = Path(named) if Path(named).is_absolute() else path / named
            if _is_recording(candidate):
                rec = candidate
    if not _is_recording(rec):
        raise HandlfdError(
            f"{path} is neither a recording (hand_trajectory.csv, object_trajectory.csv, "
            "coordinate_frame.csv) nor a run folder with its recording; open one of those."
        )
    segments = path / "segments.json"
    return rec, segments if segments.is_file() else None


#: Why a hand-only recording has no task program (its segments can still be corrected).
HAND_ONLY = (
    "a hand-only recording (no object marker is ever seen): its skills can be looked at and "
    "corrected, but a robot program needs at least one object with a marker in view"
)


class Session:
    """One recording being looked at, corrected, relocated and run."""

    def __init__(
        self,
        path: str | Path,
        workdir: str | Path | None = None,
        *,
        resegment: bool = False,
        progress: Progress | None = None,
    ) -> None:
        from handlfd import workflow
        from handlfd.recording import validate_recording
        from handlfd.recording.summary import summarize

        say = progress or (lambda f, m: None)
        self.path = Path(path)
        self.recording_dir, run_segments = locate(self.path)
        if workdir is None:
            workdir = (
                self.path / "ui"
                if run_segments is not None or self.path != self.recording_dir
                else self.path.parent / f"{self.path.name}-ui"
            )
        self.workdir = Path(workdir)
        self.config = default_skill_config()
        self._lock = threading.Lock()
        say(0.05, "reading the recording")
        self.recording = validate_recording(read_recording(self.recording_dir))
        self.summary = summarize(self.recording)
        say(0.2, "processing (filling gaps, smoothing, mapping the hand to the gripper)")
        #: What the workflow said once (how the reference frame was found, an optional
        #: package missing).
        self.notes: list[str] = []
        self.demo = workflow.process(self.recording, say=self._note).demonstration
        say(0.6, "segmenting")
        labels = self.recording.labels
        self.labels_source = "labels.json"
        if run_segments is not None and not (
            labels is not None and labels.extra.get("source") == UI_SOURCE
        ):
            labels, self.labels_source = read_labels(run_segments), "segments.json of the run"
        live = self.recording_dir / LIVE_SEGMENTS
        if labels is None and live.is_file():
            labels = read_labels(live, allow_null_skill=True)
            self.labels_source = "the segmentation while recording"
        if labels is None or resegment:
            labels = workflow.segment(self.demo)
            self.labels_source = "handlfd's segmentation (hmm)"
        self.labels: Labels = labels
        self.program: Any = None
        self.program_problem: str | None = None
        say(0.85, "deriving the task program")
        try:
            self.program, self.program_problem = self._program_or_problem(labels)
        except HandlfdError as exc:
            self.program_problem = str(exc)
        self.moves: dict[int, tuple[float, float, float]] = {}
        self.last_run: RunOutcome | None = None
        self._history: list[Labels] = []
        say(1.0, "ready")

    # -- the demonstration ----------------------------------------------------------------

    @property
    def duration(self) -> float:
        return float(self.demo.t[-1] - self.demo.t[0])

    def segment_index_at(self, t: float) -> int:
        return int(self.labels.index_at(np.array([t]))[0])

    # -- corrections ------------------------------------------------------------------------

    def _derive(self, labels: Labels) -> Any:
        """The task program of ``labels`` with its DMPs (without movement-primitives: none,
        the planner moves the arm, said once in :attr:`notes`)."""
        from handlfd import workflow

        program, _ = workflow.program(
            self.demo, labels, source=str(self.recording_dir), say=self._note
        )
        return program

    def _note(self, text: str) -> None:
        if text not in self.notes:
            self.notes.append(text)

    def _program_or_problem(self, labels: Labels) -> tuple[Any, str | None]:
        """The task program of ``labels``, or None and the first reason the segments are not
        valid yet. Raises what deriving the program raises."""
        problems = edit.segment_problems(labels, self.config)
        if problems:
            return None, f"{problems[0]} ({len(problems)} problem(s) left to correct)"
        if self.demo.object_ids.size == 0:  # hand only: segments to look at, no program
            return None, HAND_ONLY
        return self._derive(labels), None

    def _commit(self, labels: Labels) -> None:
        """Make ``labels`` current if a program follows from them; save both.

        Segments that were invalid already (loaded so) may be mended one edit at a time:
        while problems are left, they are saved without a program.
        """
        try:
            program, problem = self._program_or_problem(labels)
        except HandlfdError as exc:
            raise edit.EditRefused(f"no task program follows from this: {exc}") from None
        self._history.append(self.labels)
        self.labels, self.program, self.program_problem = labels, program, problem
        self.save()

    def save(self) -> list[Path]:
        """Write the segments to the recording's labels.json and the program to the work folder."""
        target = self.recording_dir / "labels.json"
        backup = self.recording_dir / "labels.orig.json"
        if target.is_file() and not backup.exists():
            try:
                current = json.loads(target.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                current = {}
            if current.get("source") != UI_SOURCE:
                shutil.copy2(target, backup)
        labels = Labels(
            self.labels.segments,
            self.labels.recording or self.recording_dir.name,
            {**self.labels.extra, "source": UI_SOURCE},
        )
        try:
            write_labels(labels, target)
        except OSError as exc:
            raise HandlfdError(
                f"cannot write {target} ({exc.strerror}); copy the recording to a folder you "
                "may write and open that."
            ) from None
        self.labels = labels
        written = [target]
        if self.program is not None:
            self.workdir.mkdir(parents=True, exist_ok=True)
            written.append(self.program.save(self.workdir / "program.json"))
        return written

    def change(self, i: int, skill: str, obj: int | None) -> None:
        self._commit(edit.change_segment(self.labels, i, skill, obj, self.config))

    def move_start(self, i: int, t: float) -> None:
        self._commit(edit.move_boundary(self.labels, i, t, self.config))

    def split(self, i: int, t: float, skill: str, obj: int | None) -> None:
        self._commit(edit.split_segment(self.labels, i, t, skill, obj, self.config))

    def merge(self, i: int) -> None:
        self._commit(edit.merge_segments(self.labels, i, self.config))

    def undo(self) -> None:
        if not self._history:
            raise edit.EditRefused("nothing to undo.")
        labels = self._history.pop()
        self.program, self.program_problem = self._program_or_problem(labels)
        self.labels = labels
        self.save()

    # -- objects ----------------------------------------------------------------------------

    def _require_program(self) -> Any:
        if self.program is None:
            raise HandlfdError(
                f"there is no task program yet ({self.program_problem}); correct the segments "
                "first."
            )
        return self.program

    def object_ids(self) -> list[int]:
        return sorted(self._require_program().objects)

    def initial_pose(self, marker: int) -> tuple[float, float, float]:
        """Where the demonstration had object ``marker``: x, y [m], yaw [deg]."""
        T = self._require_program().objects[marker]
        return float(T[0, 3]), float(T[1, 3]), float(np.degrees(np.arctan2(T[1, 0], T[0, 0])))

    def pose(self, marker: int) -> tuple[float, float, float]:
        """Where object ``marker`` is now (initial pose plus its move)."""
        x, y, yaw = self.initial_pose(marker)
        dx, dy, dyaw = self.moves.get(marker, (0.0, 0.0, 0.0))
        return x + dx, y + dy, yaw + dyaw

    def place_object(self, marker: int, x: float, y: float, yaw_deg: float) -> None:
        """Put object ``marker`` at x, y [m] turned to yaw [deg] before the task starts."""
        ids = self.object_ids()
        if marker not in ids:
            raise HandlfdError(
                f"there is no object {marker}; the task has {', '.join(map(str, ids))}."
            )
        if not all(np.isfinite([x, y, yaw_deg])):
            raise HandlfdError("x, y and yaw must be numbers.")
        from handlfd.generalization.relocation import relocation_problems

        x0, y0, yaw0 = self.initial_pose(marker)
        move = (x - x0, y - y0, yaw_deg - yaw0)
        moves = {**self.moves, marker: move}
        problems = relocation_problems(self.program, moves)
        if problems:
            raise HandlfdError(problems[0])
        if max(abs(move[0]), abs(move[1])) < 1e-6 and abs(move[2]) < 1e-6:
            self.moves.pop(marker, None)
        else:
            self.moves[marker] = move

    def reset_objects(self) -> None:
        self.moves.clear()

    # -- run --------------------------------------------------------------------------------

    def _next_run_folder(self) -> Path:
        n = 1
        while (self.workdir / f"run-{n:03d}").exists():
            n += 1
        return self.workdir / f"run-{n:03d}"

    def run(self, progress: Progress | None = None, *, video: bool = True) -> RunOutcome:
        """Adapt the program to the current object poses, simulate it, keep it in a run folder."""
        from handlfd import workflow
        from handlfd.outputs import staged_output
        from handlfd.simulation.video import VideoRecorder, ensure_offscreen_gl
        from handlfd.ui.robot_view import PoseRecorder

        ensure_offscreen_gl()
        say = progress or (lambda f, m: None)
        program = self._require_program()
        if not self._lock.acquire(blocking=False):
            raise HandlfdError("a run is in progress; wait for it to finish.")
        try:
            moves = dict(self.moves)
            learned = any(s.motion is not None for s in program.steps)
            task = workflow.adapt(program, moves, motion="dmp" if learned else "planner")
            adapted = task.program
            # The robot takes about as long as the hand did; the bar stops short of the end.
            expected = max(1.0, 1.3 * sum(float(s.duration_s or 0.0) for s in adapted.steps))
            say(0.02, "planning the adapted task")
            recorder = PoseRecorder(
                VideoRecorder() if video else None,
                on_frame=lambda t: say(min(0.95, 0.05 + 0.9 * t / expected), "simulating"),
            )
            folder = self._next_run_folder()
            self.workdir.mkdir(parents=True, exist_ok=True)
            with staged_output(folder) as stage:
                result = workflow.run(task, video=recorder)
                say(0.96, "writing the run")
                self._write_run(stage, program, adapted, result, recorder, moves)
            outcome = RunOutcome(folder, result, recorder.run(), moves)
            self.last_run = outcome
            say(1.0, "done")
            return outcome
        finally:
            self._lock.release()

    def _write_run(
        self, stage: Path, program: Any, adapted: Any, result: Any, recorder: Any, moves: Any
    ) -> None:
        from handlfd.simulation.executor import write_execution

        write_labels(self.labels, stage / "segments.json")
        program.save(stage / "program.json")
        adapted_dir = stage / "adapted"
        adapted_dir.mkdir()
        adapted.save(adapted_dir / "program.json")
        write_execution(adapted_dir, result, recorder.video)
        info = {
            "command": "ui",
            "recording": str(self.recording_dir.resolve()),
            "summary": {**self.summary, "source": str(self.recording_dir)},
            "relocation": {
                "moves": {str(k): list(v) for k, v in moves.items()},
                "execution": result.to_json(),
            },
        }
        (stage / "run.json").write_text(json.dumps(info, indent=2) + "\n")

    # -- exports ----------------------------------------------------------------------------

    def export(self, what: str) -> tuple[str, bytes]:
        """File name and content of an export: the program (adapted to the objects' current
        poses), or the last run's joint trajectory, video or report."""
        if what == "program":
            # What Run executes: the program with the objects where they are now.
            program = self._require_program().relocated(self.moves)
            return "program.json", (json.dumps(program.to_json(), indent=2) + "\n").encode()
        run = self.last_run
        if run is None:
            raise HandlfdError(f"there is no run to export the {what} of yet; press Run first.")
        if what == "trajectory":
            return "joint_trajectory.csv", (
                run.folder / "adapted/joint_trajectory.csv"
            ).read_bytes()
        if what == "video":
            video = run.folder / "adapted" / "video.mp4"
            if not video.is_file():
                raise HandlfdError("this run was simulated without video.")
            return "video.mp4", video.read_bytes()
        if what == "report":
            from handlfd.report import write_report

            return "report.html", write_report(run.folder).read_bytes()
        raise HandlfdError(f"unknown export {what!r}; use program, trajectory, video or report.")
