"""Run folders read as episodes of a dataset: the simulated robot's run, or the human
demonstration it reproduced, sampled at one frame rate with the skill of every frame.

A run folder is what ``handlfd simulate`` (or ``demo``, ``adapt``) wrote:
``execution.json`` (events, steps), ``joint_trajectory.csv`` (the commands per control
step), ``robot_state.npz`` (what the arm and the cubes measured then), ``video.mp4``
(with ``--video``; without, the frames are rendered again from ``robot_state.npz``),
``segments.json`` and ``demonstration.npz`` (from a recording).

Frames of the robot are the control steps at which the video takes its frames (the first
step at or after each 1/30 s of simulated time), so frame ``i`` of the data and of the
video are the same instant. Quaternions are (x, y, z, w), positions in metres, in the
table's frame (the demonstration's reference frame).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.simulation.video import VIDEO_FPS

FloatArray = NDArray[np.float64]

Source = Literal["robot", "demonstration"]

#: Frames per second of an exported episode: the simulation's video rate.
FPS = VIDEO_FPS

POSE_NAMES = ["x", "y", "z", "qx", "qy", "qz", "qw"]
JOINT_NAMES = [*(f"joint{i}" for i in range(1, 8)), "gripper_opening"]
DEMO_NAMES = ["tcp_x", "tcp_y", "tcp_z", "tcp_qx", "tcp_qy", "tcp_qz", "tcp_qw", "aperture"]


@dataclass(frozen=True)
class Episode:
    """One run as frames at :data:`FPS`.

    ``vectors``: feature name -> (T, n) values (``observation.state``, ``action``, ...),
    named by ``names``; ``skills`` (T,) the skill of every frame; ``task`` what the whole
    episode does ("pick up cube 3, place cube 3"); ``video`` yields the camera's frames
    (H, W, 3), frame ``i`` showing frame ``i`` (the run's video.mp4, or rendered again from
    what it measured; None: no camera, or another arm than the bundled one without a
    video); ``object_ids`` the cubes in ``observation.environment_state``, in order.
    """

    run: Path
    task: str
    skills: list[str]
    vectors: dict[str, FloatArray]
    names: dict[str, list[str]]
    object_ids: tuple[int, ...]
    video: Callable[[], Iterator[NDArray[np.uint8]]] | None

    @property
    def length(self) -> int:
        return len(self.skills)


def read_episode(run: Path, source: Source) -> Episode:
    """The run folder ``run`` as an episode of ``source`` (the robot, or the demonstration)."""
    if not run.is_dir():
        raise HandlfdError(f"{run} is not a folder; give run folders of `handlfd simulate`.")
    return robot_episode(run) if source == "robot" else demonstration_episode(run)


def _needs(run: Path, name: str, why: str) -> Path:
    path = run / name
    if not path.is_file():
        raise HandlfdError(f"{run} has no {name}: {why}.")
    return path


def video_frame_steps(t: FloatArray, rate: float = FPS) -> NDArray[np.int64]:
    """The control steps (indices into ``t`` [s], the time after each step) at which the
    simulation's video takes a frame: the first at or after each ``1/rate`` s."""
    steps, next_frame = [], 0.0
    for k, tk in enumerate(t):
        if tk >= next_frame:
            steps.append(k)
            next_frame += 1 / rate
    return np.array(steps, dtype=np.int64)


def robot_episode(run: Path) -> Episode:
    """The simulated robot's run in ``run``: measured joints and gripper as the state, the
    commands that followed each frame as the action, the TCP and cube poses, the video."""
    simulate = "not a run folder of `handlfd simulate` (simulate it again to record it)"
    execution = json.loads(_needs(run, "execution.json", simulate).read_text())
    commands = np.loadtxt(
        _needs(run, "joint_trajectory.csv", simulate), delimiter=",", skiprows=1, ndmin=2
    )
    with np.load(_needs(run, "robot_state.npz", simulate), allow_pickle=False) as data:
        state = {k: data[k] for k in data.files}
    steps = video_frame_steps(state["t"])
    if steps.size < 2:
        raise HandlfdError(f"{run} holds {steps.size} frame; a run of 2 or more is needed.")
    ids = tuple(int(m) for m in state["object_ids"])
    p_obj, q_obj = state["p_obj"][steps], state["q_obj"][steps]
    after = np.minimum(steps + 1, commands.shape[0] - 1)  # the command that followed
    vectors = {
        "observation.state": np.column_stack([state["q_arm"][steps], state["gripper_m"][steps]]),
        "action": commands[after, 1:9],
        "observation.tcp_pose": np.column_stack([state["p_tcp"][steps], state["q_tcp"][steps]]),
        "observation.environment_state": np.concatenate([p_obj, q_obj], axis=2).reshape(
            steps.size, 7 * len(ids)
        ),
    }
    if not ids:  # no cube: no environment
        del vectors["observation.environment_state"]
    video = _camera(run, state, steps, execution["events"])
    return Episode(
        run=run,
        task=", ".join(s["what"] for s in execution.get("steps", []) if s.get("what")),
        skills=_robot_skills(run, execution["events"], state["t"][steps]),
        vectors=vectors,
        names=_names(ids, JOINT_NAMES),
        object_ids=ids,
        video=video,
    )


def _camera(
    run: Path, state: dict, steps: NDArray[np.int64], events: list[dict]
) -> Callable[[], Iterator[NDArray[np.uint8]]] | None:
    """The frames of the run's camera: its video.mp4, or rendered again from its states in
    the scene of its robot base (None for another arm than the bundled one: only a video
    shows it)."""
    if (run / "video.mp4").is_file():
        return lambda: video_frames(run / "video.mp4")
    if str(state.get("robot_xml", "")):
        return None
    base = next(e for e in events if e["event"] == "robot base")

    def render() -> Iterator[NDArray[np.uint8]]:
        from handlfd.simulation.video import render_states

        return render_states(state, steps, base["base_xyz"], base["base_yaw_deg"])

    return render


