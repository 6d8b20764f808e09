"""The program editor of the web application: correct the segments (skill, object,
boundaries, split, merge, undo) and move the objects where the task will find them
(by the fields or by dragging their handles in the 3D view).

:class:`ProgramEditor` is a part of :class:`handlfd.ui.app.App`: its controls are built
there, the edits themselves are :class:`handlfd.ui.session.Session`'s.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import Any

from handlfd.errors import HandlfdError
from handlfd.ui.scene import yaw_of_wxyz, yaw_wxyz
from handlfd.ui.timeline import segment_label, timeline_html


class ProgramEditor:
    """The Segments and Objects panels."""

    # Set by App: the session, the controls of the two panels and of the time slider.
    session: Any
    time: Any
    timeline: Any
    segment_dropdown: Any
    skill_dropdown: Any
    object_number: Any
    program_text: Any
    object_dropdown: Any
    x_number: Any
    y_number: Any
    yaw_number: Any
    objects_text: Any
    _syncing: bool
    _handles: dict[int, Any]
    # Of App and SceneView.
    _quietly: Callable[[], AbstractContextManager[None]]
    _info: Callable[[str], None]
    _error: Callable[[str], None]
    _require_session: Callable[[], Any]
    _draw_path: Callable[[], None]
    _draw_handles: Callable[[], None]

    def _refresh_segments(self) -> None:
        s = self.session
        options = tuple(segment_label(n, seg) for n, seg in enumerate(s.labels, 1))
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
            handle.wxyz = yaw_wxyz(yaw)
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
        yaw = yaw_of_wxyz(handle.wxyz)
        try:
            s.place_object(marker, x, y, yaw)
        except HandlfdError as exc:
            self._error(str(exc))
            x, y, yaw = s.pose(marker)
            handle.position = (x, y, 0.002)
            handle.wxyz = yaw_wxyz(yaw)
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
