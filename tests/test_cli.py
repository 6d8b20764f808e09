"""The ``handlfd`` command end to end: synth -> inspect, demo, errors, output folders."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from handlfd.cli import main
from handlfd.recording import read_recording


def test_synth_then_inspect_json(tmp_path: Path, capsys) -> None:
    out = tmp_path / "rec"
    assert (
        main(
            [
                "synth",
                "scenario2",
                "--out",
                str(out),
                "--seed",
                "4",
                "--hand-rate",
                "6",
                "--noise",
                "harsh",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["inspect", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["hand"]["rate_hz"] == pytest.approx(6, rel=0.1)
    assert summary["labels"]["sequence"][0] == "locate"
    assert summary["markers"]["per_marker"]["0"]["role"] == "reference"
    assert set(summary["markers"]["per_marker"]) == {"0", *map(str, read_recording(out).object_ids)}
    assert summary["problems"] == []
    assert 10 < summary["duration_s"] < 60


def test_inspect_table(tmp_path: Path, capsys) -> None:
    out = tmp_path / "rec"
    assert main(["synth", "push@2,locate@3", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["inspect", str(out)]) == 0
    text = capsys.readouterr().out
    for fragment in ("duration", "hand samples", "longest gap", "reference", "push -> move_to"):
        assert fragment in text


def test_inspect_reports_problems_with_status_2(tmp_path: Path, capsys) -> None:
    out = tmp_path / "rec"
    assert main(["synth", "push@2", "--out", str(out), "--hand-rate", "15"]) == 0
    hand = out / "hand_trajectory.csv"
    hand.write_text("\n".join(hand.read_text().splitlines()[:20]) + "\n")
    (out / "labels.json").unlink()
    capsys.readouterr()
    assert main(["inspect", str(out)]) == 2
    assert "has 20 hand samples" in capsys.readouterr().err


def test_output_folder_is_not_mixed_or_lost(tmp_path: Path, capsys) -> None:
    out = tmp_path / "rec"
    assert main(["synth", "scenario3", "--out", str(out), "--seed", "1"]) == 0
    first = (out / "hand_trajectory.csv").read_bytes()
    assert main(["synth", "scenario3", "--out", str(out), "--seed", "2"]) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "hand_trajectory.csv").read_bytes() == first
    assert main(["synth", "scenario3", "--out", str(out), "--seed", "2", "--force"]) == 0
    assert (out / "hand_trajectory.csv").read_bytes() != first
    # A folder that handlfd did not write is never replaced.
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious")
    assert main(["synth", "scenario3", "--out", str(mine), "--force"]) == 2
    assert (mine / "thesis.tex").read_text() == "precious"
    # A failing command leaves nothing behind.
    bad = tmp_path / "bad"
    assert main(["synth", "pick_up,move_to", "--out", str(bad)]) == 2
    assert not bad.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_synth_templates(tmp_path: Path, capsys) -> None:
    out = tmp_path / "templates"
    assert main(["synth", "templates", "--out", str(out), "--per-skill", "2", "--seed", "3"]) == 0
    index = json.loads((out / "index.json").read_text())
    assert len(index["recordings"]) == 14
    for skill in ("pick_up", "move_with", "place", "stack", "move_to", "push", "locate"):
        folders = sorted((out / skill).iterdir())
        assert len(folders) == 2
        for folder in folders:
            rec = read_recording(folder)
            assert skill in rec.labels.skills
            assert 4 <= rec.meta["hand_rate_hz"] <= 30


def test_without_option_and_bad_values(tmp_path: Path, capsys) -> None:
    out = tmp_path / "rec"
    assert (
        main(
            [
                "synth",
                "scenario1",
                "--out",
                str(out),
                "--without",
                "marker_dropouts",
                "--without",
                "reference_dropouts",
            ]
        )
        == 0
    )
    rec = read_recording(out)
    assert rec.frame_seen[:, [0, *rec.object_ids]].all()
    assert main(["synth", "scenario1", "--out", str(tmp_path / "x"), "--without", "rain"]) == 2
    assert "unknown noise component" in capsys.readouterr().err
    assert main(["synth", "scenario1", "--out", str(tmp_path / "y"), "--hand-rate", "0"]) == 2
    assert main(["synth", "scenario1", "--out", str(tmp_path / "z"), "--noise", "loud"]) == 2


def test_demo_runs_on_the_bundled_recording(tmp_path: Path, capsys) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "pick_up -> move_with -> place" in captured.out
    run = json.loads((out / "run.json").read_text())
    assert run["summary"]["problems"] == []
    assert run["segmentation"]["edit"] > 80
    for name in run["outputs"]:
        assert (out / name).is_file(), name
    assert read_recording(out / "recording").labels is not None
    # The relocated run: the moved cube is picked where it now stands and still placed.
    relocated = run["relocation"]["execution"]
    assert relocated["success"]
    assert "adapted/video.mp4" in run["outputs"]
    assert "relocated: cube 3" in captured.out
    from handlfd.skills.program import Program

    before, after = Program.load(out / "program.json"), Program.load(out / "adapted/program.json")
    moved = after.objects[3][:2, 3] - before.objects[3][:2, 3]
    np.testing.assert_allclose(moved, [0.08, -0.05], atol=1e-6)
    _check_report(out / "report.html")
    assert run["summary"]["source"] == "recording"  # not the staging folder
    text = (out / "report.html").read_text()
    assert "<h1>handlfd report: demo</h1>" in text and ".partial" not in text
    assert "processing settings" in text and "{&quot;" not in text  # readable, not raw JSON


def _check_report(path: Path) -> None:
    """A self-contained report: sections, embedded PNGs and MP4s that decode, nothing fetched."""
    import base64
    import re

    text = path.read_text(encoding="utf-8")
    for title in ("Recording", "Processing", "Skills", "Task program", "The robot&#x27;s run"):
        assert f"<h2>{title}</h2>" in text, title
    assert "The adapted run" in text and "Objects moved before the run: cube 3" in text
    assert "<script" not in text and not re.search(r'(src|href)="(https?:|//|file:)', text)
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', text)
    videos = re.findall(r'src="data:video/mp4;base64,([^"]+)"', text)
    assert len(images) >= 5 and len(videos) == 2
    assert all(base64.b64decode(b)[:8] == b"\x89PNG\r\n\x1a\n" for b in images)
    assert all(base64.b64decode(v[:64])[4:8] == b"ftyp" for v in videos)
    # The success table and the path lengths of the robot against the hand.
    assert "within 2 cm" in text and "demonstrated hand (TCP)" in text
    # Each step's motion and how near the robot came to its end.
    assert "TCP off end [mm]" in text and "pick up cube 3" in text


def test_report_of_a_run_folder_and_bad_folders(tmp_path: Path, capsys) -> None:
    rec = tmp_path / "rec"
    assert main(["synth", "scenario3", "--out", str(rec), "--seed", "42"]) == 0
    run = tmp_path / "run"
    assert main(["process", str(rec), "--out", str(run)]) == 0
    assert main(["report", str(run)]) == 0
    text = (run / "report.html").read_text()
    assert "<h2>Processing</h2>" in text and "The robot" not in text  # only what the run has
    other = tmp_path / "r.html"
    assert main(["report", str(run), "--out", str(other)]) == 0 and other.is_file()
    capsys.readouterr()
    assert main(["report", str(run), "--out", str(other)]) == 2  # exists: --force
    assert "--force" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["report", str(empty)]) == 2
    assert "nothing to report" in capsys.readouterr().err and not (empty / "report.html").exists()
    assert main(["report", str(tmp_path / "missing")]) == 2


def test_process_writes_demonstration_report_and_plots(tmp_path: Path, capsys) -> None:
    rec = tmp_path / "rec"
    assert main(["synth", "scenario4", "--out", str(rec), "--seed", "8", "--hand-rate", "8"]) == 0
    run = tmp_path / "run"
    assert main(["process", str(rec), "--out", str(run)]) == 0
    from handlfd.processing import Demonstration

    demo = Demonstration.load(run / "demonstration.npz")
    assert demo.rate_hz == pytest.approx(30.0)
    report = json.loads((run / "processing.json").read_text())
    assert report["config"]["tcp_cutoff_hz"] == 1.7
    assert set(report["objects"]) == {str(i) for i in demo.object_ids}
    for png in ("trajectories_3d.png", "euler_angles.png", "tcp_kinematics.png", "features.png"):
        assert (run / png).stat().st_size > 10_000, png
    # Too short a recording: one sentence, status 2, nothing written.
    short = tmp_path / "short"
    assert main(["synth", "push@2", "--out", str(short), "--hand-rate", "4", "--speed", "1.5"]) == 0
    (short / "labels.json").unlink()
    capsys.readouterr()
    assert main(["process", str(short), "--out", str(tmp_path / "run2")]) == 2
    assert "processing needs at least 30" in capsys.readouterr().err
    assert not (tmp_path / "run2").exists()


@pytest.mark.parametrize(
    "verb",
    [
        "synth",
        "inspect",
        "demo",
        "process",
        "segment",
        "evaluate",
        "report",
        "adapt",
        "simulate",
        "ui",
    ],
)
def test_help_explains_every_option(verb, capsys) -> None:
    assert main([verb, "--help"]) == 0
    text = capsys.readouterr().out
    assert "Usage" in text
    if verb == "synth":
        for option in ("--out", "--seed", "--noise", "--hand-rate", "[Hz]", "--without", "--force"):
            assert option in text


def test_console_script_exit_codes(tmp_path: Path) -> None:
    exe = Path(sys.executable).with_name("handlfd")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "handlfd"]
    ok = subprocess.run([*cmd, "--help"], capture_output=True, text=True)
    assert ok.returncode == 0 and "synth" in ok.stdout
    bad = subprocess.run(
        [*cmd, "inspect", str(tmp_path / "missing")], capture_output=True, text=True
    )
    assert bad.returncode == 2
    assert "does not exist" in bad.stderr
    assert bad.stderr.count("\n") <= 3


def test_segment_evaluate_and_templates_train(tmp_path: Path, capsys) -> None:
    rec = tmp_path / "rec"
    assert (
        main(["synth", "scenario3", "--out", str(rec), "--seed", "4242", "--hand-rate", "15"]) == 0
    )
    seg = tmp_path / "segments.json"
    assert main(["segment", str(rec), "--out", str(seg)]) == 0
    data = json.loads(seg.read_text())
    assert data["schema"] == "handlfd.segments/1"
    assert all("score" in s for s in data["segments"])
    assert seg.with_suffix(".png").stat().st_size > 10_000
    assert main(["segment", str(rec), "--out", str(seg)]) == 2  # exists: refused
    capsys.readouterr()
    assert (
        main(["evaluate", "--truth", str(rec / "labels.json"), "--pred", str(seg), "--json"]) == 0
    )
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["frame_accuracy"] > 0.85
    fingers = tmp_path / "finger.json"
    assert main(["segment", str(rec), "--out", str(fingers), "--method", "finger"]) == 0
    assert json.loads(fingers.read_text())["segments"][0]["skill"] is None
    # Training from labelled recordings writes readable JSON templates.
    train = tmp_path / "train"
    assert main(["synth", "templates", "--out", str(train), "--per-skill", "2", "--seed", "5"]) == 0
    assert main(["templates", "train", str(train), "--out", str(tmp_path / "tpl")]) == 0
    tpl = tmp_path / "tpl" / "templates.json"
    trained = json.loads(tpl.read_text())
    assert trained["schema"] == "handlfd.templates/2"
    # Training calibrates when a segment is no skill on what it makes of these recordings.
    assert set(trained["unknown"]["turning_above"]) <= set(trained["skills"])
    assert trained["unknown"]["calibrated_on_segments"] > 14
    seg2 = tmp_path / "seg2.json"
    assert (
        main(
            ["segment", str(rec), "--out", str(seg2), "--templates", str(tpl), "--search", "greedy"]
        )
        == 0
    )
    assert (
        main(
            [
                "segment",
                str(rec),
                "--out",
                str(tmp_path / "x.json"),
                "--templates",
                str(tmp_path / "nothing.json"),
            ]
        )
        == 2
    )


def test_simulate_writes_execution_trajectory_and_video(tmp_path: Path, capsys) -> None:
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    pytest.importorskip("mujoco", reason="needs the sim extra")
    rec = tmp_path / "rec"
    assert (
        main(["synth", "pick_up@3,place", "--out", str(rec), "--seed", "31", "--objects", "3,5"])
        == 0
    )
    run = tmp_path / "run"
    status = main(["simulate", str(rec), "--out", str(run), "--video"])
    execution = json.loads((run / "execution.json").read_text())
    assert status == (0 if execution["success"] else 3)
    assert {
        "mode",
        "success",
        "objects",
        "path_length_m",
        "sim_time_s",
        "wall_time_s",
        "events",
    } <= set(execution)
    assert set(execution["objects"]["3"]) == {"final_position", "expected_position", "error_m"}
    header = (run / "joint_trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t_s" and len(header) == 9
    assert (run / "video.mp4").stat().st_size > 20_000
    assert (run / "segments.json").is_file()
    assert main(["simulate", str(rec), "--out", str(tmp_path / "far"), "--base", "2,2"]) == 2
    assert "out of the arm's reach" in capsys.readouterr().err


def test_program_simulate_program_and_adapt(tmp_path: Path, capsys) -> None:
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    pytest.importorskip("mujoco", reason="needs the sim extra")
    rec = tmp_path / "rec"
    assert main(["synth", "scenario3", "--out", str(rec), "--seed", "41", "--noise", "clean"]) == 0
    prog = tmp_path / "program.json"
    assert (
        main(["program", str(rec), "--out", str(prog), "--segments", str(rec / "labels.json")]) == 0
    )
    data = json.loads(prog.read_text())
    assert data["schema"] == "handlfd.program/1"
    assert [s["skill"] for s in data["steps"]][:3] == ["pick_up", "move_with", "stack"]
    run = tmp_path / "run"
    assert main(["simulate", str(prog), "--out", str(run)]) == 0
    assert json.loads((run / "execution.json").read_text())["success"]
    moved = tmp_path / "moved"
    obj = data["steps"][0]["object"]
    assert main(["adapt", str(prog), "--move", f"{obj}=0.04,-0.03,20", "--out", str(moved)]) == 0
    adapted = json.loads((moved / "program.json").read_text())
    assert not (moved / "dmp.png").exists()  # a program has no demonstrated motion to learn
    assert adapted["objects"][str(obj)]["position"][0] == pytest.approx(
        data["objects"][str(obj)]["position"][0] + 0.04, abs=1e-6
    )
    execution = json.loads((moved / "execution.json").read_text())
    assert execution["success"]
    # The adapted task ran the learned DMPs (the program keeps them), clear of other cubes.
    assert execution["mode"] == "program (dmp motions)"
    clearances = [e for e in execution["events"] if e["event"] == "clearance"]
    assert clearances and min(e["least_m"] for e in clearances) >= 0.02
    jsonschema = pytest.importorskip("jsonschema")
    from handlfd.skills.program import schema_text

    jsonschema.validate(data, json.loads(schema_text()))
    assert all(s["motion"]["kind"] == "cartesian_dmp" for s in data["steps"])
    from handlfd.simulation.executor import execution_schema

    jsonschema.validate(execution, execution_schema())
    capsys.readouterr()
    assert main(["adapt", str(prog), "--move", "3=up", "--out", str(tmp_path / "x")]) == 2
    assert "ID=DX,DY" in capsys.readouterr().err
    # Moves the web application refuses are refused with the same sentence, nothing written.
    for move, said in ((f"{obj}=5,5", "off the table"), (f"{obj}=nan,0", "must be numbers")):
        assert main(["adapt", str(prog), "--move", move, "--out", str(tmp_path / "y")]) == 2
        assert said in " ".join(capsys.readouterr().err.split()) and not (tmp_path / "y").exists()
    # Without learned motions: a clear error for --motion dmp, the planner still runs it.
    bare = tmp_path / "bare.json"
    bare.write_text(
        json.dumps(
            {
                **data,
                "steps": [{k: v for k, v in s.items() if k != "motion"} for s in data["steps"]],
            }
        )
    )
    assert (
        main(["adapt", str(bare), "--move", f"{obj}=0.04,-0.03", "--out", str(tmp_path / "b")]) == 2
    )
    assert "no learned motions" in capsys.readouterr().err and not (tmp_path / "b").exists()
    args = ["simulate", str(bare), "--motion", "planner", "--out", str(tmp_path / "b")]
    assert main(args) == 0
    assert main(["simulate", str(prog), "--motion", "tpgmm", "--out", str(tmp_path / "t")]) == 2
    assert "--model" in capsys.readouterr().err
    broken = json.loads(prog.read_text())
    broken["steps"][1]["motion"]["weights"] = broken["steps"][1]["motion"]["weights"][:-1]
    bad_motion = tmp_path / "bad_motion.json"
    bad_motion.write_text(json.dumps(broken))
    assert main(["simulate", str(bad_motion), "--motion", "dmp", "--out", str(tmp_path / "m")]) == 2
    err = capsys.readouterr().err
    assert "step 2" in err and "motion" in err and not (tmp_path / "m").exists()
    bad = tmp_path / "bad.json"
    data["steps"][0]["object"] = 9
    bad.write_text(json.dumps(data))
    assert main(["simulate", str(bad), "--out", str(tmp_path / "y")]) == 2
