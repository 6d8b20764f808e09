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
import html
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

import numpy as np

from handlfd.errors import HandlfdError
from handlfd.processing.plots import SKILL_COLORS
from handlfd.recording.format import HAND_BONES

log = logging.getLogger("handlfd.ui")

#: Table top drawn under the scene (the simulated table): centre and size [m].
TABLE_CENTRE = (0.12, 0.0, -0.02)
TABLE_SIZE = (1.5, 1.1, 0.04)
CUBE_M = 0.06
EXPORTS = (
    ("program", "program.json"),
    ("trajectory", "joint trajectory (CSV)"),
    ("video", "video (MP4)"),
    ("report", "report (HTML)"),
)
_OTHER = "#7f7f7f"


def _rgb(hex_color: str) -> tuple[int, int, int]:
    h = hex_color.lstrip("#")
    return int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16)


def _wxyz(q_xyzw: np.ndarray) -> np.ndarray:
    return np.array([q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2]])


def _yaw_wxyz(yaw_deg: float) -> tuple[float, float, float, float]:
    h = np.radians(yaw_deg) / 2
    return float(np.cos(h)), 0.0, 0.0, float(np.sin(h))


def _yaw_of_wxyz(wxyz: Any) -> float:
    w, x, y, z = (float(v) for v in wxyz)
    return float(np.degrees(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))))


def _segment_label(n: int, seg: Any) -> str:
    obj = "" if seg.object is None else f"({seg.object})"
    return f"{n}: {seg.skill}{obj} {seg.start:.2f}-{seg.end:.2f} s"


def timeline_html(labels: Any, t0: float, t1: float, t: float | None = None) -> str:
    """The segments as one bar of coloured blocks (with the time cursor)."""
    span = max(t1 - t0, 1e-9)
    blocks = []
    for n, seg in enumerate(labels, 1):
        width = 100 * (seg.end - seg.start) / span
        color = SKILL_COLORS.get(str(seg.skill), _OTHER)
        obj = "" if seg.object is None else str(seg.object)
        title = html.escape(_segment_label(n, seg))
        blocks.append(
            f'<div class="hl-seg" data-skill="{html.escape(str(seg.skill))}" '
            f'data-object="{obj}" title="{title}" style="flex:0 0 {width:.3f}%;'
            f"background:{color};color:#fff;font-size:10px;overflow:hidden;white-space:nowrap;"
            "text-overflow:clip;padding:2px 1px;border-right:1px solid #fff;"
            'box-sizing:border-box">'
            f"{html.escape(str(seg.skill))}</div>"
        )
    cursor = ""
    if t is not None:
        x = 100 * min(max((t - t0) / span, 0.0), 1.0)
        cursor = (
            f'<div style="position:absolute;left:{x:.2f}%;top:-2px;bottom:-2px;width:2px;'
            'background:#111"></div>'
        )
    legend = " ".join(
        f'<span style="color:{c}">&#9632;</span>&nbsp;{html.escape(s)}'
        for s, c in SKILL_COLORS.items()
    )
    return (
        '<div class="hl-timeline" style="padding:4px 8px">'
        '<div style="position:relative;display:flex;height:22px;border:1px solid #999">'
        f"{''.join(blocks)}{cursor}</div>"
        f'<div style="display:flex;justify-content:space-between;font-size:10px;color:#666">'
        f"<span>{t0:.1f} s</span><span>{t1:.1f} s</span></div>"
        f'<div style="font-size:10px;line-height:1.5">{legend}</div></div>'
    )


