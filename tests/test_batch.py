"""handlfd batch: real runs on small synthesized recordings (and one broken), their run
folders and summary, the second call, the engines (this process, local processes, Ray)
giving the same summary, bad values as one sentence."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from handlfd import workflow
from handlfd.cli import main
from handlfd.errors import HandlfdError
from handlfd.extras import missing
from handlfd.recording import read_labels, read_recording
from handlfd.synth import synthesize
from handlfd.workflow.batch import SUMMARY_COLUMNS, TIMING_COLUMNS, summary_cells
from handlfd.workflow.parallel import run_all
from tests.conftest import free_port

MOVE = "3=0.03,0.01"
MOVES = {3: (0.03, 0.01, 0.0)}  # MOVE parsed
RUN_FILES = {
    "demonstration.npz",
    "processing.json",
    "segments.json",
    "program.json",
    "execution.json",
    "joint_trajectory.csv",
    "run.json",
}
HAS_RAY = missing("ray", "cluster", "batch") is None
SRC = Path(__file__).resolve().parents[1] / "src"


@pytest.fixture(scope="module")
def recs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two short recordings (a pick-up and a place of cube 3, 10 Hz hand) and a third whose
    hand file was cut off in the middle of a row."""
    root = tmp_path_factory.mktemp("batch") / "recs"
    for i, name in enumerate(("a", "b"), 1):
        synth = synthesize("pick_up@3,place", seed=i, hand_rate_hz=10.0, speed=1.5, objects=[3, 4])
        synth.write(root / name)
    shutil.copytree(root / "a", root / "broken")
    hand = root / "broken" / "hand_trajectory.csv"
    text = hand.read_text()
    hand.write_text(text[: len(text) // 2])
    return root


@pytest.fixture(scope="module")
def first(recs: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The batch of ``recs`` on this process, with cube 3 moved."""
    out = tmp_path_factory.mktemp("batch-out") / "out"
    assert main(["batch", str(recs), "--out", str(out), "--move", MOVE, "--workers", "1"]) == 3
    return out


def _rows(out: Path) -> list[dict[str, Any]]:
    return json.loads((out / "summary.json").read_text())["recordings"]


def _without_timings(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def test_every_recording_gets_its_run_folder_and_row(recs: Path, first: Path) -> None:
    rows = {r["run"]: r for r in _rows(first)}
    assert sorted(rows) == ["a", "b", "broken"]
    for name in ("a", "b"):
        row, run = rows[name], first / name
        assert RUN_FILES <= {p.name for p in run.iterdir()}
        assert {p.name for p in (run / "adapted").iterdir()} >= {"program.json", "execution.json"}
        assert row["error"] == ""
        assert row["duration_s"] == round(read_recording(recs / name).duration, 3)
        found = read_labels(run / "segments.json")
        truth = read_recording(recs / name).labels
        assert row["skills"] == len(found.skills) == len(truth.skills)
        assert row["sequence"] == " -> ".join(map(str, truth.skills))
        for key, folder in (("", run), ("moved_", run / "adapted")):
            execution = json.loads((folder / "execution.json").read_text())
            assert row[f"{key}success"] is execution["success"] is True
            assert row[f"{key}object_errors_mm"] == {
                m: round(1000 * o["error_m"], 2) for m, o in execution["objects"].items()
            }
        assert all(row[c] > 0 for c in ("process_s", "simulate_s", "adapt_s", "total_s"))
        assert json.loads((run / "run.json").read_text())["batch"] == row


def test_a_broken_recording_gets_its_sentence_and_no_run_folder(recs: Path, first: Path):
    row = {r["run"]: r for r in _rows(first)}["broken"]
    with pytest.raises(HandlfdError) as said:
        workflow.read(recs / "broken")
    assert row["error"] == str(said.value)
    assert "hand_trajectory.csv" in row["error"]
    assert row["success"] is False and row["duration_s"] is None
    assert not (first / "broken").exists()
    assert not [p for p in first.iterdir() if p.name.startswith(".")]  # no staging left


def test_summary_csv_holds_the_rows_of_summary_json(first: Path) -> None:
    with (first / "summary.csv").open(newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames or ()) == SUMMARY_COLUMNS
        cells = list(reader)
    assert cells == [summary_cells(r) for r in _rows(first)]
    a = next(c for c in cells if c["run"] == "a")
    assert a["success"] == "True" and a["object_errors_mm"].startswith("3=")
    info = json.loads((first / "summary.json").read_text())
    assert (info["engine"], info["workers"], info["ran"], info["skipped"]) == ("inline", 1, 3, 0)
    assert info["moves"] == {"3": [0.03, 0.01, 0.0]}


def test_a_second_call_skips_complete_folders_and_redoes_an_incomplete_one(
    recs: Path, first: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    shutil.copytree(first, out)
    (out / "b" / "run.json").unlink()  # b's folder as a run stopped before its end leaves it
    kept = (out / "a" / "run.json").read_text()
    done = workflow.batch([recs], out, moves=MOVES, workers=1)
    assert (done.ran, done.skipped) == (2, 1)  # b again, and the broken one tried again
    assert (out / "a" / "run.json").read_text() == kept
    assert (out / "b" / "run.json").is_file()
    assert _without_timings(done.rows) == _without_timings(_rows(first))
    assert _rows(out) == done.rows
    skipped = next(r for r in done.rows if r["run"] == "a")
    assert skipped == next(r for r in _rows(first) if r["run"] == "a")  # its timings too


def test_a_folder_run_with_other_moves_runs_again(
    recs: Path, first: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "out"
    shutil.copytree(first / "a", out / "a")
    capsys.readouterr()
    assert main(["batch", str(recs / "a"), "--out", str(out), "--workers", "1"]) == 0  # no moves
    said = " ".join(capsys.readouterr().out.split())
    assert "1 recording, 1 run, 0 skipped (complete), none failed; inline, 1 worker(s)" in said
    (row,) = _rows(out)
    assert row["error"] == "" and row["moved_success"] is None
    assert not (out / "a" / "adapted").exists()
    info = json.loads((out / "a" / "run.json").read_text())
    assert info["moves"] == {} and "segments.json" in info["outputs"]
    assert all((out / "a" / name).is_file() for name in info["outputs"])


def _pair(recs: Path) -> list[Path]:
    """A good recording and the broken one, given as folders of their own (their run folders
    are named as in the batch of ``recs``): one round of two workers."""
    return [recs / "a", recs / "broken"]


def _pair_rows(out: Path) -> list[dict[str, Any]]:
    return [r for r in _rows(out) if r["run"] in ("a", "broken")]


def test_two_local_processes_give_the_summary_of_one(recs: Path, first: Path, tmp_path: Path):
    out = tmp_path / "out"
    done = workflow.batch(_pair(recs), out, moves=MOVES, workers=2, engine="processes")
    assert (done.engine, done.workers) == ("processes", 2)
    assert _without_timings(done.rows) == _without_timings(_pair_rows(first))


def test_local_workers_run_one_thread_each_and_leave_this_process_as_it_was(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    monkeypatch.setenv("MUJOCO_GL", "osmesa")  # chosen by the user: kept
    names = ["OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MUJOCO_GL"]
    pool = run_all(os.getenv, names, workers=2, engine="processes")
    assert (pool.engine, pool.workers) == ("processes", 2)
    assert sorted(pool.results) == [(0, "1"), (1, "1"), (2, "osmesa")]
    assert os.environ["OMP_NUM_THREADS"] == "2"


@pytest.mark.skipif(not HAS_RAY, reason="Ray is not installed (pip install 'handlfd[cluster]')")
def test_ray_gives_the_summary_of_one_process(
    recs: Path, first: Path, tmp_path: Path, monkeypatch
) -> None:
    out = tmp_path / "out"
    done = workflow.batch(_pair(recs), out, moves=MOVES, workers=2, engine="ray")
    assert (done.engine, done.workers) == ("ray", 2)
    assert _without_timings(done.rows) == _without_timings(_pair_rows(first))
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    monkeypatch.setenv("MUJOCO_GL", "osmesa")  # chosen by the user: kept
    names = ["OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MUJOCO_GL"]
    pool = run_all(os.getenv, names, workers=2, engine="ray")  # one thread per worker
    assert sorted(pool.results) == [(0, "1"), (1, "1"), (2, "osmesa")]
    assert os.environ["OMP_NUM_THREADS"] == "2"  # this process's own is as it was


@pytest.mark.skipif(not HAS_RAY, reason="Ray is not installed (pip install 'handlfd[cluster]')")
def test_joining_a_running_cluster_gives_the_summary_of_one_process(
    recs: Path, first: Path, tmp_path: Path, capsys
) -> None:
    """A Ray cluster started apart (``ray start --head``, as on a cluster's head node) is
    joined with --address: the recordings run on its workers, the summary is the same."""
    ray_cli = Path(sys.executable).with_name("ray")
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(SRC), "RAY_USAGE_STATS_ENABLED": "0"}
    start = [str(ray_cli), "start", "--head", f"--port={port}", "--num-cpus=2"]
    started = subprocess.run(
        [*start, "--include-dashboard=false", "--disable-usage-stats"],
        env=env, capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    try:
        assert started.returncode == 0, started.stderr
        out = tmp_path / "out"
        argv = ["batch", *map(str, _pair(recs)), "--out", str(out), "--move", MOVE]
        capsys.readouterr()
        assert main([*argv, "--address", f"127.0.0.1:{port}"]) == 3  # "broken" fails
        assert "; ray, 2 worker(s)" in " ".join(capsys.readouterr().out.split())  # its CPUs
        assert _without_timings(_rows(out)) == _without_timings(_pair_rows(first))
    finally:
        subprocess.run([str(ray_cli), "stop", "--force"], env=env, capture_output=True, timeout=120)


def _refused(argv: list[str], capsys) -> str:
    """The one error sentence of a refused command (exit status 2)."""
    capsys.readouterr()
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2, err
    assert "Traceback" not in err and "Usage:" not in err, err
    lines = [line for line in err.splitlines() if "handlfd: error:" in line]
    assert len(lines) == 1, err
    return " ".join(err[err.index("handlfd: error:") :].split())


@pytest.mark.parametrize("workers", ["0", "-3"])
def test_workers_below_one_is_a_sentence(recs: Path, tmp_path: Path, capsys, workers) -> None:
    said = _refused(
        ["batch", str(recs), "--out", str(tmp_path / "o"), "--workers", workers], capsys
    )
    assert f"--workers must be 1 or more; got {workers}." in said
    assert not (tmp_path / "o").exists()


def test_a_folder_without_recordings_is_a_sentence(tmp_path: Path, capsys) -> None:
    (tmp_path / "empty" / "sub").mkdir(parents=True)
    said = _refused(["batch", str(tmp_path / "empty"), "--out", str(tmp_path / "o")], capsys)
    assert "holds no recording folder" in said and "hand_trajectory.csv" in said
    said = _refused(["batch", str(tmp_path / "none"), "--out", str(tmp_path / "o")], capsys)
    assert "is not a folder" in said


def test_bad_moves_and_engines_are_sentences(recs: Path, tmp_path: Path, capsys) -> None:
    out = str(tmp_path / "o")
    said = _refused(["batch", str(recs), "--out", out, "--move", "3=a,b"], capsys)
    assert "--move '3=a,b' must be ID=DX,DY[,DYAW_DEG]" in said
    said = _refused(
        ["batch", str(recs), "--out", out, "--address", "h:1", "--engine", "processes"], capsys
    )
    assert "--address joins a Ray cluster" in said
    assert not (tmp_path / "o").exists()


@pytest.mark.skipif(not HAS_RAY, reason="Ray is not installed (pip install 'handlfd[cluster]')")
def test_an_address_where_no_cluster_answers_is_a_sentence(recs, tmp_path, capsys) -> None:
    address = f"127.0.0.1:{free_port()}"  # nothing listens there
    said = _refused(
        ["batch", str(recs), "--out", str(tmp_path / "o"), "--address", address], capsys
    )
    assert f"no Ray cluster answers at --address {address}" in said
    assert not (tmp_path / "o").exists()


#: Ray made unimportable in a fresh interpreter: handlfd as it is without the extra.
NO_RAY = "import sys\nsys.modules['ray'] = None\n"


def _without_ray(code: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(map(str, [SRC, *sys.path]))}
    return subprocess.run(
        [sys.executable, "-c", NO_RAY + code], capture_output=True, text=True, env=env, check=False
    )


def test_address_without_ray_is_a_sentence(recs: Path, tmp_path: Path) -> None:
    argv = ["batch", str(recs), "--out", str(tmp_path / "o"), "--address", "h:1"]
    done = _without_ray(f"from handlfd.cli import main\nsys.exit(main({argv!r}))")
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("handlfd: error:") == 1 and "Traceback" not in done.stderr
    said = " ".join(done.stderr.split())
    assert "--address h:1 joins a Ray cluster, and Ray is not installed: " in said
    assert "pip install 'handlfd[cluster]'." in said
    assert not (tmp_path / "o").exists()


def test_without_ray_several_workers_say_once_how_to_get_it(
    recs: Path, first: Path, tmp_path: Path
) -> None:
    shutil.copytree(first / "a", tmp_path / "o" / "a")  # complete (same moves): none to run
    code = (
        "from handlfd import workflow\n"
        f"r = workflow.batch([{str(recs / 'a')!r}], {str(tmp_path / 'o')!r}, workers=2, "
        "moves={3: (0.03, 0.01, 0.0)}, say=print)\n"
        "print(r.engine, r.skipped)"
    )
    done = _without_ray(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [
        "running on 2 local processes; handlfd batch on Ray needs Ray: pip install "
        "'handlfd[cluster]' (to join a cluster with --address).",
        "processes 1",
    ]
