"""The MuJoCo scene: table, cubes at their demonstrated poses, the robot on its base.

The world frame is the reference frame of marker 0 (x, y on the table, z up,
table surface at z = 0). Cubes are 6 cm, their marker on the top face; a
cube's free body sits at its centre, 3 cm below the marker.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError

FloatArray = NDArray[np.float64]

CUBE_HALF_M = 0.03
CUBE_MASS_KG = 0.08
ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("finger_left", "finger_right")
#: Joint velocity limits of the iiwa 14 R820 [rad/s] (85, 85, 100, 75, 130, 135, 135 deg/s).
VELOCITY_LIMITS = np.radians([85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0])
#: Joint acceleration limits used for retiming [rad/s^2] (conservative).
ACCELERATION_LIMITS = np.radians([300.0, 300.0, 300.0, 300.0, 400.0, 400.0, 400.0])
#: A comfortable start configuration (elbow up, gripper down).
HOME_Q = np.array([0.0, 0.55, 0.0, -1.35, 0.0, 0.8, 0.0])


@dataclass(frozen=True)
class SceneConfig:
    """Where the robot stands and what the scene holds (metres, radians)."""

    base_xyz: tuple[float, float, float] | None = None
    """Robot base position in the reference frame; None: placed automatically where the
    arm reaches the most of the task (:func:`auto_base`)."""
    base_yaw: float = 0.0
    """Heading of the robot base about z [rad]."""
    robot_xml: str | None = None
    """Another MJCF arm (default: the bundled iiwa 14), e.g. from a MuJoCo Menagerie
    checkout ($MENAGERIE_ROOT). If it has no site "tcp", handlfd's gripper is attached
    at its ``flange_site`` and position actuators drive its hinge joints."""
    flange_site: str = "attachment_site"
    """Site of a foreign arm where the gripper is attached (Menagerie's name)."""
    cube_friction: float = 1.0
    extra_cameras: bool = True
    objects: dict[int, tuple[FloatArray, FloatArray]] = field(default_factory=dict)


#: Distances [m] from joint 2 to joint 6 the iiwa can make (joint 4 within +-120 deg).
J2_HEIGHT_M = 0.36
J6_TO_TCP_M = 0.276
REACH_MIN_M = 0.44
REACH_MAX_M = 0.80
#: How far inside the reach [m] a pose out of it is pulled (the model is approximate).
REACH_PULL_MARGIN_M = 0.01


def _wrist_reach(p_tcp: FloatArray, R_tcp: FloatArray, base_xy: FloatArray) -> FloatArray:
    """Margin [m] of each TCP pose (n, 3), (n, 3, 3) inside the reach of an arm based at
    ``base_xy``: the wrist (joint 6) 0.276 m behind the TCP on its approach axis must stay
    0.44-0.80 m from joint 2 (negative: out of reach)."""
    wrist = p_tcp - J6_TO_TCP_M * R_tcp[:, :, 2]
    b = np.asarray(base_xy, dtype=np.float64)
    r = np.sqrt(np.sum((wrist[:, :2] - b) ** 2, axis=1) + (wrist[:, 2] - J2_HEIGHT_M) ** 2)
    return np.minimum(r - REACH_MIN_M, REACH_MAX_M - r)


def _share(margins: FloatArray, which: NDArray[np.bool_] | None) -> float:
    """The share of the poses ``which`` (all when none is) inside the reach."""
    if which is None or not which.any():
        return float(np.mean(margins >= 0))
    return float(np.mean(margins[which] >= 0))


def auto_base(
    p_tcp: FloatArray,
    R_tcp: FloatArray,
    keep_clear: FloatArray,
    required: NDArray[np.bool_] | None = None,
    wanted: NDArray[np.bool_] | None = None,
) -> tuple[float, float, float]:
    """A base pose (x, y, yaw) from which the arm reaches the task (see :func:`reach_margins`).

    Bases on rings around the demonstration are tried, facing it. From one that reaches
    every TCP pose, the one with the largest worst-case margin wins. When none does and
    ``required`` (n,) marks the poses the task needs where they are (its grasps, set-downs,
    pushes), the base reaches the most of them, then the most of the ``wanted`` ones (n,)
    (also a locate glide where it passes over its object), then the most of the others:
    what it does not reach is pulled into reach, or named as the step that cannot be done
    (the executor's ``fit_to_reach``). ``keep_clear`` (n, 2): positions the base must stay
    0.15 m from (objects).

    Raises
    ------
    HandlfdError
        Without ``required``, when no base reaches every pose.
    """
    ok = np.all(np.isfinite(p_tcp), axis=1) & np.all(np.isfinite(R_tcp.reshape(-1, 9)), axis=1)
    p_tcp, R_tcp = p_tcp[ok], R_tcp[ok]
    must = None if required is None else np.asarray(required)[ok]
    want = must if wanted is None or must is None else np.asarray(wanted)[ok] | must
    centre = np.median(p_tcp[:, :2], axis=0)
    best, best_score = None, (-np.inf, -np.inf, -np.inf)
    for dist in np.arange(0.30, 0.91, 0.025):
        for ang in np.radians(np.arange(0, 360, 5)):
            b = centre + dist * np.array([np.cos(ang), np.sin(ang)])
            if keep_clear.size and np.min(np.linalg.norm(keep_clear - b, axis=1)) < 0.15:
                continue
            m = _wrist_reach(p_tcp, R_tcp, b)
            worst = float(m.min())
            if worst >= 0:
                score = (2.0, worst, 0.0)  # reaches everything: the most margin
            elif must is None:
                continue
            elif not must.any() or float(m[must].min()) >= 0:
                score = (1.0, _share(m, want), float(np.mean(m >= 0)))
            else:
                score = (0.0, _share(m, must), _share(m, want))
            if score > best_score:
                best, best_score = b, score
    if best is None:
        raise HandlfdError(
            "no robot base position reaches every demonstrated TCP pose (the demonstration spans "
            "more than the iiwa's reach); pass --base X,Y[,YAW_DEG] and expect unreachable poses, "
            "or demonstrate in a smaller workspace."
        )
    yaw = float(np.arctan2(centre[1] - best[1], centre[0] - best[0]))
    return float(best[0]), float(best[1]), yaw


def reach_margins(p_tcp: FloatArray, R_tcp: FloatArray, base_xy: tuple[float, float]) -> FloatArray:
    """The margin [m] of each TCP pose (n, 3), (n, 3, 3) inside the reach of an arm with its
    base at ``base_xy`` (the model of :func:`auto_base`; negative: out of reach)."""
    return _wrist_reach(p_tcp, R_tcp, np.asarray(base_xy, dtype=np.float64))


def reach_margin(p_tcp: FloatArray, R_tcp: FloatArray, base_xy: tuple[float, float]) -> float:
    """The least of :func:`reach_margins`."""
    return float(reach_margins(p_tcp, R_tcp, base_xy).min())


def pulled_into_reach(
    T: FloatArray, base_xy: tuple[float, float], margin: float = REACH_PULL_MARGIN_M
) -> FloatArray:
    """TCP poses (n, 4, 4) moved into the arm's reach: each pose out of it (and only those)
    is shifted horizontally, its height and orientation kept, towards (or away from) the
    base until its wrist is ``margin`` [m] inside; where no height-keeping shift reaches
    (the wrist too far above or below joint 2), straight at joint 2."""
    out = np.array(T, dtype=np.float64, copy=True)
    b = np.asarray(base_xy, dtype=np.float64)
    m = reach_margins(out[:, :3, 3], out[:, :3, :3], base_xy)
    for i in np.flatnonzero(m < 0.0):
        wrist = out[i, :3, 3] - J6_TO_TCP_M * out[i, :3, 2]
        dz = wrist[2] - J2_HEIGHT_M
        h = wrist[:2] - b
        rh = float(np.linalg.norm(h))
        too_far = np.hypot(rh, dz) > 0.5 * (REACH_MIN_M + REACH_MAX_M)
        target = REACH_MAX_M - margin if too_far else REACH_MIN_M + margin
        if abs(dz) < target and rh > 1e-9:
            new_h = h * np.sqrt(target**2 - dz**2) / rh
            shift = np.append(new_h - h, 0.0)
        else:
            j2 = np.array([b[0], b[1], J2_HEIGHT_M])
            shift = j2 + (wrist - j2) * target / max(np.linalg.norm(wrist - j2), 1e-9) - wrist
        out[i, :3, 3] += shift
    return out


def arm_joints(model) -> list[str]:  # type: ignore[no-untyped-def]
    """The arm's hinge joints in model order (everything but fingers and cube bodies)."""
    import mujoco

    names = []
    for j in range(model.njnt):
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        name = model.joint(j).name
        if name in FINGER_JOINTS or model.body(model.jnt_bodyid[j]).name.startswith("cube"):
            continue
        names.append(name)
    return names


def arm_home(model, joints: list[str]) -> FloatArray:  # type: ignore[no-untyped-def]
    """Start configuration: the iiwa's comfortable pose, a keyframe "home", or the joint centres."""
    if tuple(joints) == ARM_JOINTS:
        return HOME_Q.copy()
    for k in range(model.nkey):
        if model.key(k).name == "home":
            return np.array([model.key(k).qpos[model.joint(j).qposadr[0]] for j in joints])
    lo = np.array([model.joint(j).range[0] for j in joints])
    hi = np.array([model.joint(j).range[1] for j in joints])
    limited = np.array([bool(model.jnt_limited[model.joint(j).id]) for j in joints])
    return np.where(limited, 0.5 * (lo + hi), 0.0)


def velocity_limits(joints: list[str]) -> FloatArray:
    """Joint speed limits [rad/s]: the iiwa's for the bundled arm, 1.5 rad/s otherwise."""
    return VELOCITY_LIMITS.copy() if tuple(joints) == ARM_JOINTS else np.full(len(joints), 1.5)


def robot_xml_text(path: str | None) -> str:
    if path is None:
        return resources.files("handlfd.simulation").joinpath("assets", "iiwa14.xml").read_text()
    p = Path(path).expanduser()
    if not p.is_file():
        raise HandlfdError(f"robot model {p} does not exist; pass an MJCF file.")
    return p.read_text(encoding="utf-8")


def cube_pose_from_marker(p_marker: FloatArray, q_marker: FloatArray) -> tuple[FloatArray, float]:
    """Cube centre and yaw for a marker pose (x, y, z, w): the cube stands upright."""
    from handlfd.geometry import matrix_from_quat

    R = matrix_from_quat(q_marker)
    up = R[:, int(np.argmax(np.abs(R[2])))]
    up = up * np.sign(up[2])
    centre = np.asarray(p_marker) - CUBE_HALF_M * up
    heading = R[:, (int(np.argmax(np.abs(R[2]))) + 1) % 3]
    yaw = float(np.arctan2(heading[1], heading[0]))
    centre[2] = max(centre[2], CUBE_HALF_M)
    return centre, yaw


def _robot_parts(config: SceneConfig) -> tuple[str, str, str, str, str]:
    """(compiler attributes, defaults, assets, world bodies, actuators) of the robot, as MJCF."""
    import xml.etree.ElementTree as ET

    text = robot_xml_text(config.robot_xml)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise HandlfdError(f"the robot model is not valid XML ({exc}).") from None

    def children(tag: str) -> str:
        el = root.find(tag)
        return "" if el is None else "".join(ET.tostring(c, encoding="unicode") for c in el)

    compiler = ""
    if config.robot_xml is not None:
        base_dir = Path(config.robot_xml).expanduser().resolve().parent
        comp = root.find("compiler")
        meshdir = comp.get("meshdir", "") if comp is not None else ""
        texdir = comp.get("texturedir", "") if comp is not None else ""
        compiler = (
            f' meshdir="{(base_dir / meshdir).as_posix()}"'
            f' texturedir="{(base_dir / texdir).as_posix()}"'
        )
    world = root.find("worldbody")
    if world is None:
        raise HandlfdError("the robot model has no <worldbody>.")
    has_tcp = any(site.get("name") == "tcp" for site in world.iter("site"))
    if has_tcp:
        return (
            compiler,
            children("default"),
            children("asset"),
            children("worldbody"),
            children("actuator"),
        )
    # A foreign arm: attach the gripper at its flange site, drive its hinges with position servos.
    parents = {c: p for p in world.iter() for c in p}
    flange = next((s for s in world.iter("site") if s.get("name") == config.flange_site), None)
    if flange is None:
        sites = [s.get("name") for s in world.iter("site")]
        raise HandlfdError(
            f"the robot model has no site 'tcp' and no flange site {config.flange_site!r} to "
            f"attach the gripper to (sites: {', '.join(str(x) for x in sites) or 'none'})."
        )
    grip_root = ET.fromstring(
        resources.files("handlfd.simulation").joinpath("assets", "gripper.xml").read_text()
    )
    gripper = grip_root.find("worldbody/body")
    assert gripper is not None
    gripper.set("pos", flange.get("pos", "0 0 0"))
    if flange.get("quat"):
        gripper.set("quat", flange.get("quat", "1 0 0 0"))
    parents[flange].append(gripper)
    joints = [j for j in world.iter("joint") if j.get("type", "hinge") == "hinge" and j.get("name")]
    if not joints:
        raise HandlfdError("the robot model has no named hinge joints to drive.")
    for body in world.iter("body"):
        body.set("gravcomp", "1")
    servos = "".join(
        f'<position name="{j.get("name")}" joint="{j.get("name")}" kp="2000" kv="150" '
        f'forcerange="-300 300"/>'
        for j in joints
    )
    grip_act = "".join(ET.tostring(c, encoding="unicode") for c in grip_root.find("actuator") or [])
    world_text = "".join(ET.tostring(c, encoding="unicode") for c in world)
    return compiler, children("default"), children("asset"), world_text, servos + grip_act


def scene_xml(config: SceneConfig, cubes: dict[int, tuple[FloatArray, float]]) -> str:
    """The whole scene as MJCF text."""
    compiler, default, assets, world, actuator = _robot_parts(config)
    if config.base_xyz is None:
        raise HandlfdError("the scene needs a base position (see auto_base).")
    bx, by, bz = config.base_xyz
    half = config.base_yaw / 2
    world = (
        f'<body name="robot_mount" pos="{bx} {by} {bz}" '
        f'quat="{np.cos(half):.9f} 0 0 {np.sin(half):.9f}">{world}</body>'
    )
    colors = [
        "0.85 0.2 0.2 1",
        "0.2 0.55 0.85 1",
        "0.25 0.7 0.3 1",
        "0.9 0.75 0.2 1",
        "0.6 0.3 0.75 1",
        "0.3 0.75 0.75 1",
        "0.55 0.55 0.55 1",
    ]
    cube_xml = []
    for n, (marker, (centre, yaw)) in enumerate(sorted(cubes.items())):
        h = yaw / 2
        cube_xml.append(
            f'<body name="cube{marker}" pos="{centre[0]:.6f} {centre[1]:.6f} {centre[2]:.6f}" '
            f'quat="{np.cos(h):.9f} 0 0 {np.sin(h):.9f}">'
            f'<freejoint name="cube{marker}"/>'
            f'<geom name="cube{marker}" type="box" '
            f'size="{CUBE_HALF_M} {CUBE_HALF_M} {CUBE_HALF_M}" '
            f'mass="{CUBE_MASS_KG}" friction="{config.cube_friction} 0.02 0.001" condim="6" '
            f'contype="1" conaffinity="3" rgba="{colors[n % len(colors)]}"/>'
            f'<geom type="box" size="0.025 0.025 0.0005" pos="0 0 {CUBE_HALF_M}" contype="0" '
            f'conaffinity="0" rgba="0.95 0.95 0.95 1"/>'
            "</body>"
        )
    return f"""<mujoco model="handlfd_scene">
  <compiler angle="radian" autolimits="true"{compiler}/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="0" offsamples="0"/>
  </visual>
  <default>{default}</default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.78 0.7" rgb2="0.78 0.74 0.66"
             width="256" height="256"/>
    <material name="table" texture="grid" texrepeat="8 8"/>
    {assets}
  </asset>
  <worldbody>
    <light pos="0.3 -0.6 1.8" dir="-0.1 0.4 -1" diffuse="0.8 0.8 0.8" castshadow="false"/>
    <light pos="-0.5 0.8 1.5" dir="0.3 -0.4 -1" diffuse="0.4 0.4 0.4" castshadow="false"/>
    <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 -0.75" rgba="0.35 0.35 0.38 1"
          contype="1" conaffinity="3"/>
    <geom name="table" type="box" size="0.75 0.55 0.02" pos="0.12 0 -0.02" material="table"
          contype="1" conaffinity="3" friction="0.6 0.01 0.001"/>
    <geom name="marker0" type="box" size="0.025 0.025 0.0005" pos="0 0 0.0005" contype="0"
          conaffinity="0" rgba="1 1 1 1"/>
    <camera name="front" pos="1.05 -0.85 0.75" xyaxes="0.63 0.78 0 -0.33 0.27 0.9"/>
    <camera name="side" pos="0.2 -1.3 0.55" xyaxes="1 0 0 0 0.4 0.92"/>
    {world}
    {"".join(cube_xml)}
  </worldbody>
  <actuator>{actuator}</actuator>
</mujoco>"""


def build_model(config: SceneConfig, cubes: dict[int, tuple[FloatArray, float]]):  # type: ignore[no-untyped-def]
    """Compile the scene (MuJoCo imported here: it is the ``sim`` extra)."""
    mujoco = require_mujoco()
    try:
        return mujoco.MjModel.from_xml_string(scene_xml(config, cubes))
    except ValueError as exc:
        raise HandlfdError(f"the robot model does not compile in the scene: {exc}") from None


def require_mujoco():  # type: ignore[no-untyped-def]
    from handlfd.extras import require

    return require("mujoco", "sim", "the simulation")
