"""The Robot and Export panels of the web application: run the program on the simulated
robot where the objects are now, say how it went, and send the results to the browser.

:class:`RunPanel` is a part of :class:`handlfd.ui.app.App`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from handlfd.errors import HandlfdError
from handlfd.simulation.events import (
    ClampedToReach,
    CorrectionBlocked,
    CorrectionOutOfReach,
    CorrectivePlace,
    CorrectivePush,
    Event,
    GraspRetry,
    PushLeaned,
    PushReplanned,
)

if TYPE_CHECKING:
    from handlfd.simulation.result import StepRecord

EXPORTS = (
    ("program", "program.json"),
    ("trajectory", "joint trajectory (CSV)"),
    ("video", "video (MP4)"),
    ("report", "report (HTML)"),
)


class RunPanel:
    """Run the robot and export what it made."""

    # Set by App: the robot's run and the controls the run changes.
    robot: Any
    play: Any
    time: Any
    view_dropdown: Any
    result_text: Any
    _playing: bool
    # Of App and SceneView.
    _progress: Callable[[float, str], None]
    _info: Callable[[str], None]
    _require_session: Callable[[], Any]
    _build_robot: Callable[[Any], None]
    _set_view: Callable[[str], None]

    def _on_run(self, _: Any) -> None:
        s = self._require_session()
        self._playing = False
        self.play.value = False
        self.result_text.content = "*running…*"
        try:
            outcome = s.run(self._progress)
        except Exception as exc:  # the panel answers whatever the run ends with
            self.result_text.content = f"**Not run:** {exc}"
            raise
        result = outcome.result
        self.robot = outcome.robot
        self._build_robot(outcome.robot)
        verdict = "**success**" if result.success else "**failed**"
        rows = ["| cube | error [mm] |", "|---|---|"]
        for m, d in sorted(result.objects.items(), key=lambda kv: int(kv[0])):
            rows.append(f"| {m} | {1000 * float(d['error_m']):.1f} |")
        moved = ", ".join(f"cube {m}" for m in sorted(outcome.moves)) or "nothing moved"
        self.result_text.content = (
            f"Result: {verdict} ({moved}; {result.sim_time_s:.1f} s of robot time, "
            f"{result.wall_time_s:.1f} s to simulate)\n\n"
            + "\n".join(rows)
            + "\n\n"
            + "".join(f"- {note}\n" for note in _run_notes(result.events, result.steps))
            + f"\nRun folder: `{outcome.folder}`"
        )
        self.view_dropdown.value = "robot run"
        self._set_view("robot run")
        self.time.value = 0.0
        self._playing = True
        self.play.value = True
        self._info("the robot's run plays in the 3D view.")

    def _on_export(self, what: str, event: Any) -> None:
        s = self._require_session()
        name, content = s.export(what)
        client = event.client
        if client is None:
            raise HandlfdError("the download needs a browser tab; open the page and try again.")
        client.send_file_download(name, content, save_immediately=True)
        self._info(f"{name} sent ({len(content) / 1024:.0f} KiB).")


def _run_notes(events: list[Event], steps: list[StepRecord]) -> list[str]:
    """What the robot did differently from the plan: corrections, poses out of reach,
    generated motions bent or replaced, steps not reached."""
    notes = []
    for st in steps:
        if (st.motion or "").endswith("(corrected)"):
            notes.append(
                f"step {st.step} ({st.what}): generated motion bent onto its goal "
                f"({1000 * (st.generated_end_error_m or 0.0):.0f} mm off)"
            )
        elif st.motion_note:
            notes.append(f"step {st.step} ({st.what}): planner instead ({st.motion_note})")
        if not st.reached:
            notes.append(
                f"step {st.step} ({st.what}) **did not reach its goal** "
                f"({1000 * st.end_error_m:.0f} mm off)"
            )
    for e in events:
        if isinstance(e, ClampedToReach | PushLeaned):
            notes.append(e.sentence())
        elif isinstance(e, CorrectivePush):
            leaned = f", fingers leaned {e.leaned_deg:.0f} deg to reach it" if e.leaned_deg else ""
            notes.append(f"cube {e.object} pushed again ({1000 * e.error_m:.0f} mm off{leaned})")
        elif isinstance(e, CorrectivePlace):
            notes.append(
                f"cube {e.object} picked up and set down on its target "
                f"({1000 * e.error_m:.0f} mm off, no push could correct it)"
            )
        elif isinstance(e, PushReplanned):
            notes.append(
                f"cube {e.object} pushed from where it was seen "
                f"({1000 * e.moved_m:.0f} mm from where the plan left it)"
            )
        elif isinstance(e, CorrectionOutOfReach):
            notes.append(f"cube {e.object}: no {e.correction} (out of the arm's reach)")
        elif isinstance(e, CorrectionBlocked):
            notes.append(f"cube {e.object}: no {e.correction} ({e.reason})")
        elif isinstance(e, GraspRetry):
            notes.append(f"grasp of cube {e.object} made again ({e.reason})")
    return notes
