"""Corrections of what the simulated cubes show went wrong: a push that left its cube off
its target is pushed again (or, where no push can be made, the cube is picked up and set
down on its target), a grasp that does not hold is made again."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from handlfd.geometry import invert_transform, wrap_quarter_turn, yaw_from_matrix
from handlfd.simulation.events import (
    CorrectionBlocked,
    CorrectionOutOfReach,
    CorrectivePlace,
    CorrectivePush,
    GraspRetry,
    PushReplanned,
    PushResult,
)
from handlfd.simulation.paths import (
    CLOSED_M,
    OPEN_M,
    PRE_GRASP_M,
    PRE_PLACE_M,
    PUSH_SHORT_RUN_UP_M,
    RELEASE_ABOVE_M,
    _chain,
    _lifted,
    _p2p,
    _p2p_speed,
    _transit,
    face_heading,
    footprint_gap,
    grasp_in_cube,
    push_blocked,
    push_path,
    push_run_up_m,
)
from handlfd.simulation.plan import Phase
from handlfd.simulation.reach import CLEAR_LEANS_DEG, leaned_push
from handlfd.simulation.scene import CUBE_HALF_M, pulled_into_reach, reach_margins

if TYPE_CHECKING:
    from handlfd.simulation.runner import PlanRunner

FloatArray = NDArray[np.float64]


#: A push that leaves its cube farther than this [m] from where the task wants it is pushed
#: again; a grasp whose fingers close to less than GRASP_MIN_OPENING_M apart (on nothing) or
#: off the cube's centre by more than GRASP_MAX_OFFSET_M is made again; MAX_CORRECTIONS each.
PUSH_TOL_M = 0.006  # 6 mm: a cube pushed on its corner falls up to 1 cm short


GRASP_MIN_OPENING_M = 0.02


GRASP_MAX_OFFSET_M = 0.02


MAX_CORRECTIONS = 2

#: A push is planned again on the cubes as they are seen before it starts when its cube is
#: farther than this [m], or turned more than REPLAN_PUSH_DEG, from where the plan left it
#: (a push before it, or a neighbour's, left it off within PUSH_TOL_M). Planned again also
#: for a neighbour within 10 cm of the push's way more than 2 mm off, pushes within 1 cm
#: fell from 142 to 141 of 143 (benchmarks/bench_unseen.py --seed 780000: one re-planned
#: push 12 mm off) and none was better.
REPLAN_PUSH_M = 0.002
REPLAN_PUSH_DEG = 3.0


def _blocked_reason(blocked: tuple[int, float]) -> str:
    """Why a push path that passes ``blocked[1]`` [m] from cube ``blocked[0]`` is not run."""
    if blocked[1] <= 0:
        return f"it would touch cube {blocked[0]}"
    return f"it would pass {1000 * blocked[1]:.0f} mm from cube {blocked[0]}"


class _Push(NamedTuple):
    """A push chosen by :func:`_push_to_make`: its path (None: nothing to push), why it
    cannot be made (the cube it would pass, the arm's reach; both None when it can), how
    much of its run-up was cut for the reach [m], its poses pulled into reach (how
    many, by up to [m]), and how far its fingers lean towards the robot base for the reach
    [deg], or towards the cube ``clears`` whose top the palm would clip upright."""

    path: tuple[FloatArray, FloatArray] | None
    blocked: tuple[int, float] | None = None
    why: str | None = None
    shortened_m: float = 0.0
    clamped: int = 0
    clamped_m: float = 0.0
    leaned_deg: float = 0.0
    clears: int | None = None


def _push_to_make(
    run: PlanRunner,
    name: str,
    ph: Phase,
    start: FloatArray,
    now: FloatArray,
    cubes: dict[int, FloatArray],
    clear_lean: bool = False,
) -> _Push:
    """The push of ``ph.object`` from its marker pose ``now`` onto ``ph.goal``, from TCP
    pose ``start``, among ``cubes`` (marker poses): with its 4 cm run-up, or a short one
    where another cube, or the arm's reach, is behind the cube; with ``clear_lean``, where
    the palm would clip a stack beside it either way, the fingers leaned towards the stack
    (as a planned push: :func:`~handlfd.simulation.reach.push_fitted`); where none can be
    made, the 4 cm one with its reasons."""
    assert ph.goal is not None and ph.object is not None
    others = {m: T for m, T in cubes.items() if m != ph.object}

    def reached(path: tuple[FloatArray, FloatArray]) -> tuple[str | None, int, float]:
        planned = path[1][:, :3, 3].copy()
        why = run.reach_problem(name, path, ph)  # pulls the way there into reach, in place
        moved = np.linalg.norm(path[1][:, :3, 3] - planned, axis=1)
        return why, int(np.sum(moved > 1e-9)), float(moved.max(initial=0.0))

    path = push_path(start, now, ph.goal, cubes, ph.object)
    if path is None:
        return _Push(None)
    run_up_m = push_run_up_m(path[1], now, ph.goal)
    blocked = push_blocked(path[1], others)
    why, n, moved_m = (None, 0, 0.0) if blocked is not None else reached(path)
    if blocked is None and why is None:
        return _Push(path, clamped=n, clamped_m=moved_m)
    short = push_path(start, now, ph.goal, cubes, ph.object, PUSH_SHORT_RUN_UP_M)
    short_blocked = push_blocked(short[1], others) if short is not None else None
    if short is not None and short_blocked is None:
        cut = 0.0 if blocked is not None else run_up_m - push_run_up_m(short[1], now, ph.goal)
        short_why, n, moved_m = reached(short)
        if short_why is None:
            return _Push(short, shortened_m=max(cut, 0.0), clamped=n, clamped_m=moved_m)

    def leaned(towards: FloatArray, leans: tuple[float, ...] | None = None) -> _Push | None:
        """The least lean of ``leans`` towards the point ``towards`` that is clear and
        reached (:func:`leaned_push`), with the poses the reach pulled in; None: none is."""
        pulled: list[tuple[int, float]] = []  # of the last one tried

        def fits(p: tuple[FloatArray, FloatArray]) -> bool:
            leaned_why, n, moved_m = reached(p)
            pulled.append((n, moved_m))
            return leaned_why is None

        found = leaned_push(start, now, ph.goal, cubes, ph.object, towards, run_up_m, fits, leans)
        if found is None:
            return None
        (lean_path, deg), (n, moved_m) = found, pulled[-1]
        return _Push(lean_path, clamped=n, clamped_m=moved_m, leaned_deg=deg)

    if blocked is not None and clear_lean:
        hit = short_blocked or blocked  # the short run-up's blocker, else the 4 cm one's
        clear = leaned(others[hit[0]][:2, 3], CLEAR_LEANS_DEG)
        if clear is not None:
            return clear._replace(clears=hit[0])
    if blocked is None:
        # Out of reach upright (the arm's inner reach, near its base): the fingers leaned
        # towards the base, the least that reaches (its 4 cm run-up first).
        inner = leaned(run.scene.base_xyz[:2])  # type: ignore[index]
        if inner is not None:
            cut = run_up_m - push_run_up_m(inner.path[1], now, ph.goal)  # type: ignore[index]
            return inner._replace(shortened_m=max(cut, 0.0))
    return _Push(path, blocked, why)


def replan_push(run: PlanRunner, i: int) -> bool:
    """Push phase ``i`` planned again on the cubes as they are seen now, when its cube is
    not where the plan left it (the rest of the plan solved again from it); True when it was.
    The plan as it was when the new path has nothing to push, is blocked or out of reach."""
    ph = run.phases[i]
    assert ph.goal is not None and ph.object is not None and ph.found is not None
    cubes = {m: run.marker_pose(m) for m in run.cubes}
    now, planned = cubes[ph.object], ph.found[ph.object]
    moved = float(np.linalg.norm(now[:2, 3] - planned[:2, 3]))
    turned = wrap_quarter_turn(float(yaw_from_matrix(now) - yaw_from_matrix(planned)))
    if moved <= REPLAN_PUSH_M and np.degrees(abs(turned)) <= REPLAN_PUSH_DEG:
        return False
    push = _push_to_make(run, "push", ph, ph.T[0], now, cubes, clear_lean=True)
    if push.path is None or push.blocked is not None or push.why is not None:
        return False
    run.events.append(PushReplanned(t=run.time, object=ph.object, moved_m=round(moved, 5)))
    tt, TT = push.path
    # What was fitted to the reach is this path's (said as the phase starts).
    run.phases[i] = replace(
        ph,
        t=tt,
        T=TT,
        found=cubes,
        shortened_m=push.shortened_m,
        clamped=push.clamped,
        clamped_m=push.clamped_m,
        leaned_deg=push.leaned_deg,
        lean_clears=push.clears,
    )
    run.from_here(TT[0])
    run.solve_from(i)
    return True


def correct_push(run: PlanRunner, ph: Phase) -> bool:
    """A push that left its cube more than PUSH_TOL_M off is pushed again."""
    assert ph.goal is not None and ph.object is not None
    run.settle(0.3, ph.gripper)
    corrections = 0
    for attempt in range(1, MAX_CORRECTIONS + 1):
        now = run.marker_pose(ph.object)
        error = float(np.linalg.norm(now[:2, 3] - ph.goal[:2, 3]))
        if error <= PUSH_TOL_M:
            break
        name = f"corrective push {attempt}"
        push = _push_to_make(run, name, ph, run.tcp_now(), now, run.others(ph.object))
        path, blocked, why = push.path, push.blocked, push.why
        if path is None:
            break
        if blocked is not None:
            run.events.append(
                CorrectionBlocked(
                    t=run.time,
                    object=ph.object,
                    correction=name,
                    reason=_blocked_reason(blocked),
                    error_m=round(error, 5),
                )
            )
        elif why is not None:
            run.events.append(
                CorrectionOutOfReach(t=run.time, object=ph.object, correction=name, reason=why)
            )
        if blocked is not None or why is not None:
            if not place_pushed(run, ph, error):
                break
            run.settle(0.3, OPEN_M)
            corrections += 1
            continue
        run.events.append(
            CorrectivePush(
                t=run.time,
                object=ph.object,
                attempt=attempt,
                error_m=round(error, 5),
                leaned_deg=push.leaned_deg,
            )
        )
        run.run_path(name, path, ph.gripper, ph.object)
        run.settle(0.3, ph.gripper)
        corrections += 1
    error = float(np.linalg.norm(run.marker_pose(ph.object)[:2, 3] - ph.goal[:2, 3]))
    run.events.append(
        PushResult(t=run.time, object=ph.object, error_m=round(error, 5), corrections=corrections)
    )
    return corrections > 0


#: A corrective place grasps its cube this far [m] below its top face (mid-way in the
#: depths :func:`~handlfd.simulation.paths.gripper_grasp` allows).
PLACE_GRASP_DEPTH_M = 0.025


#: A corrective place leaves its cube up to this far [m] above the set-down.
LEAVE_ABOVE_M = 2 * CUBE_HALF_M + 0.02


#: The open fingers (half an opening OPEN_M off the TCP, their 2.4 x 1.2 cm section) keep
#: at least this much room [m] from every other cube's footprint where they come down.
FINGER_ROOM_M = 0.005


def _finger_room(T: FloatArray, others: dict[int, FloatArray]) -> float:
    """The least room [m] between the open fingers at TCP pose ``T`` and the footprints of
    ``others`` (marker poses): the fingers as discs of their section's half diagonal."""
    fingers = [T[:2, 3] + side * (OPEN_M + 0.006) * T[:2, 1] for side in (1.0, -1.0)]
    gaps = [footprint_gap(xy, Tc) for xy in fingers for Tc in others.values()]
    return min(gaps, default=np.inf) - float(np.hypot(0.012, 0.006))


def _set_down_poses(goal: FloatArray, heading: float) -> FloatArray:
    """The TCP poses (3, 4, 4) of a corrective place's set-down of its cube on ``goal`` (a
    marker pose), the fingers at ``heading``: at the set-down, above it where the descent
    starts, and where the hand leaves to."""
    set_down = _lifted(goal @ grasp_in_cube(heading, -PLACE_GRASP_DEPTH_M), RELEASE_ABOVE_M)
    return np.stack([set_down, _lifted(set_down, PRE_PLACE_M), _lifted(set_down, LEAVE_ABOVE_M)])


def _pick_and_place(
    run: PlanRunner, ph: Phase, heading: float
) -> list[tuple[str, tuple[FloatArray, FloatArray], float, str]] | None:
    """The moves (name, path, gripper, wait) that take pushed cube ``ph.object`` from where
    it is onto ``ph.goal`` with the fingers closing across the cube at ``heading`` [rad, in
    the cube's frame], or None when the fingers have no room there or at the goal."""
    assert ph.goal is not None and ph.object is not None
    obj, others, now = ph.object, run.others(ph.object), run.marker_pose(ph.object)
    grasp = now @ grasp_in_cube(heading, -PLACE_GRASP_DEPTH_M)
    set_down, above_goal, left = _set_down_poses(ph.goal, heading)
    if min(_finger_room(grasp, others), _finger_room(set_down, others)) < FINGER_ROOM_M:
        return None
    here = run.tcp_now()
    up, above = _lifted(here, PRE_GRASP_M), _lifted(grasp, PRE_GRASP_M)
    cubes = {**others, obj: now}
    return [
        (
            "corrective place approach",
            _chain(
                _p2p(here, up, _p2p_speed(here, up)),
                _transit(up, above, cubes, {obj}, holding=False),
            ),
            ph.gripper,
            "none",
        ),
        ("corrective place open", (np.zeros(1), above[None]), OPEN_M, "release"),
        (
            "corrective place descent",
            _p2p(above, grasp, _p2p_speed(above, grasp, speed=0.08)),
            OPEN_M,
            "none",
        ),
        ("corrective place grasp", (np.zeros(1), grasp[None]), CLOSED_M, "grasp"),
        (
            "corrective place carry",
            _chain(
                _p2p(grasp, above, _p2p_speed(grasp, above)),
                _transit(above, above_goal, cubes, {obj}, holding=True),
                _p2p(above_goal, set_down, _p2p_speed(above_goal, set_down, speed=0.08)),
            ),
            CLOSED_M,
            "none",
        ),
        ("corrective place release", (np.zeros(1), set_down[None]), OPEN_M, "release"),
        (
            "corrective place leave",
            _p2p(set_down, left, _p2p_speed(set_down, left)),
            OPEN_M,
            "none",
        ),
    ]


def place_pushed(run: PlanRunner, ph: Phase, error: float) -> bool:
    """A pushed cube ``error`` [m] off its target that no push can correct (out of reach,
    or blocked by another cube) picked up and set down on it, the fingers across the cube's
    faces nearest the gripper's heading now, or across the others where those have no room
    or are out of reach; True when it was."""
    assert ph.object is not None
    yaw_tcp = float(yaw_from_matrix(run.tcp_now()))
    yaw_cube = float(yaw_from_matrix(run.marker_pose(ph.object)))
    first = face_heading(yaw_tcp - yaw_cube)
    for heading in (first, first + np.pi / 2):
        moves = _pick_and_place(run, ph, heading)
        if moves is not None and not _in_reach(run, ph, moves):
            near = _goal_in_reach(run, ph, heading)
            moves = None if near is None else _pick_and_place(run, replace(ph, goal=near), heading)
            if moves is not None and not _in_reach(run, ph, moves):
                moves = None
        if moves is None:
            continue
        run.events.append(CorrectivePlace(t=run.time, object=ph.object, error_m=round(error, 5)))
        for name, path, gripper, wait in moves:
            run.run_path(name, path, gripper, ph.object, wait)  # type: ignore[arg-type]
            if wait == "grasp" and grasp_missed(run, ph) is not None:  # let go, measure again
                here = (np.zeros(1), run.tcp_now()[None])
                run.run_path("corrective place release", here, OPEN_M, ph.object, "release")
                break
        return True
    return False


def _in_reach(
    run: PlanRunner, ph: Phase, moves: list[tuple[str, tuple[FloatArray, FloatArray], float, str]]
) -> bool:
    """Whether the whole corrective place ``moves`` is in reach, every pose as a grasp's."""
    whole = _chain(*(path for _, path, _, _ in moves))
    return run.reach_problem("corrective place", whole, replace(ph, name="grasp")) is None


#: A corrective place whose set-down on the goal is just out of the arm's reach sets the cube
#: down where it is in reach, if that is this near [m] (half the push tolerance: the cube
#: then ends well inside it, not 1 cm off).
PLACE_PULL_MAX_M = PUSH_TOL_M / 2


def _goal_in_reach(run: PlanRunner, ph: Phase, heading: float) -> FloatArray | None:
    """The pushed cube's goal moved horizontally to where the corrective place's set-down
    (fingers at ``heading``), the pose above it and the one it leaves to are in reach, when
    that is within PLACE_PULL_MAX_M; None when they are in reach already, or farther out.
    (Bench seed 494300: a push 10.8 mm off, its corrective push blocked by a cube beside it,
    its goal 0.1 mm out of reach.)"""
    assert ph.goal is not None
    base = run.scene.base_xyz[:2]  # type: ignore[index]
    poses = _set_down_poses(ph.goal, heading)
    margins = reach_margins(poses[:, :3, 3], poses[:, :3, :3], base)
    if margins.min() >= 0:
        return None
    worst = poses[int(np.argmin(margins))][None]
    shift = pulled_into_reach(worst, base, margin=0.0005)[0, :3, 3] - worst[0, :3, 3]
    if abs(shift[2]) > 1e-9 or float(np.linalg.norm(shift)) > PLACE_PULL_MAX_M:
        return None  # not a horizontal shift, or too far
    near = ph.goal.copy()
    near[:3, 3] += shift
    return near


def grasp_missed(run: PlanRunner, ph: Phase) -> str | None:
    """Why the grasp just made does not hold its cube, or None."""
    assert ph.object is not None
    opening = float(np.sum(run.data.qpos[run.finger_qpos]))
    if opening < GRASP_MIN_OPENING_M:
        return f"the fingers closed on nothing ({1000 * opening:.0f} mm apart)"
    off = float(np.linalg.norm(run.data.body(f"cube{ph.object}").xpos[:2] - run.tcp_now()[:2, 3]))
    if off > GRASP_MAX_OFFSET_M:
        return f"the cube is {1000 * off:.0f} mm off the fingers' centre"
    return None


def retry_grasp(run: PlanRunner, ph: Phase) -> bool:
    """A grasp that does not hold is made again on the cube where it is now."""
    assert ph.goal is not None and ph.object is not None
    in_cube = invert_transform(ph.goal) @ ph.T[-1]  # the grasp in the cube's frame
    retries = 0
    for attempt in range(1, MAX_CORRECTIONS + 1):
        why = grasp_missed(run, ph)
        if why is None:
            break
        here = run.tcp_now()
        up = _lifted(here, PRE_GRASP_M)
        grasp = run.marker_pose(ph.object) @ in_cube
        above = _lifted(grasp, PRE_GRASP_M)
        approach = _chain(
            _p2p(here, up, 0.6),
            _transit(up, above, run.others(ph.object), {ph.object}, holding=False),
            _p2p(above, grasp, _p2p_speed(above, grasp, speed=0.08)),
        )
        if not run.in_reach("regrasp approach", approach, ph):
            break
        run.events.append(GraspRetry(t=run.time, object=ph.object, attempt=attempt, reason=why))
        open_here = (np.zeros(1), run.tcp_now()[None])
        run.run_path("regrasp open", open_here, OPEN_M, ph.object, "release")
        run.run_path("regrasp approach", approach, OPEN_M, ph.object)
        run.run_path("regrasp", (np.zeros(1), grasp[None]), CLOSED_M, ph.object, "grasp")
        retries += 1
    return retries > 0
