"""``handlfd export lerobot``: two simulated runs of one synthesized demonstration (the run
and the task adapted to a moved cube), exported and read back with pyarrow against the
LeRobotDataset v3.0 layout (and with LeRobot's own loader when it is installed)."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from handlfd.cli import main

pa = pytest.importorskip("pyarrow", reason="the dataset extra (pyarrow) is not installed")
pq = pytest.importorskip("pyarrow.parquet")
pytest.importorskip("mujoco", reason="the sim extra (MuJoCo) is not installed")

LAYOUT = [
    "meta/info.json",
    "meta/stats.json",
    "meta/tasks.parquet",
    "meta/subtasks.parquet",
    "meta/episodes/chunk-000/file-000.parquet",
    "data/chunk-000/file-000.parquet",
]
VIDEO = "videos/observation.images.front/chunk-000/file-000.mp4"


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A short clean demonstration at 10 Hz, simulated (with video) and adapted (a cube moved
    3 cm, with video), both exported from the robot and the demonstration exported."""
    root = tmp_path_factory.mktemp("lerobot")
    rec, sim, adapted = root / "rec", root / "sim", root / "adapted"
    synth = ["synth", "pick_up@3,place", "--seed", "0", "--noise", "clean"]
    assert main([*synth, "--hand-rate", "10", "--marker-rate", "10", "--out", str(rec)]) == 0
    assert main(["simulate", str(rec), "--out", str(sim), "--video"]) == 0
    adapt = ["adapt", str(rec), "--move", "3=0.03,0.02", "--motion", "planner", "--video"]
    assert main([*adapt, "--out", str(adapted)]) == 0
    out = {"rec": rec, "sim": sim, "adapted": adapted}
    out["robot"] = root / "robot-ds"
    assert main(["export", "lerobot", str(sim), str(adapted), "--out", str(out["robot"])]) == 0
    out["demo"] = root / "demo-ds"
    cmd = ["export", "lerobot", str(sim), "--source", "demonstration", "--out", str(out["demo"])]
    assert main(cmd) == 0
    return out


