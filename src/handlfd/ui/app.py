"""``handlfd ui``: the web application (viser: 3D scene and controls in the browser).

Left: the 3D scene (table, objects, the hand and its TCP path coloured by
skill, or the simulated robot after a Run). Right: the controls, top to
bottom the way a user works: open a recording, play it, correct its
segments, move objects, run the robot, export. Every long step shows a
progress bar; every refusal or error shows as a message, never a frozen page.
"""

from __future__ import annotations

import contextlib
import functools
import io
import logging
import shutil
import threading
import time
import traceback
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from handlfd.errors import HandlfdError
from handlfd.processing.plots import SKILL_COLORS
from handlfd.ui.editor import ProgramEditor
from handlfd.ui.run_panel import EXPORTS, RunPanel
from handlfd.ui.scene import SceneView

log = logging.getLogger("handlfd.ui")


class App(SceneView, ProgramEditor, RunPanel):
    """The controls and the scene of one browser application (shared by all its tabs).

    The parts are mixed in: :class:`~handlfd.ui.scene.SceneView` (the 3D view),
    :class:`~handlfd.ui.editor.ProgramEditor` (segments and objects) and
    :class:`~handlfd.ui.run_panel.RunPanel` (run and export); here are the controls,
    the feedback and opening a recording.
    """

    def __init__(self, server: Any, home: Path, *, resegment: bool = False) -> None:
        self.server = server
        self.home = home
        self.resegment = resegment
        self.session: Any = None
        self.robot: Any = None
        self.view = "demonstration"
        self._playing = False
        self._busy = threading.Lock()
        self._robot_nodes: dict[int, Any] = {}
        self._scene_nodes: dict[str, Any] = {}
        self._handles: dict[int, Any] = {}
        self._syncing = False
        server.scene.set_up_direction("+z")
        server.initial_camera.position = (1.0, -0.95, 0.75)
        server.initial_camera.look_at = (0.2, 0.0, 0.05)
        server.initial_camera.up = (0.0, 0.0, 1.0)
        self._build_gui()
        self._play_thread = threading.Thread(target=self._play_loop, daemon=True)
        self._play_thread.start()

    # -- feedback ---------------------------------------------------------------------------

    def _notify(self, title: str, body: str, color: str) -> None:
        for client in self.server.get_clients().values():
            client.add_notification(title, body, color=color, auto_close_seconds=12.0)

    def _error(self, message: str) -> None:
        self.message.content = f"**Refused / error:** {message}"
        self._notify("handlfd", message, "red")

    def _info(self, message: str) -> None:
        self.message.content = message

    def _progress(self, fraction: float, what: str) -> None:
        self.bar.visible = True
        self.bar.value = float(100 * min(max(fraction, 0.0), 1.0))
        self.progress_text.content = f"*{what}*"

    def _done(self) -> None:
        self.bar.visible = False
        self.progress_text.content = ""

    def _action(self, func: Callable[..., None]) -> Callable[[Any], None]:
        """A GUI callback: one at a time, errors shown as messages, progress cleared."""

        @functools.wraps(func)
        def run(event: Any) -> None:
            if not self._busy.acquire(blocking=False):
                self._error("busy with the previous step; wait for it to finish.")
                return
            try:
                func(event)
            except HandlfdError as exc:
                self._error(str(exc))
            except Exception as exc:  # never a frozen page: show it, log the trace
                log.error("internal error in %s:\n%s", func.__name__, traceback.format_exc())
                self._error(f"internal error ({type(exc).__name__}: {exc}); see the server log.")
            finally:
                self._done()
                self._busy.release()

        return run

    @contextlib.contextmanager
    def _quietly(self) -> Iterator[None]:
        """Set controls from here without their callbacks acting on it (viser calls them)."""
        self._syncing = True
        try:
            yield
        finally:
            self._syncing = False

    def _require_session(self) -> Any:
        if self.session is None:
            raise HandlfdError("open a recording first (Recording → folder → Open).")
        return self.session

    # -- controls ---------------------------------------------------------------------------

    def _build_gui(self) -> None:
        gui = self.server.gui
        gui.configure_theme(control_width="large", dark_mode=False)
        gui.add_markdown("**handlfd** — teach the robot by showing it")
        self.bar = gui.add_progress_bar(0.0, visible=False, animated=True)
        self.progress_text = gui.add_markdown("")
        self.message = gui.add_markdown("Open a recording or a run folder.")

        with gui.add_folder("Recording"):
            self.path_text = gui.add_text("folder", "")
            self.open_button = gui.add_button("Open", icon=None)
            self.open_button.on_click(self._action(lambda _: self.open(Path(self.path_text.value))))
            self.upload = gui.add_upload_button(
                "Upload a recording (.zip)", mime_type="application/zip"
            )
            self.upload.on_upload(self._action(self._on_upload))
            self.summary = gui.add_markdown("")
            if _capture_available():
                self.record_source = gui.add_text("camera index or video file", "0")
                self.record_seconds = gui.add_number("seconds (camera)", 20.0, min=1.0, step=1.0)
                self.record_button = gui.add_button("Record")
                self.record_button.on_click(self._action(self._on_record))
                self.live_text = gui.add_markdown("")

        with gui.add_folder("Playback"):
            self.view_dropdown = gui.add_dropdown(
                "show", ("demonstration", "robot run"), initial_value="demonstration"
            )
            self.view_dropdown.on_update(lambda _: self._set_view(self.view_dropdown.value))
            self.time = gui.add_slider("time [s]", 0.0, 1.0, 0.01, 0.0)
            self.time.on_update(lambda _: self._show_time(float(self.time.value)))
            self.play = gui.add_checkbox("play", False)
            self.play.on_update(lambda _: setattr(self, "_playing", bool(self.play.value)))

        with gui.add_folder("Segments"):
            self.timeline = gui.add_html("")
            self.segment_dropdown = gui.add_dropdown("segment", ("-",))
            self.segment_dropdown.on_update(lambda _: self._on_segment_selected())
            self.skill_dropdown = gui.add_dropdown("skill", tuple(SKILL_COLORS))
            self.object_number = gui.add_number("object", 1, min=0, step=1)
            self.apply_button = gui.add_button("Apply skill and object")
            self.apply_button.on_click(self._action(self._on_apply))
            self.boundary_button = gui.add_button(
                "Move start to the time", hint="The selected segment starts at the slider's time."
            )
            self.boundary_button.on_click(self._action(self._on_move_start))
            self.split_button = gui.add_button(
                "Split at the time",
                hint="Splits the segment under the slider; the later part gets the skill above.",
            )
            self.split_button.on_click(self._action(self._on_split))
            self.merge_button = gui.add_button("Merge with next")
            self.merge_button.on_click(self._action(self._on_merge))
            self.undo_button = gui.add_button("Undo")
            self.undo_button.on_click(self._action(self._on_undo))
            self.program_text = gui.add_markdown("")

        with gui.add_folder("Objects"):
            self.object_dropdown = gui.add_dropdown("move object", ("-",))
            self.object_dropdown.on_update(lambda _: self._fill_object_fields())
            self.x_number = gui.add_number("x [m]", 0.0, step=0.005)
            self.y_number = gui.add_number("y [m]", 0.0, step=0.005)
            self.yaw_number = gui.add_number("yaw [deg]", 0.0, step=1.0)
            self.place_button = gui.add_button("Place object")
            self.place_button.on_click(self._action(self._on_place))
            self.reset_button = gui.add_button("Reset objects")
            self.reset_button.on_click(self._action(self._on_reset))
            self.objects_text = gui.add_markdown("")

        with gui.add_folder("Robot"):
            self.run_button = gui.add_button("Run", color="green")
            self.run_button.on_click(self._action(self._on_run))
            self.result_text = gui.add_markdown("Run adapts the program to where the objects are.")

        with gui.add_folder("Export"):
            for what, label in EXPORTS:
                button = gui.add_button(label)
                button.on_click(self._action(functools.partial(self._on_export, what)))

    # -- opening ----------------------------------------------------------------------------

    def open(self, path: Path) -> None:
        from handlfd.ui.session import Session

        if not str(path).strip() or str(path) == ".":
            raise HandlfdError("type the folder of a recording or of a run, then press Open.")
        self._playing = False
        self.play.value = False
        session = Session(path, resegment=self.resegment, progress=self._progress)
        self.session, self.robot = session, None
        self.path_text.value = str(path)
        s = session.summary
        ids = session.demo.object_ids
        objects = f"objects {', '.join(map(str, ids))}" if ids.size else "no objects (hand only)"
        self.summary.content = (
            f"`{session.recording_dir.resolve()}`: {s['duration_s']:.1f} s, "
            f"{s['hand']['samples']} hand samples at {s['hand']['rate_hz']:.0f} Hz, "
            f"{objects}; segments from {session.labels_source}."
        )
        self._build_scene()
        self._refresh_segments()
        self._refresh_objects()
        self.result_text.content = "Run adapts the program to where the objects are."
        self.view_dropdown.value = "demonstration"
        self._set_view("demonstration")
        self._info(f"Opened {path}.")

    def _on_upload(self, event: Any) -> None:
        upload = event.target.value
        name = Path(upload.name).stem or "upload"
        target = self.home / "uploads" / name
        n = 1
        while target.exists():
            n += 1
            target = self.home / "uploads" / f"{name}-{n}"
        try:
            with zipfile.ZipFile(io.BytesIO(upload.content)) as zf:
                for member in zf.namelist():
                    if member.startswith("/") or ".." in Path(member).parts:
                        raise HandlfdError(f"{upload.name} holds an unsafe path {member!r}.")
                zf.extractall(target)
        except zipfile.BadZipFile:
            raise HandlfdError(
                f"{upload.name} is not a zip file; zip the recording folder and upload that."
            ) from None
        found = [p.parent for p in target.rglob("hand_trajectory.csv")]
        if not found:
            shutil.rmtree(target, ignore_errors=True)
            raise HandlfdError(
                f"{upload.name} holds no recording (no hand_trajectory.csv); zip a recording "
                "folder."
            )
        self.open(found[0])

    def _on_record(self, _: Any) -> None:
        from handlfd.ui.recorder import record_into
        from handlfd.ui.timeline import timeline_html

        source = str(self.record_source.value).strip()
        n = 1
        while (self.home / "recordings" / f"rec-{n:03d}").exists():
            n += 1
        out = self.home / "recordings" / f"rec-{n:03d}"
        self._info(f"Recording into {out}; each skill shows below once it is final.")
        self.live_text.content = "**Skills while recording:** none final yet."
        self.timeline.content = timeline_html([], 0.0, 1.0)
        try:
            meta = record_into(
                source, out, float(self.record_seconds.value), self._progress, self._live_segments()
            )
        except BaseException:
            self.live_text.content = ""
            if self.session is not None:  # the segments of the recording still open
                self._refresh_segments()
            raise
        self.open(out)
        if meta.get("live_segmentation"):
            self._info(
                f"Opened {out}; the segmentation while recording stopped "
                f"({meta['live_segmentation']}): segmented now instead."
            )

    def _live_segments(self) -> Callable[[list[Any], float], None]:
        """What shows the skills while recording: a line each in the Recording panel and
        a block each on the timeline, which grows with the recording."""
        from handlfd.ui.timeline import segment_label, timeline_html

        found: list[Any] = []

        def show(segments: list[Any], now: float) -> None:
            found.extend(segments)
            lines = [segment_label(i, seg) for i, seg in enumerate(found, 1)]
            self.live_text.content = (
                f"**Skills while recording:** {len(found)} at {now:.1f} s\n\n"
                + "\n".join(f"- {line}" for line in lines)
            )
            self.timeline.content = timeline_html(found, 0.0, max(now, found[-1].end))

        return show


