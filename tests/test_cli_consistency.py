"""The verbs agree: the same options where they do the same thing, the same rules for
replacing files, sentences instead of Python values, plots that say what they show."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from handlfd import workflow
from handlfd.cli import main
from handlfd.errors import HandlfdError
from handlfd.segmentation.templates import default_templates_path


class _Stop(HandlfdError):
    """Raised by a stand-in for a stage: the verb got this far with these arguments."""


@pytest.fixture()
def rec(tmp_path: Path) -> Path:
    out = tmp_path / "rec"
    assert main(["synth", "push@2", "--out", str(out), "--hand-rate", "8"]) == 0
    return out


def _teach_seen(monkeypatch) -> list[dict]:
    """workflow.teach replaced by a stand-in that keeps what it was given and stops."""
    seen: list[dict] = []

    def teach(recording, **kwargs):  # type: ignore[no-untyped-def]
        seen.append(kwargs)
        raise _Stop("stopped after teach")

    monkeypatch.setattr(workflow, "teach", teach)
    return seen


@pytest.mark.parametrize("verb", ["program", "simulate", "learn", "adapt"])
def test_templates_reach_the_segmenter(verb, rec: Path, tmp_path: Path, monkeypatch, capsys):
    seen = _teach_seen(monkeypatch)
    args = {
        "program": ["program", str(rec)],
        "simulate": ["simulate", str(rec)],
        "learn": ["learn", str(rec), str(rec)],
        "adapt": ["adapt", str(rec), "--move", "1=0.01,0"],
    }[verb]
    out = ["--out", str(tmp_path / "out")]
    assert main([*args, *out, "--templates", str(default_templates_path())]) == 2
    assert "stopped after teach" in capsys.readouterr().err
    assert seen and seen[0]["templates"] is not None
    assert seen[0]["templates"].skill_names  # the loaded templates, not a path
    seen.clear()
    assert main([*args, *out]) == 2
    assert seen and seen[0].get("templates") is None  # the shipped ones
    assert main([*args, *out, "--templates", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err
    assert "template file" in err and "does not exist" in err and not seen[1:]


def test_templates_and_segments_exclude_each_other(rec: Path, tmp_path: Path, capsys) -> None:
    tpl = str(default_templates_path())
    labels = str(rec / "labels.json")
    for verb in (["program", str(rec)], ["adapt", str(rec), "--move", "1=0.01,0"]):
        args = [*verb, "--out", str(tmp_path / "o"), "--segments", labels, "--templates", tpl]
        assert main(args) == 2
        assert "with --segments drop one of them" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_adapt_takes_segments(rec: Path, tmp_path: Path, monkeypatch, capsys) -> None:
    seen = _teach_seen(monkeypatch)
    args = ["adapt", str(rec), "--move", "1=0.01,0", "--out", str(tmp_path / "o")]
    assert main([*args, "--segments", str(rec / "labels.json")]) == 2
    segments = seen[0]["segments"]
    assert segments is not None and [s.skill for s in segments] == ["push", "move_to"]
    assert main([*args, "--segments", str(tmp_path / "none.json")]) == 2
    assert len(seen) == 1 and "none.json" in capsys.readouterr().err


def test_adapt_of_a_program_refuses_recording_options(rec: Path, tmp_path: Path, capsys):
    prog = tmp_path / "program.json"
    assert (
        main(["program", str(rec), "--out", str(prog), "--segments", str(rec / "labels.json")]) == 0
    )
    capsys.readouterr()
    args = ["adapt", str(prog), "--move", "1=0.01,0", "--out", str(tmp_path / "o")]
    assert main([*args, "--segments", str(rec / "labels.json")]) == 2
    assert "a program is already cut" in capsys.readouterr().err
    assert main([*args, "--templates", str(default_templates_path())]) == 2
    assert "a program is already cut" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_adapt_takes_base_and_robot(rec: Path, tmp_path: Path, capsys) -> None:
    pytest.importorskip("mujoco", reason="needs the sim extra")
    prog = tmp_path / "program.json"
    assert (
        main(["program", str(rec), "--out", str(prog), "--segments", str(rec / "labels.json")]) == 0
    )
    obj = json.loads(prog.read_text())["steps"][0]["object"]
    capsys.readouterr()
    args = ["adapt", str(prog), "--move", f"{obj}=0.01,0", "--motion", "planner"]
    assert main([*args, "--out", str(tmp_path / "far"), "--base", "2,2"]) == 2
    assert "out of the arm's reach" in capsys.readouterr().err
    assert main([*args, "--out", str(tmp_path / "b"), "--base", "up"]) == 2
    assert "--base 'up' must be X,Y[,YAW_DEG]" in capsys.readouterr().err
    assert main([*args, "--out", str(tmp_path / "r"), "--robot", str(tmp_path / "arm.xml")]) == 2
    assert "arm.xml" in capsys.readouterr().err
    assert not any((tmp_path / n).exists() for n in ("far", "b", "r"))


def test_report_refuses_to_replace_any_report_without_force(rec: Path, tmp_path: Path, capsys):
    run = tmp_path / "run"
    assert main(["process", str(rec), "--out", str(run), "--no-plots"]) == 0
    assert main(["report", str(run)]) == 0
    report = run / "report.html"
    report.write_text("kept")
    capsys.readouterr()
    assert main(["report", str(run)]) == 2  # RUN/report.html as --out: the same rule
    err = capsys.readouterr().err
    assert "report.html exists" in err and "--force" in err and report.read_text() == "kept"
    assert main(["report", str(run), "--force"]) == 0 and "<h1>" in report.read_text()


@pytest.mark.parametrize("kind", ["ros1.bag", "ros2"])
def test_export_rosbag_refuses_without_force(kind: str, rec: Path, tmp_path: Path, capsys):
    pytest.importorskip("rosbags", reason="ROS bags need the capture extra (rosbags)")
    bag = tmp_path / kind
    assert main(["export", "rosbag", str(rec), "--out", str(bag)]) == 0
    size = bag.stat().st_size if bag.is_file() else len(list(bag.iterdir()))
    capsys.readouterr()
    assert main(["export", "rosbag", str(rec), "--out", str(bag)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["export", "rosbag", str(rec), "--out", str(bag), "--force"]) == 0
    assert (bag.stat().st_size if bag.is_file() else len(list(bag.iterdir()))) == size
    assert main(["import", "rosbag", str(bag), "--out", str(tmp_path / "back")]) == 0
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".partial")]
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious")
    assert main(["export", "rosbag", str(rec), "--out", str(mine), "--force"]) == 2
    assert "not a ROS bag" in capsys.readouterr().err
    assert (mine / "thesis.tex").read_text() == "precious"
    assert main(["export", "rosbag", str(rec), "--out", str(tmp_path / "x"), "--ros", "3"]) == 2
    assert "--ros must be 1 or 2, not 3." in capsys.readouterr().err


def test_export_rosbag_help_states_one_default(capsys) -> None:
    assert main(["export", "rosbag", "--help"]) == 0
    text = " ".join(re.sub("[│╭╮╰╯─]", " ", capsys.readouterr().out).split())
    assert "default: 1 for FILE.bag, 2 for a folder" in text
    assert "[default: 0]" not in text and "--force" in text


@pytest.mark.parametrize(
    ("what", "objects", "said"),
    [
        ("scenario1", "3", "scenario1 handles 2 cubes but --objects gives 1 (3); give at least 2"),
        ("2", "2,4", "scenario2 handles 3 cubes but --objects gives 2 (2 and 4)"),
        (
            "pick_up@5,stack@5:a",
            "5",
            "the sequence handles 2 cubes (1 besides 5, which it names) but --objects gives 1",
        ),
    ],
)
def test_synth_too_few_objects_is_a_sentence(what, objects, said, tmp_path: Path, capsys):
    out = tmp_path / "rec"
    assert main(["synth", what, "--out", str(out), "--objects", objects]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert said in err and "[" not in err.partition("error:")[2] and not out.exists()
    # The example it gives works.
    ids = err.partition("e.g. --objects ")[2].split(", or")[0]
    assert main(["synth", what, "--out", str(out), "--objects", ids]) == 0


def test_formats_prints_the_packaged_recording_format(tmp_path: Path, capsys) -> None:
    from tests.conftest import REPO

    assert main(["formats"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("# Recording format")
    for name in ("hand_trajectory.csv", "object_trajectory.csv", "coordinate_frame.csv"):
        assert name in text
    spec = REPO.parent / "shared" / "spec" / "recording-format.md"
    if spec.is_file():  # the packaged copy is the contract's text
        assert text == spec.read_text(encoding="utf-8")
    pyproject = (REPO / "pyproject.toml").read_text()
    assert '"recording/*.md"' in pyproject  # shipped in the wheel
    rec = tmp_path / "rec"
    rec.mkdir()
    assert main(["inspect", str(rec)]) == 2
    assert "`handlfd formats` prints the layout" in " ".join(capsys.readouterr().err.split())


def test_no_message_names_a_file_an_installed_package_lacks() -> None:
    import ast

    from tests.conftest import REPO

    docstrings: set[int] = set()
    for path in sorted((REPO / "src" / "handlfd").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            body = getattr(node, "body", None)
            if isinstance(body, list) and body and isinstance(body[0], ast.Expr):
                docstrings.add(id(body[0].value))
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                sentence = " " in node.value  # a message, not the packaged file's name
                if id(node) not in docstrings and sentence:
                    assert "recording-format.md" not in node.value, f"{path}:{node.lineno}"


def test_process_counts_every_plot_and_reports_inspects_seen_share(rec, tmp_path, capsys):
    from handlfd.features.plots import PLOT_FILES

    assert main(["inspect", str(rec), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    run = tmp_path / "run"
    assert main(["process", str(rec), "--out", str(run)]) == 0
    captured = capsys.readouterr()
    steps = 2 + len(PLOT_FILES)
    assert len(PLOT_FILES) == 4 and f"{steps}/{steps}" in captured.err
    assert sorted(p.name for p in run.glob("*.png")) == sorted(PLOT_FILES)
    report = json.loads((run / "processing.json").read_text())
    assert report["objects"]
    for marker, info in report["objects"].items():
        seen = summary["markers"]["per_marker"][marker]["pose_seen_share"]
        assert info["seen_share"] == pytest.approx(seen, abs=1e-12)
        assert f"seen {100 * seen:.1f} %" in " ".join(captured.out.split())


def test_seen_share_is_the_share_of_pose_rows(rec) -> None:
    import numpy as np

    from handlfd.recording import read_recording
    from handlfd.recording.summary import seen_share

    recording = read_recording(rec)
    for m in recording.object_ids:
        rows = recording.frame_seen[:, m]
        assert seen_share(recording, m) == pytest.approx(rows.sum() / rows.size)
        assert 0 < seen_share(recording, m) < 1 or np.all(rows)


def test_report_of_an_adapt_run_says_what_was_moved(rec: Path, tmp_path: Path, capsys) -> None:
    pytest.importorskip("mujoco", reason="needs the sim extra")
    prog = tmp_path / "program.json"
    assert (
        main(["program", str(rec), "--out", str(prog), "--segments", str(rec / "labels.json")]) == 0
    )
    moved = tmp_path / "moved"
    args = ["adapt", str(prog), "--move", "2=0.02,0.01,10", "--motion", "planner"]
    assert main([*args, "--out", str(moved)]) in (0, 3)  # ran; its success is not the point
    assert main(["report", str(moved)]) == 0
    text = (moved / "report.html").read_text()
    said = "Objects moved before the run: cube 2 by +2.0 cm in x, +1.0 cm in y, turned +10 deg."
    assert said in text
    run = tmp_path / "run"
    assert main(["simulate", str(prog), "--motion", "planner", "--out", str(run)]) in (0, 3)
    assert main(["report", str(run)]) == 0
    assert "Objects moved" not in (run / "report.html").read_text()  # nothing was
