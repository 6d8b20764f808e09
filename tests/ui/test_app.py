"""The application's controller on a real viser server, without a browser: the parts a
headless browser cannot work well (dragging in the 3D canvas, uploads, bad folders)."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tests.capture.scenes import FPHA
from tests.conftest import free_port

pytest.importorskip("viser", reason="the ui extra (viser) is not installed")


@pytest.fixture()
def app(tmp_path: Path):
    import viser

    from handlfd.ui.app import App

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        yield App(server, tmp_path / "home")
    finally:
        server.stop()


def _click(app, handler) -> None:  # type: ignore[no-untyped-def]
    """Call a GUI callback the way a button does (errors become messages)."""
    app._action(handler)(SimpleNamespace(client=None, target=None))


def test_bad_folders_and_uploads_become_messages(app, tmp_path: Path, written_recording) -> None:  # type: ignore[no-untyped-def]
    _click(app, lambda _: app.open(tmp_path / "missing"))
    assert "is not a folder" in app.message.content and app.session is None
    assert not app.bar.visible  # the progress bar is cleared after a failure too

    bad = SimpleNamespace(
        target=SimpleNamespace(value=SimpleNamespace(name="x.zip", content=b"no"))
    )
    _click(app, lambda _: app._on_upload(bad))
    assert "is not a zip file" in app.message.content

    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as zf:
        for f in written_recording.iterdir():
            zf.write(f, f"take/{f.name}")
    upload = SimpleNamespace(
        target=SimpleNamespace(value=SimpleNamespace(name="take.zip", content=buffer.getvalue()))
    )
    _click(app, lambda _: app._on_upload(upload))
    assert app.session is not None, app.message.content
    assert app.session.recording_dir == app.home / "uploads" / "take" / "take"
    assert 'data-skill="pick_up"' in app.timeline.content


def test_dragging_an_object_moves_it_or_snaps_back(app, written_recording: Path) -> None:  # type: ignore[no-untyped-def]
    _click(app, lambda _: app.open(written_recording))
    s = app.session
    assert sorted(app._handles) == s.object_ids()
    a, b = s.object_ids()[:2]
    xa, ya, yawa = s.pose(a)
    xb, yb, _ = s.pose(b)

    # Dropped onto another cube: refused, the handle goes back.
    app._handles[a].position = (xb + 0.01, yb, 0.002)
    app._on_drag_end(a, None)
    assert f"would overlap object {b}" in app.message.content
    assert np.allclose(app._handles[a].position[:2], (xa, ya), atol=1e-6)
    assert s.moves == {}

    # Dragged 4 cm and turned 30 degrees: the move, the fields and the table follow.
    h = np.radians(yawa + 30) / 2
    app._handles[a].position = (xa + 0.04, ya, 0.002)
    app._handles[a].wxyz = (np.cos(h), 0.0, 0.0, np.sin(h))
    app._on_drag_end(a, None)
    assert s.moves[a] == pytest.approx((0.04, 0.0, 30.0), abs=1e-4)
    assert app.object_dropdown.value == f"cube {a}"
    assert float(app.x_number.value) == pytest.approx(xa + 0.04, abs=1e-3)
    assert float(app.yaw_number.value) == pytest.approx(yawa + 30, abs=0.1)
    assert "| yes |" in app.objects_text.content

    # The time slider moves the hand and the objects through the demonstration.
    demo = s.demo
    i = len(demo.t) // 2
    app.time.value = round(float(demo.t[i] - demo.t[0]), 2)
    assert np.allclose(app._scene_nodes["tcp"].position, demo.p_ref_tcp[i], atol=0.02)


@pytest.mark.skipif(not FPHA.is_file(), reason="needs ../shared/data (FPHA sample)")
def test_a_hand_only_recording_opens_and_its_segments_can_be_corrected(  # type: ignore[no-untyped-def]
    app, tmp_path: Path
) -> None:
    from handlfd.cli import main

    folder = tmp_path / "fpha"
    assert main(["import", "fpha", str(FPHA), "--out", str(folder)]) == 0
    _click(app, lambda _: app.open(folder))
    s = app.session
    assert s is not None, app.message.content
    assert s.program is None and "hand-only" in (s.program_problem or "")
    assert "no objects" in app.summary.content and "hand-only" in app.program_text.content
    assert "data-skill=" in app.timeline.content and not app._handles
    # A correction that keeps the grammar is saved even though no program follows.
    before = s.labels.segments[1].start
    s.move_start(1, before + 0.1 * (s.labels.segments[1].end - before))
    assert s.labels.segments[1].start > before
    assert (folder / "labels.json").is_file()
    # Run says why it cannot, in the robot panel too.
    _click(app, app._on_run)
    assert "no task program" in app.message.content
    assert "no task program" in app.result_text.content
