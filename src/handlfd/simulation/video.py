"""Offscreen video of a simulated run (MuJoCo renderer, H.264 via imageio-ffmpeg)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

#: Width and height [px] of the videos.
VIDEO_SIZE = (640, 480)
#: Frames per second of simulated time: a run takes a frame at the first control step at or
#: after each 1/VIDEO_FPS s.
VIDEO_FPS = 30


def ensure_offscreen_gl() -> None:
    """Render without a display: EGL (CPU Mesa works), unless the user chose otherwise."""
    os.environ.setdefault("MUJOCO_GL", "egl")


def video_writer(path: str | Path, fps: int = VIDEO_FPS) -> Any:
    """An imageio writer of an H.264 (yuv420p) MP4 at ``path``: append frames, close."""
    import imageio.v2 as imageio

    return imageio.get_writer(
        path,
        fps=fps,
        codec="libx264",
        quality=7,
        macro_block_size=16,
        pixelformat="yuv420p",
        ffmpeg_log_level="error",
    )


def _renderer(model: Any) -> Any:
    """An offscreen renderer of the videos' size for ``model``."""
    import mujoco

    model.vis.quality.offsamples = 0
    return mujoco.Renderer(model, height=VIDEO_SIZE[1], width=VIDEO_SIZE[0])


class VideoRecorder:
    """Collects frames from a camera of the scene and writes an MP4.

    Use as the ``video`` callback of :func:`handlfd.simulation.executor.execute`.
    """

    def __init__(self, camera: str = "front") -> None:
        ensure_offscreen_gl()
        self.camera = camera
        self.frames: list[Any] = []
        self._renderer: Any = None

    def __call__(self, model: Any, data: Any) -> None:
        if self._renderer is None:
            self._renderer = _renderer(model)
        self._renderer.update_scene(data, camera=self.camera)
        self.frames.append(self._renderer.render().copy())

    def write(self, path: str | Path, fps: int = VIDEO_FPS) -> Path:
        path = Path(path)
        with video_writer(path, fps) as writer:
            for frame in self.frames:
                writer.append_data(frame)
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        return path


def render_states(
    state: dict[str, Any], steps: Any, base_xyz: tuple[float, ...], base_yaw_deg: float
) -> Iterator[Any]:
    """The frames (H, W, 3) the run's video would have shown at control ``steps``, rendered
    again from what the run measured then (``robot_state.npz``: the arm's joints, the
    fingers, the cubes' poses) in the scene of its robot base (the ``robot base`` event)."""
    import mujoco

    from handlfd.simulation.scene import FINGER_JOINTS, SceneConfig, arm_joints, build_model

    ensure_offscreen_gl()
    ids = [int(m) for m in state["object_ids"]]
    scene = SceneConfig(base_xyz=tuple(base_xyz), base_yaw=float(np.radians(base_yaw_deg)))  # type: ignore[arg-type]
    model = build_model(scene, {m: (state["p_obj"][0, k], 0.0) for k, m in enumerate(ids)})
    data = mujoco.MjData(model)
    arm = [model.joint(j).qposadr[0] for j in arm_joints(model)]
    fingers = [model.joint(f).qposadr[0] for f in FINGER_JOINTS]
    cubes = [model.joint(f"cube{m}").qposadr[0] for m in ids]
    renderer = _renderer(model)
    try:
        for k in steps:
            data.qpos[arm] = state["q_arm"][k]
            data.qpos[fingers] = state["gripper_m"][k] / 2
            for j, adr in enumerate(cubes):
                q = state["q_obj"][k, j]
                data.qpos[adr : adr + 7] = [*state["p_obj"][k, j], q[3], q[0], q[1], q[2]]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera="front")
            yield renderer.render().copy()
    finally:
        renderer.close()