def _capture_available() -> bool:
    import importlib.util

    return all(importlib.util.find_spec(m) is not None for m in ("cv2", "mediapipe"))


def require_viser() -> Any:
    from handlfd.extras import require

    return require("viser", "ui", "the web application")


def serve(
    path: Path | None,
    *,
    host: str = "127.0.0.1",
    port: int = 8080,
    home: Path | None = None,
    resegment: bool = False,
    on_ready: Callable[[str], None] | None = None,
    stop: threading.Event | None = None,
) -> None:
    """Serve the application until Ctrl-C (or ``stop`` is set); open ``path`` first."""
    viser = require_viser()
    from handlfd.simulation.video import ensure_offscreen_gl

    ensure_offscreen_gl()
    home = Path(home or "handlfd-ui")
    home.mkdir(parents=True, exist_ok=True)
    if path is not None:
        from handlfd.ui.session import locate

        locate(path)  # a clear error before the server starts
    server = viser.ViserServer(host=host, port=port, label="handlfd", verbose=False)
    try:
        app = App(server, home, resegment=resegment)
        if path is not None:
            app.path_text.value = str(path)
            try:
                app.open(path)
            except HandlfdError as exc:
                app._error(str(exc))
            finally:
                app._done()
        url = f"http://{'localhost' if host in ('0.0.0.0', '127.0.0.1') else host}:{port}"
        if on_ready is not None:
            on_ready(url)
        while stop is None or not stop.is_set():
            time.sleep(0.2)
    finally:
        server.stop()
