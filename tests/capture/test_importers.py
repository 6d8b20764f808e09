"""Importers: FPHA skeletons (real files) and Qualisys motion capture TSV with a mapping."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from handlfd.cli import main
from handlfd.errors import RecordingError
from handlfd.geometry import matrix_from_quat
from handlfd.recording import read_recording
from tests.capture.scenes import FPHA


@pytest.mark.skipif(not FPHA.is_file(), reason="needs ../shared/data (FPHA sample)")
def test_fpha_import_of_a_real_skeleton(tmp_path: Path, capsys) -> None:
    out = tmp_path / "fpha"
    assert main(["import", "fpha", str(FPHA), "--out", str(out)]) == 0
    rec = read_recording(out)
    raw = np.loadtxt(FPHA)
    assert rec.n_hand_samples == raw.shape[0]
    # Index tip (FPHA joint 11) is keypoint 8 of the recording format, in metres.
    index_tip = raw[:, 1 + 3 * 11 : 4 + 3 * 11] / 1000
    np.testing.assert_allclose(rec.keypoints[:, 8], index_tip, atol=1e-6)
    assert np.allclose(np.diff(rec.hand_t), 1 / 30, atol=1e-6)
    captured = capsys.readouterr()
    said = " ".join((captured.out + captured.err).split())
    assert "reference marker 0 is never seen" in said  # said, not hidden


# -- motion capture ---------------------------------------------------------------------------

#: Three markers on a cube's top face, 2 cm from its centre at 0, 120, 240 degrees.
TRIO = 0.02 * np.array([[np.cos(a), np.sin(a), 0.0] for a in np.radians([0, 120, 240])])
HAND = {0: "wrist", 4: "thumb_tip", 5: "index_mcp", 8: "index_tip"}

MAPPING = """
units: mm
up: -z            # the synthesizer's camera looks down at the table
reference: 0
hand:
  0: wrist
  4: thumb_tip
  5: index_mcp
  8: index_tip
objects:
  0: [ref_a, ref_b, ref_c]
  2: [c2_a, c2_b, c2_c]
  3: [c3_a, c3_b, c3_c]
  7: [c7_a, c7_b, c7_c]
