"""Reproduce a demonstration on the simulated arm: closed-loop execution and success checks.

The planning is :mod:`handlfd.simulation.plan` (phases of a task program, fitted to the
arm's reach), its TCP paths :mod:`handlfd.simulation.paths`, the physics and the control
loop :mod:`handlfd.simulation.runner`, the corrections of what the cubes show went wrong
(pushes, grasps) :mod:`handlfd.simulation.corrections`, what a run leaves
:mod:`handlfd.simulation.result` (its events :mod:`handlfd.simulation.events`); this
module runs the phases in turn and checks the result.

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
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import matrix_from_quat, transform_from_pq
from handlfd.simulation.clearance import CLEARANCE_M
from handlfd.simulation.corrections import (
    GRASP_MAX_OFFSET_M,
    GRASP_MIN_OPENING_M,
    MAX_CORRECTIONS,
    PUSH_TOL_M,
    correct_push,
    replan_push,
    retry_grasp,
)
from handlfd.simulation.events import DroppedOffTable, RobotBase
from handlfd.simulation.paths import _p2p, _transit  # noqa: F401  (tests import _p2p here)
from handlfd.simulation.plan import (
    Demonstrated,
    MotionSource,
    Phase,
    _placed,
    _plan_with,
    plan_program,
    plan_replay,
)
from handlfd.simulation.result import (
    ExecutionResult,
    _at_rest,
    execution_schema,
    write_execution,
)
from handlfd.simulation.runner import CONTROL_DT, STEP_TOL_M, PlanRunner
from handlfd.simulation.scene import CUBE_HALF_M, SceneConfig
from handlfd.skills.program import Program

FloatArray = NDArray[np.float64]


SUCCESS_TOL_M = 0.02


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
    scene = _placed(scene or SceneConfig(), phases, initial)
    wall0 = time.perf_counter()
    run = PlanRunner(initial, phases, mode, scene, video)
    run.settle_at_start()
    _run_phases(run)
    return _checked(run, expected, wall0)


def _run_phases(run: PlanRunner) -> None:
    """Every phase of the plan in turn, corrected where the cubes show it went wrong, then
    everything at rest and each program step recorded."""
    phases = run.phases
    # (last phase of a step, tcp_path index at its end, where the plan goes on from it)
    step_ends: list[tuple[int, int, FloatArray | None]] = []
    i = 0
    while i < len(phases):
        there = None
        replanned = phases[i].found is not None and replan_push(run, i)
        ph, (tt, q) = phases[i], run.joint_paths[i]
        run.run_phase(ph, tt, q)
        corrected = False
        if ph.goal is not None and ph.name == "push":
            corrected = correct_push(run, ph) or replanned
        elif ph.goal is not None and ph.wait_for == "grasp":
            corrected = retry_grasp(run, ph)
        if corrected and i + 1 < len(phases):
            # Back onto the plan: to where the next phase starts, then the rest of the plan
            # solved again from there (the robot is not where the plan left it).
            here, there = run.tcp_now(), phases[i + 1].T[0]
            cubes_now = {m: run.marker_pose(m) for m in run.cubes}
            holding = ph.wait_for == "grasp"
            skip = {ph.object} if holding else set()
            back = _transit(here, there, cubes_now, skip, holding=holding)  # round, not through
            run.run_path("back to the plan", back, ph.gripper, ph.object)
            run.from_here(phases[i + 1].T[0])
            run.solve_from(i + 1)
        if ph.step is not None and (i + 1 == len(phases) or phases[i + 1].step != ph.step):
            # A corrected step ends back on the plan: where the next phase starts (a push
            # planned again on a cube found elsewhere ends elsewhere than the plan's).
            step_ends.append((i, len(run.tcp_path) - 1, there))
        i += 1
    run.come_to_rest()
    for k, at, end in step_ends:
        run.record_step(k, at, end)


def _checked(run: PlanRunner, expected: dict[int, FloatArray], wall0: float) -> ExecutionResult:
    """The run's result: where every object ended against ``expected``, its path, whether
    it succeeded (``wall0``: when it started, by :func:`time.perf_counter`)."""
    data, events, scene = run.data, run.events, run.scene
    objects: dict[str, dict[str, Any]] = {}
    success = not run.collided and all(st.reached for st in run.steps)
    for marker in run.cubes:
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
            events.append(DroppedOffTable(t=float(data.time), object=marker))
            success = False
    tcp = np.array(run.tcp_path)
    pieces = np.linalg.norm(np.diff(tcp, axis=0), axis=1) if len(tcp) > 1 else np.zeros(0)
    path_length = float(np.sum(pieces))
    correction_path = float(np.sum(pieces[np.array(run.tcp_correcting[1:], dtype=bool)]))
    base = RobotBase(
        t=0.0,
        base_xyz=tuple(scene.base_xyz or ()),
        base_yaw_deg=float(np.degrees(scene.base_yaw)),
    )
    events.insert(0, base)
    return ExecutionResult(
        mode=run.mode,
        success=success,
        objects=objects,
        path_length_m=path_length,
        correction_path_m=correction_path,
        sim_time_s=float(data.time),
        wall_time_s=time.perf_counter() - wall0,
        events=events,
        joint_trajectory=np.array(run.traj),
        steps=run.steps,
        state=run.state.arrays(),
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
    at_rest = _at_rest(demo.p_ref_obj[-1])
    expected = {int(m): at_rest[k] for k, m in enumerate(demo.object_ids)}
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
    "CONTROL_DT",
    "GRASP_MAX_OFFSET_M",
    "GRASP_MIN_OPENING_M",
    "MAX_CORRECTIONS",
    "PUSH_TOL_M",
    "STEP_TOL_M",
    "SUCCESS_TOL_M",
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
