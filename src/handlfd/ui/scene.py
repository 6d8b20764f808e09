"""The 3D scene of the web application: the table, the demonstration played back (hand,
TCP path coloured by skill, objects), the drag handles of where the task will find the
objects, and the simulated robot's run.

:class:`SceneView` is a part of :class:`handlfd.ui.app.App` (which builds the controls
and sets the attributes listed on the class); it holds the scene's nodes.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from handlfd.processing.plots import SKILL_COLORS
from handlfd.recording.format import HAND_BONES
from handlfd.ui.timeline import OTHER_COLOR, timeline_html

#: Table top drawn under the scene (the simulated table): centre and size [m].
TABLE_CENTRE = (0.12, 0.0, -0.02)
TABLE_SIZE = (1.5, 1.1, 0.04)
CUBE_M = 0.06


def _rgb(hex_color: str) -> tuple[int, int, int]:
    """``"#rrggbb"`` as 0-255 integers."""
    h = hex_color.lstrip("#")
    return int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16)


def _wxyz(q_xyzw: np.ndarray) -> np.ndarray:
    """A quaternion (x, y, z, w), handlfd's order, in viser's (w, x, y, z)."""
    return np.array([q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2]])


def yaw_wxyz(yaw_deg: float) -> tuple[float, float, float, float]:
    """The rotation about +z by ``yaw_deg`` as a (w, x, y, z) quaternion."""
    h = np.radians(yaw_deg) / 2
    return float(np.cos(h)), 0.0, 0.0, float(np.sin(h))


def yaw_of_wxyz(wxyz: Any) -> float:
    """The yaw [deg] about +z of a (w, x, y, z) quaternion."""
    w, x, y, z = (float(v) for v in wxyz)
    return float(np.degrees(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))))


class SceneView:
    """The demonstration or the robot's run in the 3D view, at the slider's time."""

    # Set by App: the server, the session, the robot's run and the playback controls.
    server: Any
    session: Any
    robot: Any
    view: str
    time: Any
    timeline: Any
    view_dropdown: Any
    _playing: bool
    _robot_nodes: dict[int, Any]
    _scene_nodes: dict[str, Any]
    _handles: dict[int, Any]
    # Of App and ProgramEditor.
    _error: Callable[[str], None]
    _on_handle_update: Callable[[int, Any], None]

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
        colors = np.array([_rgb(SKILL_COLORS.get(str(skills[i]), OTHER_COLOR)) for i in pairs])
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
                wxyz=yaw_wxyz(yaw),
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
