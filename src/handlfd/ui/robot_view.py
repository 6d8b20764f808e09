"""The simulated robot's run as data a 3D viewer can play: body meshes and their poses.

:class:`PoseRecorder` is a ``video`` callback of the executor (called at 30 Hz
of simulated time): it keeps every body's pose and, at the first call, the
visible geoms of the model (meshes, boxes, cylinders, spheres) in their body's
frame. Optionally it passes each frame on to a video recorder too.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: MuJoCo geom groups drawn (the viewer's default: 0-2; collision shapes are in 3).
VISIBLE_GROUPS = (0, 1, 2)


@dataclass
class Geom:
    """One visible geom in its body's frame."""

    body: int
    kind: str  # "mesh", "box", "cylinder", "sphere", "capsule"
    pos: FloatArray
    wxyz: FloatArray
    rgba: FloatArray
    size: FloatArray  # box: half sizes; cylinder/capsule: (radius, half length); sphere: radius
    vertices: FloatArray | None = None
    faces: NDArray[np.int32] | None = None


@dataclass
class RobotRun:
    """Body poses of a simulated run at 30 Hz: ``xpos`` (F, B, 3), ``xquat`` (F, B, 4 wxyz)."""

    body_names: list[str]
    geoms: list[Geom]
    t: FloatArray
    xpos: FloatArray
    xquat: FloatArray
    cube_bodies: dict[int, int] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if self.t.size else 0.0

    def frame_at(self, t: float) -> int:
        """Index of the last frame at or before ``t`` [s]."""
        return int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 1))


def model_geoms(model: Any) -> list[Geom]:
    """The visible geoms of a compiled MuJoCo model (the floor plane left out)."""
    import mujoco

    kinds = {
        int(mujoco.mjtGeom.mjGEOM_MESH): "mesh",
        int(mujoco.mjtGeom.mjGEOM_BOX): "box",
        int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
        int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
        int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    }
    out = []
    for g in range(model.ngeom):
        kind = kinds.get(int(model.geom_type[g]))
        if kind is None or int(model.geom_group[g]) not in VISIBLE_GROUPS:
            continue
        rgba = model.geom_rgba[g].copy()
        mat = int(model.geom_matid[g])
        if mat >= 0:
            rgba = model.mat_rgba[mat].copy()
        if rgba[3] == 0:
            continue
        geom = Geom(
            body=int(model.geom_bodyid[g]),
            kind=kind,
            pos=model.geom_pos[g].copy(),
            wxyz=model.geom_quat[g].copy(),
            rgba=rgba,
            size=model.geom_size[g].copy(),
        )
        if kind == "mesh":
            m = int(model.geom_dataid[g])
            v0, nv = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
            f0, nf = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
            geom.vertices = model.mesh_vert[v0 : v0 + nv].astype(np.float64)
            geom.faces = model.mesh_face[f0 : f0 + nf].astype(np.int32)
        out.append(geom)
    return out


class PoseRecorder:
    """Executor ``video`` callback that keeps the run for a 3D viewer (and feeds ``video``)."""

    def __init__(self, video: Any = None, on_frame: Any = None) -> None:
        self.video = video
        self.on_frame = on_frame
        self._geoms: list[Geom] | None = None
        self._names: list[str] = []
        self._cubes: dict[int, int] = {}
        self._t: list[float] = []
        self._pos: list[FloatArray] = []
        self._quat: list[FloatArray] = []

    def __call__(self, model: Any, data: Any) -> None:
        if self._geoms is None:
            self._geoms = model_geoms(model)
            self._names = [model.body(b).name for b in range(model.nbody)]
            self._cubes = {
                int(name[4:]): b
                for b, name in enumerate(self._names)
                if name.startswith("cube") and name[4:].isdigit()
            }
        self._t.append(float(data.time))
        self._pos.append(data.xpos.copy())
        self._quat.append(data.xquat.copy())
        if self.video is not None:
            self.video(model, data)
        if self.on_frame is not None:
            self.on_frame(float(data.time))

    def run(self) -> RobotRun:
        """The recorded run (at least one frame must have been recorded)."""
        if self._geoms is None:
            raise RuntimeError("the simulation recorded no frame")
        t = np.asarray(self._t)
        return RobotRun(
            self._names,
            self._geoms,
            t - t[0],
            np.stack(self._pos),
            np.stack(self._quat),
            self._cubes,
        )
