"""Reproduce a demonstration on the simulated arm: closed-loop execution and success checks.

The planning is :mod:`handlfd.simulation.plan` (phases of a task program, fitted to the
arm's reach), its TCP paths :mod:`handlfd.simulation.paths`, what a run leaves
:mod:`handlfd.simulation.result`; this module runs the phases on the physics and corrects
what the cubes show went wrong (pushes, grasps).

Two modes (thesis 4.4.1):

- ``replay``: the TCP follows the demonstrated trajectory through IK; the
  gripper follows the open/closed state of the hand.
- ``segmented``: per segment, ``move_to`` / ``move_with`` become straight
  point-to-point motions, the gripper closes at the end of ``pick_up`` and the
  robot waits until the grasp is secure, opens at the end of ``place`` /
  ``stack`` and waits until it is open; approaches, ``push`` and ``locate``
  follow the demonstrated path.

Both run on MuJoCo physics: position-controlled joints (gravity compensated)
track a joint trajectory retimed to the iiwa's velocity limits; cubes are
free bodies held only by friction.
"""

from __future__ import annotations

import time
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import (
    invert_transform,
    matrix_from_quat,
    quat_from_matrix,
    rot_z,
    transform_from_pq,
    transform_from_Rp,
)
from handlfd.simulation.clearance import CLEARANCE_M
from handlfd.simulation.ik import IKSolver, UnreachableError
from handlfd.simulation.paths import (
    CLOSED_M,
    OPEN_M,
    PRE_GRASP_M,
    PUSH_SHORT_RUN_UP_M,
    _chain,
    _lifted,
    _p2p,
    _p2p_speed,
    _symmetric_choice,
    _transit,
    push_blocked,
    push_path,
)
from handlfd.simulation.plan import (
    Demonstrated,
    MotionSource,
    Phase,
    _placed,
    _plan_with,
    fit_to_reach,
    plan_program,
    plan_replay,
)
from handlfd.simulation.result import (
    ExecutionResult,
    _at_rest,
    execution_schema,
    write_execution,
)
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
from handlfd.skills.program import Program

FloatArray = NDArray[np.float64]


CONTROL_DT = 0.01


SUCCESS_TOL_M = 0.02


#: A push that leaves its cube farther than this [m] from where the task wants it is pushed
#: again; a grasp whose fingers close to less than GRASP_MIN_OPENING_M apart (on nothing) or
#: off the cube's centre by more than GRASP_MAX_OFFSET_M is made again; MAX_CORRECTIONS each.
PUSH_TOL_M = 0.006  # 6 mm: a cube pushed on its corner falls up to 1 cm short


STEP_TOL_M = 0.01


GRASP_MIN_OPENING_M = 0.02


GRASP_MAX_OFFSET_M = 0.02


MAX_CORRECTIONS = 2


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


