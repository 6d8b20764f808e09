"""handlfd record --live on rendered videos: each skill is printed while the video is still
being tracked, and the segments written are the ones the online segmentation finds on
the written recording; a segmentation that fails keeps the recording."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cv2", reason="needs the capture extra (opencv-python)")
pytest.importorskip("mediapipe", reason="needs the capture extra (mediapipe)")
pytest.importorskip("imageio_ffmpeg", reason="writing the test video needs imageio-ffmpeg")

from handlfd.cli import main
from handlfd.recording import read_labels, read_recording
from tests.capture.scenes import needs_photo, table_scene

pytestmark = needs_photo

#: A segment's line: #, skill, object, start [s], end [s], score, final at [s].
ROW = re.compile(r"^\s*(\d+)\s+(\S+)\s+(\S+)\s+(-?[\d.]+)\s+(-?[\d.]+)\s+(-?[\d.]+)\s+([\d.]+)$")


@pytest.fixture(scope="module")
def recorded(pushes_video, tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    """``handlfd record --video --live`` (the real command) on the rendered video of two
    pushes (8.5 s): the recording folder, the segment lines as they were printed, whether
    the recording's files were written by the time each was, and the demonstration shown."""
    video, demo = pushes_video
    folder = tmp_path_factory.mktemp("live")
    out = folder / "rec"
    command = [sys.executable, "-m", "handlfd", "record", "--video", str(video), "--live",
               "--out", str(out)]  # fmt: skip
    rows, written_by_then = [], []
    with (
        (folder / "stderr.txt").open("w") as err,
        subprocess.Popen(command, stdout=subprocess.PIPE, stderr=err, text=True) as proc,
    ):
        assert proc.stdout is not None
        for line in proc.stdout:  # each line as it is printed
            match = ROW.match(line)
            if match:
                rows.append(match.groups())
                # The recording's files are written once the last frame is tracked.
                written_by_then.append(any(folder.glob(".rec.*/hand_trajectory.csv")))
    assert proc.returncode == 0, (folder / "stderr.txt").read_text()[-2000:]
    return out, rows, written_by_then, demo


def test_record_live_prints_each_skill_while_the_video_is_tracked(recorded, tmp_path) -> None:  # type: ignore[no-untyped-def]
    out, rows, written_by_then, demo = recorded
    assert len(rows) >= 3 and not written_by_then[0], (rows, written_by_then)
    duration = read_recording(out).duration
    assert float(rows[0][6]) < duration - 2.0  # final 2 s of recording before its end

    # What was printed is what was written, and what handlfd segment --online finds on the
    # written recording.
    live = read_labels(out / "segments.json")
    assert [r[1:5] for r in rows] == [
        (str(s.skill), str(s.object), f"{s.start:.2f}", f"{s.end:.2f}") for s in live
    ]
    assert [float(r[6]) for r in rows] == pytest.approx([s.extra["final_at"] for s in live])
    assert (
        main(["segment", str(out), "--online", "--no-chart", "--out", str(tmp_path / "s.json")])
        == 0
    )
    replayed = read_labels(tmp_path / "s.json")
    assert [(s.skill, s.object, s.start, s.end) for s in live] == [
        (s.skill, s.object, s.start, s.end) for s in replayed
    ]
    assert [s.extra["final_at"] for s in live] == [s.extra["final_at"] for s in replayed]

    # And it is the demonstration shown: the two pushes and their rises (cuts measured
    # 0.01-0.04 s from the true ones).
    truth = demo.labels
    assert [(s.skill, s.object) for s in live] == [(s.skill, s.object) for s in truth]
    cuts = np.array([s.end for s in live][:-1]) - np.array([s.end for s in truth][:-1])
    assert np.abs(cuts).max() < 0.15, cuts


def test_a_failed_live_segmentation_keeps_the_recording(tmp_path: Path, capsys) -> None:
    import imageio.v2 as imageio

    from handlfd.capture.synthetic import camera_matrix, look_at_table, render_markers, table_image
    from handlfd.geometry import invert_transform

    K, T_cam_world = camera_matrix(), invert_transform(look_at_table())
    video = tmp_path / "no_hand.mp4"  # the markers only: there is nothing to segment
    with imageio.get_writer(video, fps=10, codec="libx264", macro_block_size=1) as w:
        for i in range(15):
            poses = {m: T_cam_world @ T for m, T in table_scene(i, 15).items()}
            w.append_data(render_markers(table_image(), poses, K)[..., ::-1])
    out = tmp_path / "rec"
    assert main(["record", "--video", str(video), "--live", "--out", str(out)]) == 0
    err = " ".join(capsys.readouterr().err.split())
    assert "the segmentation while recording stopped" in err
    assert f"the recording is kept: segment it with handlfd segment {out} --online" in err
    assert read_recording(out).n_hand_samples == 15
    assert not (out / "segments.json").exists()
    assert json.loads((out / "meta.json").read_text())["frames"] == 15


def test_a_camera_s_frames_are_segmented_in_a_worker_thread_alike(recorded) -> None:  # type: ignore[no-untyped-def]
    """A camera's frames are segmented in a worker thread (they never wait for it): the
    same segments, emitted there."""
    import threading
    import time

    from handlfd import workflow
    from handlfd.capture.live import LiveSegmentation
    from handlfd.geometry import matrix_from_quat, transform_from_Rp

    out = recorded[0]
    rec = read_recording(out)
    threads, adding = [], 0.0  # the thread each batch of segments was emitted in
    live = LiveSegmentation(
        workflow.online_segmenter(),
        lambda segments, now: threads.append(threading.current_thread().name),
        threaded=True,
    )
    for i, t in enumerate(rec.hand_t):  # the frames as the tracker gave them
        seen = np.flatnonzero(np.isfinite(rec.frame_t[i]))
        poses = {
            int(m): transform_from_Rp(matrix_from_quat(rec.frame_q[i, m]), rec.frame_p[i, m])
            for m in seen
        }
        start = time.perf_counter()
        live.add(float(t), rec.keypoints[i], poses)
        adding += time.perf_counter() - start
    start = time.perf_counter()
    labels = live.finish()
    waited = time.perf_counter() - start
    # All but the rest (emitted by finish) came from the worker.
    assert live.failure is None and len(threads) >= 2, threads
    assert set(threads[:-1]) == {"handlfd-live-segmentation"}, threads
    # The frames were handed over at once, the segmenting went on after the last one.
    assert adding < 0.5 and adding < waited, (adding, waited)
    written = read_labels(out / "segments.json")
    assert [(s.skill, s.object, s.start, s.end, s.extra["final_at"]) for s in labels] == [
        (s.skill, s.object, s.start, s.end, s.extra["final_at"]) for s in written
    ]