class App:
    """The controls and the scene of one browser application (shared by all its tabs)."""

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

        source = str(self.record_source.value).strip()
        n = 1
        while (self.home / "recordings" / f"rec-{n:03d}").exists():
            n += 1
        out = self.home / "recordings" / f"rec-{n:03d}"
        record_into(source, out, float(self.record_seconds.value), self._progress)
        self.open(out)

    # -- the scene --------------------------------------------------------------------------

    def _build_scene(self) -> None:
        scene = self.server.scene
        s = self.session
        for node in self._scene_nodes.values():
            node.remove()
        self._scene_nodes.clear()
        self._clear_robot()
        nodes = self._scene_nodes
        nodes["table"] = scene.add_box(
            "/table",
            color=(214, 203, 180),
            dimensions=TABLE_SIZE,
            position=TABLE_CENTRE,
            cast_shadow=False,
        )
        nodes["reference"] = scene.add_frame(
            "/reference", axes_length=0.06, axes_radius=0.003, position=(0, 0, 0.001)
        )
        demo = s.demo
        nodes["demo"] = scene.add_frame("/demo", show_axes=False)
        for k, marker in enumerate(demo.object_ids):
            color = _rgb(list(SKILL_COLORS.values())[k % len(SKILL_COLORS)])
            nodes[f"obj{marker}"] = scene.add_frame(f"/demo/obj{marker}", show_axes=False)
            nodes[f"obj{marker}/box"] = scene.add_box(
                f"/demo/obj{marker}/box",
                color=(150, 150, 150) if k == 0 else (205, 170, 120),
                dimensions=(CUBE_M, CUBE_M, CUBE_M),
                position=(0, 0, -CUBE_M / 2),
            )
            nodes[f"obj{marker}/top"] = scene.add_box(
                f"/demo/obj{marker}/top",
                color=color,
                dimensions=(0.05, 0.05, 0.002),
                position=(0, 0, 0.0005),
            )
            nodes[f"obj{marker}/label"] = scene.add_label(
                f"/demo/obj{marker}/label", f"cube {marker}", position=(0, 0, 0.03)
            )
        nodes["hand"] = scene.add_point_cloud(
            "/demo/hand",
            np.zeros((21, 3)),
            (230, 120, 80),
            point_size=0.008,
            point_shape="circle",
        )
        nodes["bones"] = scene.add_line_segments(
            "/demo/bones", np.zeros((len(HAND_BONES), 2, 3)), (200, 90, 60), thickness=0.003
        )
        nodes["tcp"] = scene.add_frame("/demo/tcp", axes_length=0.05, axes_radius=0.003)
        self._draw_path()
        self._draw_handles()
        self.time.max = max(round(s.duration, 2), 0.01)
        self.time.min = 0.0
        self.time.value = 0.0
        self._show_time(0.0)

    def _draw_path(self) -> None:
        """The TCP path of the demonstration, coloured by the skill at each sample."""
        s = self.session
        p = s.demo.p_ref_tcp
        skills = s.labels.skill_at(s.demo.t)
        ok = np.all(np.isfinite(p), axis=1)
        pairs = np.flatnonzero(ok[:-1] & ok[1:])
        points = np.stack([p[pairs], p[pairs + 1]], axis=1)
        colors = np.array([_rgb(SKILL_COLORS.get(str(skills[i]), _OTHER)) for i in pairs])
        colors = np.repeat(colors[:, None, :], 2, axis=1).astype(np.uint8)
        if "path" in self._scene_nodes:
            self._scene_nodes["path"].remove()
        self._scene_nodes["path"] = self.server.scene.add_line_segments(
            "/demo/path", points, colors, thickness=0.004
        )

    def _draw_handles(self) -> None:
        """One drag handle per object at where the task will find it (x, y and yaw only)."""
        for h in self._handles.values():
            h.remove()
        self._handles.clear()
        s = self.session
        if s.program is None:
            return
        for marker in s.object_ids():
            x, y, yaw = s.pose(marker)
            handle = self.server.scene.add_transform_controls(
                f"/plan/obj{marker}",
                scale=0.12,
                active_axes=(True, True, False),
                disable_sliders=True,
                position=(x, y, 0.002),
                wxyz=_yaw_wxyz(yaw),
            )
            self.server.scene.add_box(
                f"/plan/obj{marker}/ghost",
                color=(60, 160, 90),
                dimensions=(CUBE_M, CUBE_M, CUBE_M),
                position=(0, 0, CUBE_M / 2 - 0.002),
                opacity=0.35,
            )
            handle.on_update(functools.partial(self._on_handle_update, marker))
            self._handles[marker] = handle

    def _show_time(self, t: float) -> None:
        if self.session is None:
            return
        if self.view == "robot run" and self.robot is not None:
            self._show_robot(t)
            return
        s = self.session
        demo = s.demo
        i = int(np.clip(np.searchsorted(demo.t - demo.t[0], t), 0, len(demo.t) - 1))
        nodes = self._scene_nodes
        with self.server.atomic():
            for k, marker in enumerate(demo.object_ids):
                p = demo.p_ref_obj[i, k]
                if np.all(np.isfinite(p)):
                    nodes[f"obj{marker}"].position = p
                    nodes[f"obj{marker}"].wxyz = _wxyz(demo.q_ref_obj[i, k])
                    nodes[f"obj{marker}"].visible = True
                else:
                    nodes[f"obj{marker}"].visible = False
            kp = demo.keypoints_ref[i]
            if np.all(np.isfinite(kp)):
                nodes["hand"].points = kp.astype(np.float32)
                nodes["bones"].points = np.stack(
                    [kp[[a for a, _ in HAND_BONES]], kp[[b for _, b in HAND_BONES]]], axis=1
                ).astype(np.float32)
            if np.all(np.isfinite(demo.p_ref_tcp[i])):
                nodes["tcp"].position = demo.p_ref_tcp[i]
                nodes["tcp"].wxyz = _wxyz(demo.q_ref_tcp[i])
        self.timeline.content = timeline_html(s.labels, 0.0, s.duration, t)

    # -- the robot --------------------------------------------------------------------------

    def _clear_robot(self) -> None:
        for node in self._robot_nodes.values():
            node.remove()
        self._robot_nodes.clear()

    def _build_robot(self, robot: Any) -> None:
        import trimesh

        self._clear_robot()
        scene = self.server.scene
        bodies = sorted({g.body for g in robot.geoms if g.body != 0})
        for b in bodies:
            self._robot_nodes[b] = scene.add_frame(f"/robot/b{b}", show_axes=False)
        for n, g in enumerate(robot.geoms):
            if g.body == 0:
                continue
            if g.kind == "mesh":
                vertices, faces = g.vertices, g.faces
            elif g.kind == "box":
                mesh = trimesh.creation.box(extents=2 * g.size[:3])
                vertices, faces = mesh.vertices, mesh.faces
            elif g.kind == "cylinder":
                mesh = trimesh.creation.cylinder(radius=g.size[0], height=2 * g.size[1])
                vertices, faces = mesh.vertices, mesh.faces
            elif g.kind == "capsule":
                mesh = trimesh.creation.capsule(radius=g.size[0], height=2 * g.size[1])
                vertices, faces = mesh.vertices, mesh.faces
            else:
                mesh = trimesh.creation.icosphere(radius=g.size[0], subdivisions=2)
                vertices, faces = mesh.vertices, mesh.faces
            color = tuple(int(255 * c) for c in g.rgba[:3])
            scene.add_mesh_simple(
                f"/robot/b{g.body}/g{n}",
                np.asarray(vertices, dtype=np.float32),
                np.asarray(faces, dtype=np.uint32),
                color=color,
                position=g.pos,
                wxyz=g.wxyz,
            )

    def _show_robot(self, t: float) -> None:
        robot = self.robot
        f = robot.frame_at(t)
        with self.server.atomic():
            for b, node in self._robot_nodes.items():
                node.position = robot.xpos[f, b]
                node.wxyz = robot.xquat[f, b]

    def _set_view(self, view: str) -> None:
        if view == "robot run" and self.robot is None:
            self._error("there is no robot run yet; press Run first.")
            self.view_dropdown.value = "demonstration"
            return
        self.view = view
        robot = view == "robot run"
        if "demo" in self._scene_nodes:
            self._scene_nodes["demo"].visible = not robot
        for handle in self._handles.values():
            handle.visible = not robot
        for node in self._robot_nodes.values():
            node.visible = robot
        duration = self.robot.duration if robot else (self.session.duration if self.session else 1)
        self.time.max = max(round(duration, 2), 0.01)
        self.time.value = min(float(self.time.value), self.time.max)
        self._show_time(float(self.time.value))

    def _play_loop(self) -> None:
        last = time.monotonic()
        while True:
            time.sleep(1 / 30)
            now = time.monotonic()
            dt, last = now - last, now
            if not self._playing or self.session is None:
                continue
            t = float(self.time.value) + dt
            if t > self.time.max:
                t = 0.0
            try:
                self.time.value = round(t, 2)
            except Exception:  # the server is shutting down
                return

    # -- segments ---------------------------------------------------------------------------

    def _refresh_segments(self) -> None:
        s = self.session
        options = tuple(_segment_label(n, seg) for n, seg in enumerate(s.labels, 1))
        with self._quietly():
            keep = self._selected_segment()
            self.segment_dropdown.options = options
            self.segment_dropdown.value = options[min(keep, len(options) - 1)]
        self._on_segment_selected()
        self.timeline.content = timeline_html(s.labels, 0.0, s.duration, float(self.time.value))
        if s.program is None:
            self.program_text.content = f"**No task program:** {s.program_problem}"
        else:
            steps = " → ".join(
                f"{st.skill}({st.object})" if st.object is not None else st.skill
                for st in s.program.steps
            )
            self.program_text.content = f"Program ({len(s.program.steps)} steps): {steps}"
        self._draw_path()

    def _selected_segment(self) -> int:
        value = str(self.segment_dropdown.value)
        head = value.split(":", 1)[0]
        return int(head) - 1 if head.isdigit() else 0

    def _on_segment_selected(self) -> None:
        if self._syncing or self.session is None:
            return
        i = self._selected_segment()
        if i >= len(self.session.labels):
            return
        seg = self.session.labels.segments[i]
        self.skill_dropdown.value = str(seg.skill)
        self.object_number.value = 0 if seg.object is None else int(seg.object)

    def _object_value(self) -> int | None:
        value = int(self.object_number.value)
        return None if value == 0 else value

    def _edited(self, what: str) -> None:
        self._refresh_segments()
        self._refresh_objects()
        self._info(f"{what}; saved to {self.session.recording_dir / 'labels.json'}.")

    def _require_session(self) -> Any:
        if self.session is None:
            raise HandlfdError("open a recording first (Recording → folder → Open).")
        return self.session

    def _on_apply(self, _: Any) -> None:
        s = self._require_session()
        i = self._selected_segment()
        s.change(i, str(self.skill_dropdown.value), self._object_value())
        self._edited(f"segment {i + 1} is now {self.skill_dropdown.value}")

    def _on_move_start(self, _: Any) -> None:
        s = self._require_session()
        i = self._selected_segment()
        t = float(self.time.value)
        s.move_start(i, t)
        self._edited(f"segment {i + 1} now starts at {t:.2f} s")

    def _on_split(self, _: Any) -> None:
        s = self._require_session()
        t = float(self.time.value)
        i = s.segment_index_at(t)
        s.split(i, t, str(self.skill_dropdown.value), self._object_value())
        with self._quietly():
            self.segment_dropdown.value = self.segment_dropdown.options[0]
        self._edited(f"segment {i + 1} split at {t:.2f} s")

    def _on_merge(self, _: Any) -> None:
        s = self._require_session()
        i = self._selected_segment()
        s.merge(i)
        self._edited(f"segments {i + 1} and {i + 2} merged")

    def _on_undo(self, _: Any) -> None:
        self._require_session().undo()
        self._edited("undone")

    # -- objects ----------------------------------------------------------------------------

    def _refresh_objects(self) -> None:
        s = self.session
        if s.program is None:
            self.object_dropdown.options = ("-",)
            self.objects_text.content = ""
            self._draw_handles()
            return
        options = tuple(f"cube {m}" for m in s.object_ids())
        with self._quietly():
            current = str(self.object_dropdown.value)
            self.object_dropdown.options = options
            self.object_dropdown.value = current if current in options else options[0]
        self._fill_object_fields()
        self._draw_handles()
        self._describe_objects()

    def _describe_objects(self) -> None:
        s = self.session
        rows = ["| cube | x [m] | y [m] | yaw [°] | moved |", "|---|---|---|---|---|"]
        for m in s.object_ids():
            x, y, yaw = s.pose(m)
            moved = "yes" if m in s.moves else ""
            rows.append(f"| {m} | {x:.3f} | {y:.3f} | {yaw:.1f} | {moved} |")
        self.objects_text.content = "\n".join(rows)

    def _selected_object(self) -> int:
        value = str(self.object_dropdown.value)
        if not value.startswith("cube "):
            raise HandlfdError("there are no objects to move (the task program is missing).")
        return int(value[5:])

    def _fill_object_fields(self) -> None:
        if self._syncing or self.session is None or self.session.program is None:
            return
        x, y, yaw = self.session.pose(self._selected_object())
        self.x_number.value = round(x, 4)
        self.y_number.value = round(y, 4)
        self.yaw_number.value = round(yaw, 1)

    def _on_place(self, _: Any) -> None:
        s = self._require_session()
        m = self._selected_object()
        s.place_object(
            m, float(self.x_number.value), float(self.y_number.value), float(self.yaw_number.value)
        )
        self._moved(m)

    def _moved(self, m: int) -> None:
        s = self.session
        x, y, yaw = s.pose(m)
        handle = self._handles.get(m)
        if handle is not None:
            handle.position = (x, y, 0.002)
            handle.wxyz = _yaw_wxyz(yaw)
        self._describe_objects()
        self._fill_object_fields()
        self._info(f"cube {m} will start at ({x:.3f}, {y:.3f}) m, {yaw:.1f}°; press Run.")

    def _on_handle_update(self, marker: int, event: Any) -> None:
        if getattr(event, "phase", "end") == "end":  # checked once, when the handle is let go
            self._on_drag_end(marker, event)

    def _on_drag_end(self, marker: int, event: Any) -> None:
        s = self.session
        handle = self._handles[marker]
        x, y = float(handle.position[0]), float(handle.position[1])
        yaw = _yaw_of_wxyz(handle.wxyz)
        try:
            s.place_object(marker, x, y, yaw)
        except HandlfdError as exc:
            self._error(str(exc))
            x, y, yaw = s.pose(marker)
            handle.position = (x, y, 0.002)
            handle.wxyz = _yaw_wxyz(yaw)
            return
        with self._quietly():
            self.object_dropdown.value = f"cube {marker}"
        self._moved(marker)

    def _on_reset(self, _: Any) -> None:
        s = self._require_session()
        s.reset_objects()
        for m in s.object_ids():
            self._moved(m)
        self._info("objects back where the demonstration had them.")

    # -- run and export ---------------------------------------------------------------------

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


