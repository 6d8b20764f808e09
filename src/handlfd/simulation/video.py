"""Offscreen video of a simulated run (MuJoCo renderer, H.264 via imageio-ffmpeg)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

#: Width and height [px] of the videos.
VIDEO_SIZE = (640, 480)


def ensure_offscreen_gl() -> None:
    """Render without a display: EGL (CPU Mesa works), unless the user chose otherwise."""
    os.environ.setdefault("MUJOCO_GL", "egl")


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
        import mujoco

        if self._renderer is None:
            model.vis.quality.offsamples = 0
            self._renderer = mujoco.Renderer(model, height=VIDEO_SIZE[1], width=VIDEO_SIZE[0])
        self._renderer.update_scene(data, camera=self.camera)
        self.frames.append(self._renderer.render().copy())

    def write(self, path: str | Path, fps: int = 30) -> Path:
        import imageio.v2 as imageio

        path = Path(path)
        with imageio.get_writer(
            path, fps=fps, codec="libx264", quality=7, macro_block_size=16, ffmpeg_log_level="error"
        ) as writer:
            for frame in self.frames:
                writer.append_data(frame)
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        return path