def execute(
    initial: dict[int, FloatArray],
    phases: list[Phase],
    *,
    mode: str,
    expected: dict[int, FloatArray],
    scene: SceneConfig | None = None,
    video: Any = None,
) -> ExecutionResult:
    """Run the plan on physics and check the result.

    ``initial``: each object's marker pose (4, 4) at the start; ``expected``:
    where each object's marker should end [m]. ``video``: a callable
    ``(model, data) -> None`` called at 30 Hz of simulated time (the renderer).
    """
    import mujoco

    scene = _placed(scene or SceneConfig(), phases, initial)
    wall0 = time.perf_counter()
    cubes = {
        int(m): cube_pose_from_marker(T[:3, 3], quat_from_matrix(T[:3, :3]))
        for m, T in initial.items()
    }
    model = build_model(scene, cubes)
    data = mujoco.MjData(model)
    ik_model = build_model(scene, {})
    ik = IKSolver(ik_model)
    joints = arm_joints(model)
    arm_qpos = np.array([model.joint(j).qposadr[0] for j in joints])
    vmax = velocity_limits(joints)
    amax = ACCELERATION_LIMITS if tuple(joints) == ARM_JOINTS else np.full(len(joints), 4.0)
    act_of = {int(model.actuator_trnid[a, 0]): a for a in range(model.nu)}
    arm_act = np.array([act_of[model.joint(j).id] for j in joints])
    finger_act = np.array([act_of[model.joint(f).id] for f in FINGER_JOINTS])
    finger_qpos = [model.joint("finger_left").qposadr[0], model.joint("finger_right").qposadr[0]]
    finger_dof = [model.joint("finger_left").dofadr[0], model.joint("finger_right").dofadr[0]]

    # IK for every phase, from the previous solution on (the first from home,
    # on the gripper branch nearer the home wrist).
    first = phases[0].T[0]
    if _symmetric_choice(first, ik.tcp_pose()[:3, :3]) is not first:
        ik.flipped = True
    joint_paths = []
    for ph in phases:
        q = ik.solve_path(ph.T, f"{mode} {ph.name}", ph.t)
        joint_paths.append((_retime(q, ph.t, vmax, amax), q))
    # Start at the first configuration, settle the cubes.
    data.qpos[arm_qpos] = joint_paths[0][1][0]
    data.ctrl[arm_act] = joint_paths[0][1][0]
    data.ctrl[finger_act] = phases[0].gripper
    data.qpos[finger_qpos] = phases[0].gripper
    mujoco.mj_forward(model, data)
    events: list[dict[str, Any]] = []
    table_id = model.geom("table").id
    # Arm links and the gripper palm must not touch the table; the base stands on it and
    # the fingertips may brush it while pushing.
    mount = model.body("robot_mount").id

    def under_mount(b: int) -> bool:
        """A robot body below the base (the base, a direct child of the mount, excluded)."""
        if model.body_parentid[b] == mount:
            return False
        while b > 0:
            b = int(model.body_parentid[b])
            if b == mount:
                return True
        return False

    robot_geoms = {
        g
        for g in range(model.ngeom)
        if under_mount(int(model.geom_bodyid[g]))
        and not model.body(model.geom_bodyid[g]).name.startswith("finger")
    }
    gripper_and_arm = [g for g in range(model.ngeom) if under_mount(int(model.geom_bodyid[g]))]
    cube_geoms = {
        m: [g for g in range(model.ngeom) if model.geom_bodyid[g] == model.body(f"cube{m}").id]
        for m in cubes
    }

    def clearance_now(ph: Phase) -> float:
        """Least distance [m] from the robot (and the cube it holds) to the phase's obstacles."""
        moving = gripper_and_arm + (cube_geoms.get(ph.held, []) if ph.held is not None else [])
        return min(
            mujoco.mj_geomDistance(model, data, g, h, 0.1, None)
            for k in ph.obstacles
            for h in cube_geoms.get(k, [])
            for g in moving
        )

    steps_per_ctrl = max(1, int(round(CONTROL_DT / model.opt.timestep)))
    traj: list[FloatArray] = []
    tcp_path: list[FloatArray] = []
    next_frame = 0.0
    collided = False
    correcting = False  # a correction is running (its path counted apart)
    tcp_correcting: list[bool] = []

    def step_once(q_cmd: FloatArray, g_cmd: float) -> None:
        nonlocal next_frame, collided
        data.ctrl[arm_act] = q_cmd
        data.ctrl[finger_act] = g_cmd
        for _ in range(steps_per_ctrl):
            mujoco.mj_step(model, data)
        traj.append(np.concatenate([[data.time], q_cmd, [2 * g_cmd]]))
        tcp_path.append(data.site("tcp").xpos.copy())
        tcp_correcting.append(correcting)
        if not collided:
            for c in data.contact[: data.ncon]:
                pair = {int(c.geom1), int(c.geom2)}
                if table_id in pair and pair & robot_geoms:
                    collided = True
                    events.append({"t": float(data.time), "event": "arm-table collision"})
                    break
        if video is not None and data.time >= next_frame:
            video(model, data)
            next_frame += 1 / 30

    for _ in range(int(0.3 / CONTROL_DT)):  # settle
        step_once(joint_paths[0][1][0], phases[0].gripper)

    def run_phase(ph: Phase, tt: FloatArray, q: FloatArray) -> None:
        start = {"t": float(data.time), "event": f"start {ph.name}", "object": ph.object}
        if ph.generated is not None:
            start["generated"] = ph.generated
        events.append(start)
        if ph.clamped or ph.shortened_m:
            events.append(
                {
                    "t": float(data.time),
                    "event": "clamped to reach",
                    "step": ph.step,
                    "phase": ph.name,
                    "object": ph.object,
                    "poses": ph.clamped,
                    "moved_m": ph.clamped_m,
                    "shortened_m": ph.shortened_m,
                }
            )
        if tt[-1] > 0:
            grid = np.arange(0.0, tt[-1] + 1e-9, CONTROL_DT)
            q_ref = np.stack([np.interp(grid, tt, q[:, j]) for j in range(q.shape[1])], axis=1)
            # Clearance is measured where it is required (see clearance.keep_clear): with the
            # TCP farther than the phase's zones from where its motion starts and ends.
            least = np.inf
            for k, qc in enumerate(q_ref):
                step_once(qc, ph.gripper)
                if ph.obstacles and k % 2 == 0:  # 50 Hz: the TCP moves < 5 mm in between
                    p = data.site("tcp").xpos
                    if (
                        np.linalg.norm(p - ph.T[0, :3, 3]) >= ph.start_zone_m
                        and np.linalg.norm(p - ph.T[-1, :3, 3]) >= ph.end_zone_m
                    ):
                        least = min(least, clearance_now(ph))
            if ph.obstacles and np.isfinite(least):
                events.append(
                    {
                        "t": float(data.time),
                        "event": "clearance",
                        "phase": ph.name,
                        "object": ph.object,
                        "least_m": round(float(least), 5),
                        "planned_m": ph.planned_clearance_m,
                    }
                )
        if ph.wait_for != "none":
            t0 = data.time
            stable = 0
            while data.time - t0 < 3.0:
                step_once(q[-1], ph.gripper)
                v = np.abs(data.qvel[finger_dof])
                stable = stable + 1 if np.all(v < 0.002) else 0
                if stable >= int(0.15 / CONTROL_DT):
                    break
            events.append(
                {
                    "t": float(data.time),
                    "event": f"{ph.wait_for} secure" if stable else f"{ph.wait_for} timeout",
                    "waited_s": float(data.time - t0),
                    "object": ph.object,
                }
            )

    def marker_pose(m: int) -> FloatArray:
        """The upright marker pose of simulated cube ``m`` (what a camera would see)."""
        body = data.body(f"cube{m}")
        R = body.xmat.reshape(3, 3)
        axis = int(np.argmax(np.abs(R[2])))
        up = R[:, axis] * np.sign(R[2, axis])
        heading = R[:, (axis + 1) % 3]
        return transform_from_Rp(
            rot_z(float(np.arctan2(heading[1], heading[0]))), body.xpos + CUBE_HALF_M * up
        )

    def tcp_now() -> FloatArray:
        return transform_from_Rp(data.site("tcp").xmat.reshape(3, 3), data.site("tcp").xpos)

    def run_path(
        name: str,
        path: tuple[FloatArray, FloatArray],
        gripper: float,
        obj: int | None,
        wait: Literal["none", "grasp", "release"] = "none",
    ) -> None:
        """Plan and run a correction from where the robot is now."""
        nonlocal correcting
        tt, TT = path
        from_here(TT[0])
        q = ik.solve_path(TT, f"{mode} {name}", tt)
        correcting = True
        try:
            run_phase(Phase(name, tt, TT, gripper, wait, obj), _retime(q, tt, vmax, amax), q)
        finally:
            correcting = False

    def from_here(T0: FloatArray) -> None:
        """The IK starts from the arm as it is, on the gripper branch it is on at ``T0``
        (a half turn of the wrist would swing the fingers through the cubes)."""
        ik.set_arm(data.qpos[arm_qpos].copy())
        ik.flipped = _symmetric_choice(T0, tcp_now()[:3, :3]) is not T0

    def reach_problem(name: str, path: tuple[FloatArray, FloatArray], ph: Phase) -> str | None:
        """Why a correction of ``ph`` cannot be made, or None: its way there pulled into
        reach (in place), the part at the object reachable."""
        tt, TT = path
        trial = Phase(ph.name, tt, TT, ph.gripper, object=ph.object, step=ph.step)
        try:
            fit_to_reach([trial], scene.base_xyz[:2])  # type: ignore[index]
            from_here(trial.T[0])
            ik.solve_path(trial.T, f"{mode} {name}", tt)
        except UnreachableError as exc:
            return str(exc)
        TT[...] = trial.T
        return None

    def in_reach(name: str, path: tuple[FloatArray, FloatArray], ph: Phase) -> bool:
        """Whether a correction of ``ph`` can be made; an event says why not."""
        why = reach_problem(name, path, ph)
        if why is not None:
            note("correction out of reach", ph.object, correction=name, reason=why)
        return why is None

    def settle(seconds: float, gripper: float) -> None:
        hold = data.qpos[arm_qpos].copy()
        for _ in range(int(seconds / CONTROL_DT)):
            step_once(hold, gripper)

    def others(obj: int) -> dict[int, FloatArray]:
        return {m: marker_pose(m) for m in cubes if m != obj}

    def note(event: str, obj: int | None, **fields: Any) -> None:
        events.append({"t": float(data.time), "event": event, "object": obj, **fields})

    def correct_push(ph: Phase) -> bool:
        """A push that left its cube more than PUSH_TOL_M off is pushed again."""
        assert ph.goal is not None and ph.object is not None
        settle(0.3, ph.gripper)
        corrections = 0
        for attempt in range(1, MAX_CORRECTIONS + 1):
            now = marker_pose(ph.object)
            error = float(np.linalg.norm(now[:2, 3] - ph.goal[:2, 3]))
            path = push_path(tcp_now(), now, ph.goal, others(ph.object), ph.object)
            if error <= PUSH_TOL_M or path is None:
                break
            name = f"corrective push {attempt}"
            blocked = push_blocked(path[1], others(ph.object))
            why = None if blocked is not None else reach_problem(name, path, ph)
            if blocked is not None or why is not None:
                # A short run-up instead of 4 cm (a cube, or the arm's reach, behind it).
                short = push_path(
                    tcp_now(), now, ph.goal, others(ph.object), ph.object, PUSH_SHORT_RUN_UP_M
                )
                if (
                    short is not None
                    and push_blocked(short[1], others(ph.object)) is None
                    and reach_problem(name, short, ph) is None
                ):
                    path, blocked, why = short, None, None
            if blocked is not None:
                note(
                    "correction blocked",
                    ph.object,
                    correction=name,
                    reason=f"it would touch cube {blocked[0]}"
                    if blocked[1] <= 0
                    else f"it would pass {1000 * blocked[1]:.0f} mm from cube {blocked[0]}",
                    error_m=round(error, 5),
                )
                break
            if why is not None:
                note("correction out of reach", ph.object, correction=name, reason=why)
                break
            note("corrective push", ph.object, attempt=attempt, error_m=round(error, 5))
            run_path(name, path, ph.gripper, ph.object)
            settle(0.3, ph.gripper)
            corrections += 1
        error = float(np.linalg.norm(marker_pose(ph.object)[:2, 3] - ph.goal[:2, 3]))
        note("push result", ph.object, error_m=round(error, 5), corrections=corrections)
        return corrections > 0

    def grasp_missed(ph: Phase) -> str | None:
        """Why the grasp just made does not hold its cube, or None."""
        assert ph.object is not None
        opening = float(np.sum(data.qpos[finger_qpos]))
        if opening < GRASP_MIN_OPENING_M:
            return f"the fingers closed on nothing ({1000 * opening:.0f} mm apart)"
        off = float(np.linalg.norm(data.body(f"cube{ph.object}").xpos[:2] - tcp_now()[:2, 3]))
        if off > GRASP_MAX_OFFSET_M:
            return f"the cube is {1000 * off:.0f} mm off the fingers' centre"
        return None

    def retry_grasp(ph: Phase) -> bool:
        """A grasp that does not hold is made again on the cube where it is now."""
        assert ph.goal is not None and ph.object is not None
        in_cube = invert_transform(ph.goal) @ ph.T[-1]  # the grasp in the cube's frame
        retries = 0
        for attempt in range(1, MAX_CORRECTIONS + 1):
            why = grasp_missed(ph)
            if why is None:
                break
            here = tcp_now()
            up = _lifted(here, PRE_GRASP_M)
            grasp = marker_pose(ph.object) @ in_cube
            above = _lifted(grasp, PRE_GRASP_M)
            approach = _chain(
                _p2p(here, up, 0.6),
                _transit(up, above, others(ph.object), {ph.object}, holding=False),
                _p2p(above, grasp, _p2p_speed(above, grasp, speed=0.08)),
            )
            if not in_reach("regrasp approach", approach, ph):
                break
            note("grasp retry", ph.object, attempt=attempt, reason=why)
            run_path("regrasp open", (np.zeros(1), tcp_now()[None]), OPEN_M, ph.object, "release")
            run_path("regrasp approach", approach, OPEN_M, ph.object)
            run_path("regrasp", (np.zeros(1), grasp[None]), CLOSED_M, ph.object, "grasp")
            retries += 1
        return retries > 0

    steps: list[dict[str, Any]] = []
    step_ends: list[tuple[int, int]] = []  # (last phase of a step, tcp_path index at its end)

    def record_step(k: int, at: int) -> None:
        """What step ``phases[k].step`` (its last phase ``k``) ran and how near the TCP came
        to where the plan ends it: the closest in the 0.5 s after its commands end (the arm's
        servos lag a moving command by millimetres)."""
        ph = phases[k]
        own = [p for p in phases if p.step == ph.step]
        runs = [p for p in own if p.motion is not None]
        errors = [p.generated_end_error_m for p in runs if p.generated_end_error_m is not None]
        window = np.array(tcp_path[at : at + int(0.5 / CONTROL_DT) + 1])
        end = float(np.min(np.linalg.norm(window - ph.T[-1, :3, 3], axis=1)))
        steps.append(
            {
                "step": ph.step,
                "what": ph.what,
                "motion": ", ".join(dict.fromkeys(p.motion for p in runs if p.motion)) or None,
                "motion_note": "; ".join(p.motion_note for p in runs if p.motion_note) or None,
                "generated_end_error_m": round(max(errors), 5) if errors else None,
                "end_error_m": round(end, 5),
                "reached": end <= STEP_TOL_M,
            }
        )

    i = 0
    while i < len(phases):
        ph, (tt, q) = phases[i], joint_paths[i]
        run_phase(ph, tt, q)
        corrected = False
        if ph.goal is not None and ph.name == "push":
            corrected = correct_push(ph)
        elif ph.goal is not None and ph.wait_for == "grasp":
            corrected = retry_grasp(ph)
        if corrected and i + 1 < len(phases):
            # Back onto the plan: to where the next phase starts, then the rest of the plan
            # solved again from there (the robot is not where the plan left it).
            here, there = tcp_now(), phases[i + 1].T[0]
            cubes_now = {m: marker_pose(m) for m in cubes}
            holding = ph.wait_for == "grasp"
            skip = {ph.object} if holding else set()
            back = _transit(here, there, cubes_now, skip, holding=holding)  # round, not through
            run_path("back to the plan", back, ph.gripper, ph.object)
            from_here(phases[i + 1].T[0])
            for j in range(i + 1, len(phases)):
                qj = ik.solve_path(phases[j].T, f"{mode} {phases[j].name}", phases[j].t)
                joint_paths[j] = (_retime(qj, phases[j].t, vmax, amax), qj)
        if ph.step is not None and (i + 1 == len(phases) or phases[i + 1].step != ph.step):
            step_ends.append((i, len(tcp_path) - 1))
        i += 1
    for _ in range(int(0.5 / CONTROL_DT)):  # let everything come to rest
        step_once(joint_paths[-1][1][-1], phases[-1].gripper)
    for k, at in step_ends:
        record_step(k, at)

    # -- checks -----------------------------------------------------------------
    objects: dict[str, dict[str, Any]] = {}
    success = not collided and all(st["reached"] for st in steps)
    for marker in cubes:
        body = data.body(f"cube{marker}")
        R = body.xmat.reshape(3, 3)
        up = R[:, int(np.argmax(np.abs(R[2])))] * np.sign(R[2, int(np.argmax(np.abs(R[2])))])
        final_marker = body.xpos + CUBE_HALF_M * up
        exp = np.asarray(expected[marker])
        err = float(np.linalg.norm(final_marker - exp))
        objects[str(marker)] = {
            "final_position": final_marker.round(5).tolist(),
            "expected_position": np.round(exp, 5).tolist(),
            "error_m": err,
        }
        if not err <= SUCCESS_TOL_M:
            success = False
        if body.xpos[2] < -0.01:
            events.append(
                {"t": float(data.time), "event": "dropped off the table", "object": marker}
            )
            success = False
    tcp = np.array(tcp_path)
    pieces = np.linalg.norm(np.diff(tcp, axis=0), axis=1) if len(tcp) > 1 else np.zeros(0)
    path_length = float(np.sum(pieces))
    correction_path = float(np.sum(pieces[np.array(tcp_correcting[1:], dtype=bool)]))
    events.insert(
        0,
        {
            "t": 0.0,
            "event": "robot base",
            "base_xyz": list(scene.base_xyz or ()),
            "base_yaw_deg": float(np.degrees(scene.base_yaw)),
        },
    )
    return ExecutionResult(
        mode=mode,
        success=success,
        objects=objects,
        path_length_m=path_length,
        correction_path_m=correction_path,
        sim_time_s=float(data.time),
        wall_time_s=time.perf_counter() - wall0,
        events=events,
        joint_trajectory=np.array(traj),
        steps=steps,
    )