def _read(ds: Path) -> tuple[dict, dict[str, np.ndarray], list[dict]]:
    info = json.loads((ds / "meta/info.json").read_text())
    table = pq.read_table(ds / "data/chunk-000/file-000.parquet")
    data = {name: np.array(table[name].to_pylist()) for name in table.column_names}
    episodes = pq.read_table(ds / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    return info, data, episodes


def _index_table(path: Path, name: str) -> list[str]:
    """The values of ``meta/tasks.parquet`` or ``subtasks.parquet`` by their index."""
    rows = pq.read_table(path).to_pylist()
    pandas = json.loads(pq.read_schema(path).metadata[b"pandas"])
    index = pandas["index_columns"][0]
    return [r[index] for r in sorted(rows, key=lambda r: r[f"{name}_index"])]


def test_the_layout_and_info_of_the_robot_dataset(runs: dict[str, Path]) -> None:
    ds = runs["robot"]
    for name in [*LAYOUT, VIDEO]:
        assert (ds / name).is_file(), name
    info, data, episodes = _read(ds)
    schema = pq.read_schema(ds / "data/chunk-000/file-000.parquet")
    assert info["codebase_version"] == "v3.0" and info["fps"] == 30
    assert info["total_episodes"] == 2 == len(episodes)
    assert info["total_frames"] == data["index"].size
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert (
        info["video_path"].format(video_key="observation.images.front", chunk_index=0, file_index=0)
        == VIDEO
    )
    for key, ft in info["features"].items():
        if ft["dtype"] == "video":
            assert ft["shape"] == [480, 640, 3] and ft["info"]["video.fps"] == 30
            continue
        column, arrow = data[key], schema.field(key).type
        assert ft["shape"] == ([1] if column.ndim == 1 else [column.shape[1]]), key
        if column.ndim == 2:  # a vector: a fixed-size list of its length
            assert arrow.list_size == ft["shape"][0]
            arrow = arrow.value_type
        assert arrow == pa.from_numpy_dtype(np.dtype(ft["dtype"])), key
        if ft["names"] is not None:
            assert len(ft["names"]) == ft["shape"][0]
    assert info["features"]["observation.environment_state"]["shape"] == [3 * 7]


def test_frames_are_numbered_and_timed_per_episode(runs: dict[str, Path]) -> None:
    info, data, episodes = _read(runs["robot"])
    assert np.array_equal(data["index"], np.arange(data["index"].size))
    for ep in episodes:
        rows = slice(ep["dataset_from_index"], ep["dataset_to_index"])
        assert ep["length"] == ep["dataset_to_index"] - ep["dataset_from_index"]
        assert np.all(data["episode_index"][rows] == ep["episode_index"])
        assert np.array_equal(data["frame_index"][rows], np.arange(ep["length"]))
        assert np.allclose(data["timestamp"][rows], np.arange(ep["length"]) / info["fps"])
    assert episodes[1]["dataset_from_index"] == episodes[0]["dataset_to_index"]


def test_the_frames_are_the_measured_states_at_the_video_frames(runs: dict[str, Path]) -> None:
    """Frame i holds the run's measured state at the control step the video took its frame
    i at (the first at or after i/30 s), the command that followed it as the action."""
    _, data, episodes = _read(runs["robot"])
    for ep, run in zip(episodes, (runs["sim"], runs["adapted"]), strict=True):
        rows = slice(ep["dataset_from_index"], ep["dataset_to_index"])
        with np.load(run / "robot_state.npz") as state:
            t, q_arm, p_tcp, p_obj = state["t"], state["q_arm"], state["p_tcp"], state["p_obj"]
        k = _steps_of_frames(t, data["observation.state"][rows][:, :7], q_arm)
        assert np.allclose(data["observation.tcp_pose"][rows][:, :3], p_tcp[k], atol=1e-6)
        env = data["observation.environment_state"][rows].reshape(ep["length"], 3, 7)
        assert np.allclose(env[:, :, :3], p_obj[k], atol=1e-6)
        commands = np.loadtxt(run / "joint_trajectory.csv", delimiter=",", skiprows=1)
        after = np.minimum(k + 1, len(commands) - 1)
        assert np.allclose(data["action"][rows], commands[after, 1:9], atol=1e-6)


def _steps_of_frames(t: np.ndarray, frames: np.ndarray, q_arm: np.ndarray) -> np.ndarray:
    """The control step of each frame, checked: the first at or after i/30 s (within the
    rounding of the simulated clock, which accumulates 10 ms steps, and of the video's
    1/30 s, which accumulate too), its measured joints the frame's."""
    grid = np.arange(len(frames)) / 30
    early, late = np.searchsorted(t, grid - 1e-6), np.searchsorted(t, grid + 1e-6)
    same = np.all(np.abs(frames - q_arm[early]) < 1e-6, axis=1)
    assert np.all(same | np.all(np.abs(frames - q_arm[late]) < 1e-6, axis=1))
    k = np.where(same, early, late)
    assert np.all(np.diff(k) > 0) and np.all(np.abs(t[k] - grid) < 0.01 + 1e-6)
    return k


def test_stats_match_the_data(runs: dict[str, Path]) -> None:
    ds = runs["robot"]
    _, data, episodes = _read(ds)
    stats = json.loads((ds / "meta/stats.json").read_text())
    for key in ("observation.state", "action", "observation.environment_state", "timestamp"):
        x = data[key].astype(np.float64).reshape(len(data[key]), -1)
        assert np.allclose(stats[key]["min"], x.min(axis=0))
        assert np.allclose(stats[key]["max"], x.max(axis=0))
        assert np.allclose(stats[key]["mean"], x.mean(axis=0), atol=1e-6)
        assert np.allclose(stats[key]["std"], x.std(axis=0), atol=1e-6)
        assert stats[key]["count"] == [len(x)]
        first = x[episodes[0]["dataset_from_index"] : episodes[0]["dataset_to_index"]]
        assert np.allclose(episodes[0][f"stats/{key}/max"], first.max(axis=0))
    image = stats["observation.images.front"]
    assert np.array(image["mean"]).shape == (3, 1, 1)
    assert 0 <= np.min(image["min"]) <= np.max(image["max"]) <= 1


def test_tasks_and_the_skill_of_every_frame(runs: dict[str, Path]) -> None:
    ds = runs["robot"]
    _, data, episodes = _read(ds)
    tasks = _index_table(ds / "meta/tasks.parquet", "task")
    skills = _index_table(ds / "meta/subtasks.parquet", "subtask")
    for ep, run in zip(episodes, (runs["sim"], runs["adapted"]), strict=True):
        execution = json.loads((run / "execution.json").read_text())
        steps = [s["what"] for s in execution["steps"]]
        rows = slice(ep["dataset_from_index"], ep["dataset_to_index"])
        assert ep["tasks"] == [", ".join(steps)]
        assert {tasks[i] for i in data["task_index"][rows]} == set(ep["tasks"])
        per_frame = [skills[i] for i in data["subtask_index"][rows]]
        ran = [s for i, s in enumerate(per_frame) if i == 0 or per_frame[i - 1] != s]
        assert [s.replace("_", " ") for s in ran] == [w.rsplit(" cube", 1)[0] for w in steps]
        with np.load(run / "robot_state.npz") as state:
            t = state["t"]
            q_arm = state["q_arm"]
        k = _steps_of_frames(t, data["observation.state"][rows][:, :7], q_arm)
        for e in execution["events"]:
            if e["event"] in ("start move_with", "start place"):
                i = int(np.searchsorted(t[k], e["t"] + 1e-9))  # the first frame after
                assert per_frame[i] == e["event"].removeprefix("start ")


def test_the_video_holds_every_episode_at_the_frame_rate(runs: dict[str, Path]) -> None:
    """As many frames as the data at 30 fps; each episode's span of the video is its run's
    video (re-encoded: its last frame nearer the run's own than the other run's)."""
    import imageio_ffmpeg

    from handlfd.export.episodes import video_frames

    ds = runs["robot"]
    _, data, episodes = _read(ds)
    reader = imageio_ffmpeg.read_frames(str(ds / VIDEO))
    meta = next(reader)
    reader.close()
    assert meta["fps"] == 30 and meta["size"] == (640, 480) and meta["codec"].startswith("h264")
    ends = {ep["dataset_to_index"] - 1 for ep in episodes}
    frames, kept = 0, {}
    for i, frame in enumerate(video_frames(ds / VIDEO)):
        frames += 1
        if i in ends:
            kept[i] = frame.astype(np.float64)
    assert frames == data["index"].size
    key = "videos/observation.images.front"
    last_of = {}
    for run in (runs["sim"], runs["adapted"]):
        n = 0
        for frame in video_frames(run / "video.mp4"):
            n, last = n + 1, frame
        last_of[run] = (n, last.astype(np.float64))
    for ep, run in zip(episodes, (runs["sim"], runs["adapted"]), strict=True):
        assert ep[f"{key}/from_timestamp"] == pytest.approx(ep["dataset_from_index"] / 30)
        assert ep[f"{key}/to_timestamp"] == pytest.approx(ep["dataset_to_index"] / 30)
        assert last_of[run][0] == ep["length"]
        last = kept[ep["dataset_to_index"] - 1]
        other = runs["adapted" if run == runs["sim"] else "sim"]
        assert np.abs(last - last_of[run][1]).mean() < np.abs(last - last_of[other][1]).mean()


def test_a_run_without_video_is_rendered_again(runs: dict[str, Path], tmp_path: Path) -> None:
    """The frames rendered from what the run measured are the frames its video took (the
    same within the video's compression, nearer than the frames 5 later)."""
    from handlfd.export.episodes import video_frames

    bare = tmp_path / "bare"
    shutil.copytree(runs["sim"], bare)
    (bare / "video.mp4").unlink()
    assert main(["export", "lerobot", str(bare), "--out", str(tmp_path / "ds")]) == 0
    rendered = list(video_frames(tmp_path / "ds" / VIDEO))
    recorded = list(video_frames(runs["sim"] / "video.mp4"))
    assert len(rendered) == len(recorded)
    near, later = [], []
    for i in range(0, len(rendered) - 5, 10):
        near.append(np.abs(rendered[i].astype(float) - recorded[i]).mean())
        later.append(np.abs(rendered[i].astype(float) - recorded[i + 5]).mean())
    assert max(near) < 1.0 and np.mean(near) < np.mean(later) / 2


def test_the_demonstration_dataset(runs: dict[str, Path]) -> None:
    from handlfd.processing import Demonstration
    from handlfd.recording import read_labels

    ds = runs["demo"]
    for name in LAYOUT:
        assert (ds / name).is_file(), name
    assert not (ds / "videos").exists()
    info, data, episodes = _read(ds)
    assert info["video_path"] is None and info["total_episodes"] == 1
    demo = Demonstration.load(runs["sim"] / "demonstration.npz")
    # the demonstration is processed onto a 30 Hz time base: its samples are the frames
    n = data["index"].size
    assert np.allclose(demo.t[0] + np.arange(n) / 30, demo.t[:n])
    state = data["observation.state"]
    assert np.allclose(state[:, :3], demo.p_ref_tcp[:n], atol=1e-6)
    assert np.allclose(state[:, 7], demo.aperture[:n], atol=1e-6)
    assert np.allclose(np.abs(np.sum(state[:, 3:7] * demo.q_ref_tcp[:n], axis=1)), 1, atol=1e-5)
    assert np.allclose(data["action"][:-1], data["observation.state"][1:])
    labels = read_labels(runs["sim"] / "segments.json")
    skills = _index_table(ds / "meta/subtasks.parquet", "subtask")
    t = demo.t[0] + data["timestamp"].astype(np.float64)
    for seg in labels:
        inside = (t > seg.start + 0.02) & (t < seg.end - 0.02)
        assert {skills[i] for i in data["subtask_index"][inside]} == {seg.skill}


def test_lerobot_loads_the_dataset(runs: dict[str, Path]) -> None:
    dataset = pytest.importorskip(
        "lerobot.datasets.lerobot_dataset", reason="lerobot is not installed"
    )
    ds = dataset.LeRobotDataset("local/handlfd", root=runs["robot"], video_backend="pyav")
    assert len(ds) == json.loads((runs["robot"] / "meta/info.json").read_text())["total_frames"]
    item = ds[len(ds) - 1]
    assert item["observation.images.front"].shape == (3, 480, 640)
    assert item["subtask"] == "move_to" and item["task"].startswith("pick up cube 3")


def test_bad_input_is_one_sentence(runs: dict[str, Path], tmp_path: Path, capsys) -> None:
    out = tmp_path / "ds"
    assert main(["export", "lerobot", str(runs["rec"]), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "has no execution.json" in err and "Traceback" not in err and not out.exists()
    assert main(["export", "lerobot", str(tmp_path / "nowhere"), "--out", str(out)]) == 2
    assert "is not a folder" in capsys.readouterr().err
    cmd = ["export", "lerobot", str(runs["adapted"]), "--source", "demonstration"]
    assert main([*cmd, "--out", str(out)]) == 2
    assert "has no demonstration.npz" in capsys.readouterr().err
    assert main(["export", "lerobot", str(runs["sim"]), "--source", "hand", "--out", str(out)]) == 2
    # a run of another arm without its video: handlfd cannot render that arm again
    other = tmp_path / "other-arm"
    shutil.copytree(runs["sim"], other)
    (other / "video.mp4").unlink()
    with np.load(other / "robot_state.npz") as state:
        arrays = {k: state[k] for k in state.files}
    np.savez(other / "robot_state.npz", **{**arrays, "robot_xml": np.array("panda.xml")})
    assert main(["export", "lerobot", str(runs["sim"]), str(other), "--out", str(out)]) == 2
    assert "another arm" in capsys.readouterr().err and not out.exists()


def test_without_pyarrow_the_extra_is_named(
    runs: dict[str, Path], tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import fails
    assert main(["export", "lerobot", str(runs["sim"]), "--out", str(tmp_path / "ds")]) == 2
    err = capsys.readouterr().err
    assert "needs pyarrow: pip install 'handlfd[dataset]'" in " ".join(err.split())


def test_an_existing_dataset_is_replaced_only_with_force(
    runs: dict[str, Path], tmp_path: Path, capsys
) -> None:
    out = tmp_path / "ds"
    shutil.copytree(runs["demo"], out)
    before = (out / "meta/info.json").read_text()
    cmd = ["export", "lerobot", str(runs["sim"]), "--out", str(out)]
    assert main(cmd) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "meta/info.json").read_text() == before
    assert main([*cmd, "--force"]) == 0
    assert json.loads((out / "meta/info.json").read_text())["video_path"] is not None
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    assert main([*cmd[:-1], str(mine), "--force"]) == 2
    assert (mine / "notes.txt").read_text() == "keep"