def video_frames(path: Path) -> Iterator[NDArray[np.uint8]]:
    """The frames (H, W, 3) of the video ``path``, in turn, decoded by FFmpeg (its pipes
    closed at the end, or when the caller stops)."""
    import subprocess

    import imageio_ffmpeg

    header = imageio_ffmpeg.read_frames(str(path))
    width, height = next(header)["size"]
    header.close()  # FFmpeg still runs: closing stops it
    command = [imageio_ffmpeg.get_ffmpeg_exe(), "-loglevel", "error", "-i", str(path)]
    command += ["-f", "rawvideo", "-pix_fmt", "rgb24", "-"]
    size = width * height * 3
    with subprocess.Popen(command, stdout=subprocess.PIPE) as ffmpeg:
        assert ffmpeg.stdout is not None
        try:
            while len(raw := ffmpeg.stdout.read(size)) == size:
                yield np.frombuffer(raw, dtype=np.uint8).reshape(height, width, 3)
        finally:
            ffmpeg.stdout.close()
            ffmpeg.kill()


def _names(ids: tuple[int, ...], state: list[str]) -> dict[str, list[str]]:
    return {
        "observation.state": state,
        "action": state,
        "observation.tcp_pose": POSE_NAMES,
        "observation.environment_state": [f"cube{m}_{n}" for m in ids for n in POSE_NAMES],
    }


def _robot_skills(run: Path, events: list[dict], t: FloatArray) -> list[str]:
    """The skill of every frame at times ``t`` [s]: the last skill whose phase started by
    then (a grasp, a release, a correction belong to the skill they are part of; the
    settling before the first skill to the first)."""
    from handlfd.vocabulary.config import default_skill_config

    known = default_skill_config().skills
    starts = [
        (float(e["t"]), name)
        for e in events
        if e["event"].startswith("start ")
        and (name := e["event"].removeprefix("start ").removesuffix(" descent")) in known
    ]
    if not starts:
        raise HandlfdError(
            f"{run} ran no skill (a replay follows the hand): export a segmented run."
        )
    at = np.searchsorted([s for s, _ in starts], t, side="right") - 1
    return [starts[max(int(i), 0)][1] for i in at]


def demonstration_episode(run: Path) -> Episode:
    """The human demonstration of ``run`` (its demonstration.npz and segments.json): the TCP
    pose and the aperture as the state, the next frame's as the action, the objects'."""
    from handlfd.processing import DEMONSTRATION_FILE, Demonstration
    from handlfd.recording import read_labels

    why = "give run folders of `handlfd simulate REC` or `handlfd demo`"
    demo = Demonstration.load(_needs(run, DEMONSTRATION_FILE, why))
    labels = read_labels(_needs(run, "segments.json", why))
    t = np.arange(demo.t[0], demo.t[-1] + 1e-9, 1 / FPS)
    if t.size < 2:
        raise HandlfdError(f"{run}: its demonstration is shorter than two frames.")
    ids = tuple(int(m) for m in demo.object_ids)
    state = np.column_stack(
        [
            _resample(demo.t, demo.p_ref_tcp, t),
            _resample_quat(demo.t, demo.q_ref_tcp, t),
            _resample(demo.t, demo.aperture[:, None], t),
        ]
    )
    objects = [
        np.column_stack(
            [
                _resample(demo.t, demo.p_ref_obj[:, k], t),
                _resample_quat(demo.t, demo.q_ref_obj[:, k], t),
            ]
        )
        for k in range(len(ids))
    ]
    vectors = {
        "observation.state": state,
        "action": state[np.minimum(np.arange(1, t.size + 1), t.size - 1)],
        "observation.tcp_pose": state[:, :7],
    }
    if objects:  # a hand alone has no environment
        vectors["observation.environment_state"] = np.column_stack(objects)
    segments = [s for s in labels if s.skill is not None]
    if not segments:
        raise HandlfdError(f"{run / 'segments.json'} names no skill; segment it again.")
    at = np.searchsorted([s.start for s in segments], t, side="right") - 1
    return Episode(
        run=run,
        task=", ".join(
            s.skill.replace("_", " ") + (f" cube {s.object}" if s.object is not None else "")
            for s in segments
            if s.skill is not None
        ),
        skills=[str(segments[max(int(i), 0)].skill) for i in at],
        vectors=vectors,
        names=_names(ids, DEMO_NAMES),
        object_ids=ids,
        video=None,
    )


def _resample(t: FloatArray, x: FloatArray, at: FloatArray) -> FloatArray:
    """Columns of ``x`` (T, n) at times ``at``, linear between the finite samples (a gap
    too long to fill, NaN in the demonstration, bridged by a straight line)."""
    out = np.empty((at.size, x.shape[1]))
    for j in range(x.shape[1]):
        ok = np.isfinite(x[:, j])
        if not ok.any():
            raise HandlfdError("the demonstration has a quantity with no finite sample.")
        out[:, j] = np.interp(at, t[ok], x[ok, j])
    return out


def _resample_quat(t: FloatArray, q: FloatArray, at: FloatArray) -> FloatArray:
    """Unit quaternions (T, 4), sign-continuous, at times ``at``: normalized linear
    interpolation (the frames are dense next to the rotation between two samples)."""
    from handlfd.processing.rotations import quat_continuity

    out = _resample(t, quat_continuity(q), at)
    return out / np.linalg.norm(out, axis=1, keepdims=True)
