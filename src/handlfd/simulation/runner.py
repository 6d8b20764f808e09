"""A plan run on the MuJoCo physics: the arm's model and state, the control loop, and what
the run records (joint trajectory, TCP path, events, one record per program step).

:mod:`handlfd.simulation.executor` drives it phase by phase and
:mod:`handlfd.simulation.corrections` corrects what the cubes show went wrong.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import quat_from_matrix, rot_z, transform_from_Rp
from handlfd.simulation.events import (
    ArmTableCollision,
    ClampedToReach,
    Clearance,
    CorrectionOutOfReach,
    Event,
    PhaseStart,
    PushLeaned,
    Waited,
)
from handlfd.simulation.ik import IKSolver, UnreachableError
from handlfd.simulation.paths import _symmetric_choice
from handlfd.simulation.plan import Phase
from handlfd.simulation.reach import fit_to_reach
from handlfd.simulation.result import RunState, StepRecord
from handlfd.simulation.scene import (
    ACCELERATION_LIMITS,
    ARM_JOINTS,
    CUBE_HALF_M,
    FINGER_JOINTS,
    SceneConfig,
    arm_joints,
    build_model,
    cube_pose_from_marker,
    velocity_limits,
)
from handlfd.simulation.video import VIDEO_FPS

FloatArray = NDArray[np.float64]
JointPath = tuple[FloatArray, FloatArray]  # (n,) retimed times [s], (n, 7) joint angles


CONTROL_DT = 0.01


STEP_TOL_M = 0.01


def _retime(q: FloatArray, t: FloatArray, vmax: FloatArray, amax: FloatArray) -> FloatArray:
    """Times stretched so that no joint exceeds its velocity or acceleration limit.

    Velocity: each interval at least max_j |dq_j| / (0.9 vmax_j). Acceleration: where
    the change of velocity between neighbouring intervals exceeds a dt, both are
    stretched, a few passes (a conservative time scaling, not an optimal one).
    """
    if q.shape[0] < 2:
        return t - t[0]
    dq = np.diff(q, axis=0)
    dt = np.maximum(np.diff(t), np.max(np.abs(dq) / (0.9 * vmax), axis=1))
    dt = np.maximum(dt, 1e-4)
    for _ in range(20):
        v = dq / dt[:, None]
        acc = np.abs(np.diff(v, axis=0)) / (0.5 * (dt[1:] + dt[:-1]))[:, None]
        ratio = np.max(acc / (0.9 * amax), axis=1)
        if np.all(ratio <= 1.0):
            break
        scale = np.sqrt(np.maximum(ratio, 1.0))
        dt[1:] *= np.where(ratio > 1.0, scale, 1.0)
        dt[:-1] *= np.where(ratio > 1.0, scale, 1.0)
    return np.concatenate([[0.0], np.cumsum(dt)])


def _under_mount(model: Any, mount: int, b: int) -> bool:
    """Whether body ``b`` is a robot body below the base (the base, a direct child of the
    mount ``mount``, excluded)."""
    if model.body_parentid[b] == mount:
        return False
    while b > 0:
        b = int(model.body_parentid[b])
        if b == mount:
            return True
    return False


class PlanRunner:
    """The phases of a plan run on the physics, from the arm at the first configuration.

    ``initial``: each object's marker pose (4, 4) at the start; ``video``: a callable
    ``(model, data) -> None`` called at 30 Hz of simulated time. What the run records:
    ``traj`` (time, joint commands, gripper opening per control step), ``state`` (what the
    arm and the cubes measured then: joints, fingers, TCP, cubes), ``tcp_path`` (the
    TCP's positions [m]), ``tcp_correcting`` (whether a correction ran then), ``events``,
    ``steps``, and ``collided`` (an arm link or the palm touched the table).
    """

    def __init__(
        self,
        initial: dict[int, FloatArray],
        phases: list[Phase],
        mode: str,
        scene: SceneConfig,
        video: Any = None,
    ) -> None:
        import mujoco

        self.mj, self.phases, self.mode, self.scene, self.video = mujoco, phases, mode, scene, video
        self.cubes = {
            int(m): cube_pose_from_marker(T[:3, 3], quat_from_matrix(T[:3, :3]))
            for m, T in initial.items()
        }
        model = self.model = build_model(scene, self.cubes)
        self.data = mujoco.MjData(model)
        self.ik = IKSolver(build_model(scene, {}))
        joints = arm_joints(model)
        self.arm_qpos = np.array([model.joint(j).qposadr[0] for j in joints])
        self.vmax = velocity_limits(joints)
        self.amax = (
            ACCELERATION_LIMITS if tuple(joints) == ARM_JOINTS else np.full(len(joints), 4.0)
        )
        act_of = {int(model.actuator_trnid[a, 0]): a for a in range(model.nu)}
        self.arm_act = np.array([act_of[model.joint(j).id] for j in joints])
        self.finger_act = np.array([act_of[model.joint(f).id] for f in FINGER_JOINTS])
        fingers = [model.joint("finger_left"), model.joint("finger_right")]
        self.finger_qpos = [f.qposadr[0] for f in fingers]
        self.finger_dof = [f.dofadr[0] for f in fingers]
        self.joint_paths = self._solve_plan()
        self._start()
        self.events: list[Event] = []
        self._find_geoms()
        self.steps_per_ctrl = max(1, int(round(CONTROL_DT / model.opt.timestep)))
        self.traj: list[FloatArray] = []
        self.state = RunState(sorted(self.cubes), self.model, scene.robot_xml)
        self.tcp_path: list[FloatArray] = []
        self.next_frame = 0.0
        self.collided = False
        self.correcting = False  # a correction is running (its path counted apart)
        self.tcp_correcting: list[bool] = []
        self.steps: list[StepRecord] = []

    def _solve_plan(self) -> list[JointPath]:
        """IK for every phase, from the previous solution on (the first from home, on the
        gripper branch nearer the home wrist), retimed to the joints' limits."""
        first = self.phases[0].T[0]
        if _symmetric_choice(first, self.ik.tcp_pose()[:3, :3]) is not first:
            self.ik.flipped = True
        joint_paths = []
        for ph in self.phases:
            q = self.ik.solve_path(ph.T, f"{self.mode} {ph.name}", ph.t)
            joint_paths.append((_retime(q, ph.t, self.vmax, self.amax), q))
        return joint_paths

    def solve_from(self, i: int) -> None:
        """The plan from phase ``i`` on solved again from where the arm is now."""
        for j in range(i, len(self.phases)):
            ph = self.phases[j]
            qj = self.ik.solve_path(ph.T, f"{self.mode} {ph.name}", ph.t)
            self.joint_paths[j] = (_retime(qj, ph.t, self.vmax, self.amax), qj)

    def _start(self) -> None:
        """The arm at the first configuration, the gripper as the first phase wants it."""
        model, data = self.model, self.data
        data.qpos[self.arm_qpos] = self.joint_paths[0][1][0]
        data.ctrl[self.arm_act] = self.joint_paths[0][1][0]
        data.ctrl[self.finger_act] = self.phases[0].gripper
        data.qpos[self.finger_qpos] = self.phases[0].gripper
        self.mj.mj_forward(model, data)

    def _find_geoms(self) -> None:
        """The geoms contacts and clearances are measured on."""
        model = self.model
        self.table_id = model.geom("table").id
        # Arm links and the gripper palm must not touch the table; the base stands on it and
        # the fingertips may brush it while pushing.
        mount = model.body("robot_mount").id
        self.robot_geoms = {
            g
            for g in range(model.ngeom)
            if _under_mount(model, mount, int(model.geom_bodyid[g]))
            and not model.body(model.geom_bodyid[g]).name.startswith("finger")
        }
        self.gripper_and_arm = [
            g for g in range(model.ngeom) if _under_mount(model, mount, int(model.geom_bodyid[g]))
        ]
        self.cube_geoms = {
            m: [g for g in range(model.ngeom) if model.geom_bodyid[g] == model.body(f"cube{m}").id]
            for m in self.cubes
        }

    @property
    def time(self) -> float:
        """The simulated time [s]."""
        return float(self.data.time)

    def clearance_now(self, ph: Phase) -> float:
        """Least distance [m] from the robot (and the cube it holds) to the phase's obstacles."""
        cube_geoms = self.cube_geoms
        moving = self.gripper_and_arm + (cube_geoms.get(ph.held, []) if ph.held is not None else [])
        return min(
            self.mj.mj_geomDistance(self.model, self.data, g, h, 0.1, None)
            for k in ph.obstacles
            for h in cube_geoms.get(k, [])
            for g in moving
        )

    def step_once(self, q_cmd: FloatArray, g_cmd: float) -> None:
        """One control step: the commands held for CONTROL_DT of physics, then recorded."""
        model, data = self.model, self.data
        data.ctrl[self.arm_act] = q_cmd
        data.ctrl[self.finger_act] = g_cmd
        for _ in range(self.steps_per_ctrl):
            self.mj.mj_step(model, data)
        self.traj.append(np.concatenate([[data.time], q_cmd, [2 * g_cmd]]))
        self.state.record(data, self.arm_qpos, self.finger_qpos)
        self.tcp_path.append(data.site("tcp").xpos.copy())
        self.tcp_correcting.append(self.correcting)
        if not self.collided:
            for c in data.contact[: data.ncon]:
                pair = {int(c.geom1), int(c.geom2)}
                if self.table_id in pair and pair & self.robot_geoms:
                    self.collided = True
                    self.events.append(ArmTableCollision(t=float(data.time)))
                    break
        if self.video is not None and data.time >= self.next_frame:
            self.video(model, data)
            self.next_frame += 1 / VIDEO_FPS

    def settle_at_start(self) -> None:
        """The cubes settle with the arm at the first configuration."""
        for _ in range(int(0.3 / CONTROL_DT)):
            self.step_once(self.joint_paths[0][1][0], self.phases[0].gripper)

    def come_to_rest(self) -> None:
        """Everything comes to rest with the arm at the plan's end."""
        for _ in range(int(0.5 / CONTROL_DT)):
            self.step_once(self.joint_paths[-1][1][-1], self.phases[-1].gripper)

    def run_phase(self, ph: Phase, tt: FloatArray, q: FloatArray) -> None:
        """Run phase ``ph`` along its joint path ``q`` at times ``tt``, then wait if it says."""
        self.events.append(
            PhaseStart(t=self.time, object=ph.object, phase=ph.name, generated=ph.generated)
        )
        for_reach = 0.0 if ph.lean_clears is not None else ph.leaned_deg
        if ph.clamped or ph.shortened_m or for_reach:
            self.events.append(
                ClampedToReach(
                    t=self.time,
                    step=ph.step,
                    phase=ph.name,
                    object=ph.object,
                    poses=ph.clamped,
                    moved_m=ph.clamped_m,
                    shortened_m=ph.shortened_m,
                    leaned_deg=for_reach,
                )
            )
        if ph.lean_clears is not None:
            self.events.append(
                PushLeaned(
                    t=self.time,
                    step=ph.step,
                    object=ph.object,
                    clears=ph.lean_clears,
                    leaned_deg=ph.leaned_deg,
                )
            )
        if tt[-1] > 0:
            self._follow(ph, tt, q)
        if ph.wait_for != "none":
            self._wait(ph, q)

    def _follow(self, ph: Phase, tt: FloatArray, q: FloatArray) -> None:
        """The joint path sampled at the control rate, its clearance measured."""
        grid = np.arange(0.0, tt[-1] + 1e-9, CONTROL_DT)
        q_ref = np.stack([np.interp(grid, tt, q[:, j]) for j in range(q.shape[1])], axis=1)
        # Clearance is measured where it is required (see clearance.keep_clear): with the
        # TCP farther than the phase's zones from where its motion starts and ends.
        least = np.inf
        for k, qc in enumerate(q_ref):
            self.step_once(qc, ph.gripper)
            if ph.obstacles and k % 2 == 0:  # 50 Hz: the TCP moves < 5 mm in between
                p = self.data.site("tcp").xpos
                if (
                    np.linalg.norm(p - ph.T[0, :3, 3]) >= ph.start_zone_m
                    and np.linalg.norm(p - ph.T[-1, :3, 3]) >= ph.end_zone_m
                ):
                    least = min(least, self.clearance_now(ph))
        if ph.obstacles and np.isfinite(least):
            self.events.append(
                Clearance(
                    t=self.time,
                    phase=ph.name,
                    object=ph.object,
                    least_m=round(float(least), 5),
                    planned_m=ph.planned_clearance_m,
                )
            )

    def _wait(self, ph: Phase, q: FloatArray) -> None:
        """Hold the phase's end until the fingers are still (at most 3 s)."""
        assert ph.wait_for != "none"
        data = self.data
        t0 = data.time
        stable = 0
        while data.time - t0 < 3.0:
            self.step_once(q[-1], ph.gripper)
            v = np.abs(data.qvel[self.finger_dof])
            stable = stable + 1 if np.all(v < 0.002) else 0
            if stable >= int(0.15 / CONTROL_DT):
                break
        self.events.append(
            Waited(
                t=self.time,
                wait_for=ph.wait_for,
                secure=bool(stable),
                waited_s=float(data.time - t0),
                object=ph.object,
            )
        )

    def marker_pose(self, m: int) -> FloatArray:
        """The upright marker pose of simulated cube ``m`` (what a camera would see)."""
        body = self.data.body(f"cube{m}")
        R = body.xmat.reshape(3, 3)
        axis = int(np.argmax(np.abs(R[2])))
        up = R[:, axis] * np.sign(R[2, axis])
        heading = R[:, (axis + 1) % 3]
        return transform_from_Rp(
            rot_z(float(np.arctan2(heading[1], heading[0]))), body.xpos + CUBE_HALF_M * up
        )

    def tcp_now(self) -> FloatArray:
        """The TCP's pose (4, 4) now."""
        tcp = self.data.site("tcp")
        return transform_from_Rp(tcp.xmat.reshape(3, 3), tcp.xpos)

    def others(self, obj: int) -> dict[int, FloatArray]:
        """The marker poses of the cubes other than ``obj`` now."""
        return {m: self.marker_pose(m) for m in self.cubes if m != obj}

    def run_path(
        self,
        name: str,
        path: tuple[FloatArray, FloatArray],
        gripper: float,
        obj: int | None,
        wait: Literal["none", "grasp", "release"] = "none",
    ) -> None:
        """Plan and run a correction from where the robot is now."""
        tt, TT = path
        self.from_here(TT[0])
        q = self.ik.solve_path(TT, f"{self.mode} {name}", tt)
        self.correcting = True
        try:
            phase = Phase(name, tt, TT, gripper, wait, obj)
            self.run_phase(phase, _retime(q, tt, self.vmax, self.amax), q)
        finally:
            self.correcting = False

    def from_here(self, T0: FloatArray) -> None:
        """The IK starts from the arm as it is, on the gripper branch it is on at ``T0``
        (a half turn of the wrist would swing the fingers through the cubes)."""
        self.ik.set_arm(self.data.qpos[self.arm_qpos].copy())
        self.ik.flipped = _symmetric_choice(T0, self.tcp_now()[:3, :3]) is not T0

    def reach_problem(
        self, name: str, path: tuple[FloatArray, FloatArray], ph: Phase
    ) -> str | None:
        """Why a correction of ``ph`` cannot be made, or None: its way there pulled into
        reach (in place), the part at the object reachable."""
        tt, TT = path
        trial = Phase(ph.name, tt, TT, ph.gripper, object=ph.object, step=ph.step)
        try:
            fit_to_reach([trial], self.scene.base_xyz[:2])  # type: ignore[index]
            self.from_here(trial.T[0])
            self.ik.solve_path(trial.T, f"{self.mode} {name}", tt)
        except UnreachableError as exc:
            return str(exc)
        TT[...] = trial.T
        return None

    def in_reach(self, name: str, path: tuple[FloatArray, FloatArray], ph: Phase) -> bool:
        """Whether a correction of ``ph`` can be made; an event says why not."""
        why = self.reach_problem(name, path, ph)
        if why is not None:
            self.events.append(
                CorrectionOutOfReach(t=self.time, object=ph.object, correction=name, reason=why)
            )
        return why is None

    def settle(self, seconds: float, gripper: float) -> None:
        """The arm held where it is for ``seconds``."""
        hold = self.data.qpos[self.arm_qpos].copy()
        for _ in range(int(seconds / CONTROL_DT)):
            self.step_once(hold, gripper)

    def record_step(self, k: int, at: int, end_pose: FloatArray | None = None) -> None:
        """What step ``phases[k].step`` (its last phase ``k``) ran and how near the TCP came
        to where the plan ends it (``end_pose``, default the end of phase ``k``): the
        closest in the 0.5 s after its commands end (the arm's servos lag a moving command
        by millimetres)."""
        phases = self.phases
        ph = phases[k]
        assert ph.step is not None
        own = [p for p in phases if p.step == ph.step]
        runs = [p for p in own if p.motion is not None]
        errors = [p.generated_end_error_m for p in runs if p.generated_end_error_m is not None]
        window = np.array(self.tcp_path[at : at + int(0.5 / CONTROL_DT) + 1])
        target = (ph.T[-1] if end_pose is None else end_pose)[:3, 3]
        end = float(np.min(np.linalg.norm(window - target, axis=1)))
        self.steps.append(
            StepRecord(
                step=ph.step,
                what=ph.what,
                motion=", ".join(dict.fromkeys(p.motion for p in runs if p.motion)) or None,
                motion_note="; ".join(p.motion_note for p in runs if p.motion_note) or None,
                generated_end_error_m=round(max(errors), 5) if errors else None,
                end_error_m=round(end, 5),
                reached=end <= STEP_TOL_M,
            )
        )