def _run_notes(events: list[dict[str, Any]], steps: list[dict[str, Any]]) -> list[str]:
    """What the robot did differently from the plan: corrections, poses out of reach,
    generated motions bent or replaced, steps not reached."""
    notes = []
    for st in steps:
        if (st["motion"] or "").endswith("(corrected)"):
            notes.append(
                f"step {st['step']} ({st['what']}): generated motion bent onto its goal "
                f"({1000 * st['generated_end_error_m']:.0f} mm off)"
            )
        elif st["motion_note"]:
            notes.append(f"step {st['step']} ({st['what']}): planner instead ({st['motion_note']})")
        if not st["reached"]:
            notes.append(
                f"step {st['step']} ({st['what']}) **did not reach its goal** "
                f"({1000 * st['end_error_m']:.0f} mm off)"
            )
    for e in events:
        if e["event"] == "clamped to reach":
            how = f"pulled into reach by up to {1000 * e['moved_m']:.0f} mm" if e["poses"] else ""
            if e["shortened_m"]:
                how = f"glide shortened by {1000 * e['shortened_m']:.0f} mm" + (
                    f", {how}" if how else ""
                )
            notes.append(f"step {e['step']} ({e['phase']}) out of the arm's reach: {how}")
        elif e["event"] == "corrective push":
            notes.append(f"cube {e['object']} pushed again ({1000 * e['error_m']:.0f} mm off)")
        elif e["event"] == "correction out of reach":
            notes.append(f"cube {e['object']}: no {e['correction']} (out of the arm's reach)")
        elif e["event"] == "correction blocked":
            notes.append(f"cube {e['object']}: no {e['correction']} ({e['reason']})")
        elif e["event"] == "grasp retry":
            notes.append(f"grasp of cube {e['object']} made again ({e['reason']})")
    return notes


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