"""


def _write_tsv(path: Path, syn, drop: int | None = None) -> None:  # type: ignore[no-untyped-def]
    """A Qualisys-style export (header, Frame/Time columns, mm) of a synthesized recording."""
    rec = syn.recording
    t = rec.hand_t
    names, cols = [], []
    for k, name in HAND.items():
        names.append(name)
        cols.append(rec.keypoints[:, k])
    for m, label in ((0, "ref"), (2, "c2"), (3, "c3"), (7, "c7")):
        # marker poses at the hand's times (nearest frame sample)
        idx = np.clip(np.searchsorted(rec.frame_t[:, m], t), 0, rec.frame_t.shape[0] - 1)
        p, q = rec.frame_p[idx, m], rec.frame_q[idx, m]
        R = matrix_from_quat(np.nan_to_num(q, nan=0.0) + np.where(np.isnan(q), [0, 0, 0, 1], 0))
        for j, suffix in enumerate("abc"):
            names.append(f"{label}_{suffix}")
            cols.append(p + np.einsum("nij,j->ni", R, TRIO[j]))
    data = np.stack(cols, axis=1) * 1000.0  # (n, M, 3) mm
    data = np.where(np.isfinite(data), data, 0.0)  # Qualisys writes unseen as 0
    if drop is not None:
        data[drop, 5:8] = 0.0  # the reference's markers unseen in one frame
    lines = [
        f"NO_OF_FRAMES\t{len(t)}",
        "NO_OF_CAMERAS\t8",
        f"NO_OF_MARKERS\t{len(names)}",
        "FREQUENCY\t30",
        "NO_OF_ANALOG\t0",
        "DESCRIPTION\t--",
        "TIME_STAMP\t2026-12-14, 10:00:00.000\t1000.0",
        "DATA_INCLUDED\t3D",
        "MARKER_NAMES\t" + "\t".join(names),
        "TRAJECTORY_TYPES\t" + "\t".join(["Measured"] * len(names)),
        "Frame\tTime\t" + "\t".join(f"{n} {a}" for n in names for a in "XYZ"),
    ]
    for i in range(len(t)):
        lines.append(f"{i + 1}\t{t[i]:.5f}\t" + "\t".join(f"{v:.3f}" for v in data[i].ravel()))
    path.write_text("\n".join(lines) + "\n")


def test_mocap_import_gives_the_markers_and_hand_and_processes(tmp_path: Path) -> None:
    from handlfd.synth import synthesize

    syn = synthesize("scenario1", seed=5, noise="clean", hand_rate_hz=30.0)
    tsv, mapping = tmp_path / "take.tsv", tmp_path / "mapping.yaml"
    _write_tsv(tsv, syn, drop=10)
    mapping.write_text(MAPPING)
    out = tmp_path / "rec"
    assert main(["import", "mocap", str(tsv), "--mapping", str(mapping), "--out", str(out)]) == 0
    rec = read_recording(out)
    src = syn.recording
    np.testing.assert_allclose(rec.keypoints[:, 8], src.keypoints[:, 8], atol=2e-6, equal_nan=True)
    assert np.isnan(rec.keypoints[:, 12]).all()  # not in the mapping: NaN
    # Cube 3: the centroid of its trio is the marker centre; z is the top face's normal.
    seen = np.isfinite(rec.frame_p[:, 3, 0])
    idx = np.clip(np.searchsorted(src.frame_t[:, 3], src.hand_t), 0, src.frame_t.shape[0] - 1)
    truth = src.frame_p[idx, 3]
    ok = seen & np.isfinite(truth[:, 0])
    assert ok.sum() > 100
    np.testing.assert_allclose(rec.frame_p[ok, 3], truth[ok], atol=2e-5)
    z_imported = matrix_from_quat(rec.frame_q[ok, 3])[:, :, 2]
    z_true = matrix_from_quat(src.frame_q[idx[ok], 3])[:, :, 2]
    assert np.min(np.sum(z_imported * z_true, axis=1)) > 0.9999
    assert np.isnan(rec.frame_p[10, 0]).all()  # 0 0 0 in the TSV: not seen
    # The imported recording goes through processing and segmentation.
    assert main(["process", str(out), "--out", str(tmp_path / "run")]) == 0
    assert main(["segment", str(out), "--out", str(tmp_path / "seg.json")]) == 0


def test_bad_mocap_files_get_one_clear_error(tmp_path: Path, capsys) -> None:
    from handlfd.capture import import_mocap, read_qualisys_tsv
    from handlfd.synth import synthesize

    syn = synthesize("scenario1", seed=6, noise="clean", hand_rate_hz=30.0)
    tsv, mapping = tmp_path / "take.tsv", tmp_path / "mapping.yaml"
    _write_tsv(tsv, syn)
    mapping.write_text(MAPPING.replace("c7_c", "c7_x"))
    with pytest.raises(RecordingError, match="no marker c7_x"):
        import_mocap(tsv, mapping)
    mapping.write_text(MAPPING.replace("reference: 0", "reference: 5"))
    with pytest.raises(RecordingError, match="reference object 5"):
        import_mocap(tsv, mapping)
    mapping.write_text("objects: [1, 2")
    with pytest.raises(RecordingError, match="not valid YAML"):
        import_mocap(tsv, mapping)
    text = tsv.read_text().splitlines()
    cut = tmp_path / "cut.tsv"
    cut.write_text("\n".join([*text[:40], text[40][:60]]) + "\n")  # a row cut short
    with pytest.raises(RecordingError, match=r"cut.tsv line 41 .*cut short"):
        read_qualisys_tsv(cut)
    nohead = tmp_path / "nohead.tsv"
    nohead.write_text("\n".join(text[11:]) + "\n")
    with pytest.raises(RecordingError, match="MARKER_NAMES"):
        read_qualisys_tsv(nohead)
    mapping.write_text(MAPPING)
    out = tmp_path / "never"
    assert main(["import", "mocap", str(cut), "--mapping", str(mapping), "--out", str(out)]) == 2
    assert "cut short" in capsys.readouterr().err and not out.exists()


# -- ROS bags ---------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["ros1.bag", "ros2"])
def test_a_recording_round_trips_through_a_ros_bag(tmp_path: Path, kind: str) -> None:
    pytest.importorskip("rosbags", reason="ROS bags need the capture extra (rosbags)")
    from handlfd.synth import synthesize

    syn = synthesize("scenario2", seed=8, noise="realistic", hand_rate_hz=15.0)
    syn.write(tmp_path / "rec")
    bag, back = tmp_path / kind, tmp_path / "back"
    assert main(["export", "rosbag", str(tmp_path / "rec"), "--out", str(bag)]) == 0
    assert main(["import", "rosbag", str(bag), "--out", str(back)]) == 0
    a, b = read_recording(tmp_path / "rec"), read_recording(back)
    t0 = min(a.hand_t[0], float(np.nanmin(a.frame_t)))
    np.testing.assert_allclose(b.hand_t, a.hand_t - t0, atol=2e-9)
    np.testing.assert_allclose(b.keypoints, a.keypoints, atol=1e-6, equal_nan=True)
    for m in range(8):  # every marker sample, at its own time
        seen_a = np.isfinite(a.frame_t[:, m])
        seen_b = np.isfinite(b.frame_t[:, m])
        assert seen_a.sum() == seen_b.sum()
        np.testing.assert_allclose(b.frame_t[seen_b, m], a.frame_t[seen_a, m] - t0, atol=2e-9)
        np.testing.assert_allclose(b.frame_p[seen_b, m], a.frame_p[seen_a, m], atol=1e-6)
        dots = np.abs(np.sum(b.frame_q[seen_b, m] * a.frame_q[seen_a, m], axis=1))
        assert np.all(dots > 1 - 1e-9)
    assert main(["process", str(back), "--out", str(tmp_path / "run")]) == 0


def test_ros_bag_pose_topics_and_bad_bags(tmp_path: Path, capsys) -> None:
    pytest.importorskip("rosbags", reason="ROS bags need the capture extra (rosbags)")
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    from handlfd.capture.rosbag import import_rosbag

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    Point, Quat, Pose = (T[f"geometry_msgs/msg/{n}"] for n in ("Point", "Quaternion", "Pose"))
    bag = tmp_path / "aruco"
    with Writer(bag, version=8) as w:
        hand = w.add_connection("/hand", "geometry_msgs/msg/PoseArray", typestore=store)
        cube = w.add_connection("/aruco/cube3", "geometry_msgs/msg/PoseStamped", typestore=store)
        for i in range(30):
            h = Header(stamp=Time(sec=100 + i // 10, nanosec=(i % 10) * 100_000_000), frame_id="c")
            kp = [
                Pose(
                    position=Point(x=0.01 * j, y=0.0, z=0.5 + 0.001 * i),
                    orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0),
                )
                for j in range(21)
            ]
            w.write(
                hand,
                i,
                store.serialize_cdr(
                    T["geometry_msgs/msg/PoseArray"](header=h, poses=kp),
                    "geometry_msgs/msg/PoseArray",
                ),
            )
            pose = Pose(
                position=Point(x=0.1, y=0.2, z=0.6), orientation=Quat(x=0.0, y=0.0, z=0.0, w=2.0)
            )
            w.write(
                cube,
                i,
                store.serialize_cdr(
                    T["geometry_msgs/msg/PoseStamped"](header=h, pose=pose),
                    "geometry_msgs/msg/PoseStamped",
                ),
            )
    rec = import_rosbag(bag, hand_topic="/hand", pose_topics={3: "/aruco/cube3"})
    np.testing.assert_allclose(rec.hand_t, np.arange(30) * 0.1, atol=1e-9)
    np.testing.assert_allclose(rec.frame_p[:, 3], [[0.1, 0.2, 0.6]] * 30)
    np.testing.assert_allclose(rec.frame_q[:, 3], [[0.0, 0.0, 0.0, 1.0]] * 30)  # normalised
    with pytest.raises(RecordingError, match=r"no hand topic /handlfd/hand .*--hand-topic"):
        import_rosbag(bag)
    with pytest.raises(RecordingError, match="/aruco/cube3 is geometry_msgs/msg/PoseStamped"):
        import_rosbag(bag, hand_topic="/aruco/cube3")
    with pytest.raises(RecordingError, match="no pose topic /aruco/cube9"):
        import_rosbag(bag, hand_topic="/hand", pose_topics={9: "/aruco/cube9"})
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"not a bag at all")
    assert main(["import", "rosbag", str(junk), "--out", str(tmp_path / "never")]) == 2
    assert "not a readable ROS bag" in capsys.readouterr().err
    assert not (tmp_path / "never").exists()
    args = ["import", "rosbag", str(bag), "--pose-topic", "x", "--out", str(tmp_path / "n")]
    assert main(args) == 2