def _initial_from_demonstration(demo: Demonstrated) -> dict[int, FloatArray]:
    out = {}
    for k, m in enumerate(demo.object_ids):
        if np.all(np.isfinite(demo.p_ref_obj[0, k])):
            out[int(m)] = transform_from_pq(demo.p_ref_obj[0, k], demo.q_ref_obj[0, k])
    return out


def simulate_demonstration(
    demo: Demonstrated,
    program: Program | None,
    *,
    motions: MotionSource | None = None,
    motion_name: str = "planner",
    scene: SceneConfig | None = None,
    video: Any = None,
) -> ExecutionResult:
    """A demonstration reproduced on the simulated arm: its task ``program`` (segmented
    execution, ``motions`` for its travels) or, with None, the demonstrated TCP path
    (replay).

    Success means every object ends within 2 cm of where the demonstration left it (at the
    nearest height a cube rests at: :func:`_at_rest`).
    """
    expected = {int(m): _at_rest(demo.p_ref_obj[-1, k]) for k, m in enumerate(demo.object_ids)}
    if program is None:
        return execute(
            _initial_from_demonstration(demo),
            plan_replay(demo),
            mode="replay",
            expected=expected,
            scene=scene,
            video=video,
        )
    phases, scene = _plan_with(program, motions, scene, CLEARANCE_M, motion_name)
    return execute(
        program.objects,
        phases,
        mode="segmented" if motions is None else f"segmented ({motion_name} motions)",
        expected=expected,
        scene=scene,
        video=video,
    )


def simulate_program(
    program: Program,
    *,
    scene: SceneConfig | None = None,
    video: Any = None,
    motions: MotionSource | None = None,
    motion_name: str = "planner",
    clearance_m: float | None = CLEARANCE_M,
) -> ExecutionResult:
    """Execute a task program; success: every object within 2 cm of where the program leaves it.

    ``motions``: generated motions for the travels (see :func:`plan_program`), named
    ``motion_name`` in the result's mode.
    """
    expected = {k: T[:3, 3] for k, T in program.final_poses().items()}
    phases, scene = _plan_with(program, motions, scene, clearance_m, motion_name)
    return execute(
        program.objects,
        phases,
        mode="program" if motions is None else f"program ({motion_name} motions)",
        expected=expected,
        scene=scene,
        video=video,
    )


__all__ = [
    "ExecutionResult",
    "MotionSource",
    "Phase",
    "execute",
    "execution_schema",
    "matrix_from_quat",
    "plan_program",
    "plan_replay",
    "simulate_demonstration",
    "simulate_program",
    "write_execution",
]
