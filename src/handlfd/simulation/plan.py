"""A task program (or a demonstration's TCP path) planned as phases: TCP paths with
the gripper's command, fitted to the arm's reach from its base."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.geometry import (
    invert_transform,
    transform_from_pq,
)
from handlfd.simulation.clearance import CLEARANCE_M, END_ZONE_M, LEAVE_ZONE_M
from handlfd.simulation.ik import UnreachableError
from handlfd.simulation.paths import (
    CLOSED_M,
    OPEN_M,
    PRE_GRASP_M,
    PRE_PLACE_M,
    PUSH_HEIGHT_M,
    PUSH_SHORT_RUN_UP_M,
    RELEASE_ABOVE_M,
    RISE_CLEAR_HELD_M,
    RISE_CLEAR_M,
    RISES,
    _chain,
    _clear_of_others,
    _lifted,
    _p2p,
    _p2p_speed,
    _transit,
    gripper_grasp,
    onto_goal,
    push_blocked,
    push_path,
    up_first,
)
from handlfd.simulation.scene import (
    CUBE_HALF_M,
    SceneConfig,
    auto_base,
    pulled_into_reach,
    reach_margin,
    reach_margins,
)
from handlfd.skills.params import Locate, PickUp, Rise, Stack
from handlfd.skills.program import Program, ProgramError

FloatArray = NDArray[np.float64]


class Demonstrated(Protocol):
    """What the simulation reads of a processed demonstration (processing's
    ``Demonstration`` is one): the TCP path, the fingers' aperture, the objects."""

    t: FloatArray
    p_ref_tcp: FloatArray
    q_ref_tcp: FloatArray
    aperture: FloatArray
    hand_valid: NDArray[np.bool_]
    object_ids: NDArray[np.int64]
    p_ref_obj: FloatArray
    q_ref_obj: FloatArray


#: A generated motion (DMP, TP-GMM) whose end misses its goal by more than GENERATED_TOL_M
#: is bent onto it (a via-point at the goal, the offset blended in smoothly along the path)
#: when it misses by at most GENERATED_MAX_FIX_M; farther, the planner's motion runs. A step
#: whose TCP ends farther than STEP_TOL_M from where the plan ends it did not reach its goal.
GENERATED_TOL_M = 0.01


GENERATED_MAX_FIX_M = 0.05


@dataclass
class Phase:
    """A piece of the plan: a TCP path, the gripper command, and whether to wait after it."""

    name: str
    t: FloatArray  # (n,) times [s] of the path (relative spacing matters)
    T: FloatArray  # (n, 4, 4) TCP poses
    gripper: float  # finger target [m] during the phase
    wait_for: Literal["none", "grasp", "release"] = "none"
    object: int | None = None
    #: Cubes this motion must keep clear of, and the cube it carries (measured in execution).
    obstacles: tuple[int, ...] = ()
    held: int | None = None
    #: Least clearance [m] the plan has to the obstacles (from :mod:`clearance`), if planned,
    #: where it is required: farther than the zones [m] from the start and the goal.
    planned_clearance_m: float | None = None
    start_zone_m: float = END_ZONE_M
    end_zone_m: float = END_ZONE_M
    #: A travel with a generated motion (DMP, TP-GMM): True; the planner's although one was
    #: given: False; not a travel or none given: None.
    generated: bool | None = None
    #: What a travel runs ("planner", or the generated motions' name, "... (corrected)" when
    #: bent onto its goal) and why not the generated one; how far the generated motion's own
    #: end was from the goal [m].
    motion: str | None = None
    motion_note: str | None = None
    generated_end_error_m: float | None = None
    #: The object's marker pose (4, 4) this phase must leave it at (a push) or finds it at (a
    #: grasp): what execution checks on the simulated objects and corrects.
    goal: FloatArray | None = None
    #: The program step (1-based) the phase belongs to.
    step: int | None = None
    #: Poses of this phase that were out of the arm's reach and were pulled into it
    #: (:func:`fit_to_reach`): how many and the farthest [m]; how much of a locate glide
    #: beyond the object was cut off to stay in reach [m].
    clamped: int = 0
    clamped_m: float = 0.0
    shortened_m: float = 0.0
    #: The poses (n,) of a glide that pass over its object (the ones that locate it).
    at_object: NDArray[np.bool_] | None = None
    #: The step as a user reads it ("stack cube 3 onto cube 1").
    what: str | None = None

    def required(self) -> NDArray[np.bool_]:
        """The poses (n,) that must be reached where planned, or the skill is not done: a
        descent, grasp, release, and a push at pushing height (its way there may move)."""
        n = self.T.shape[0]
        if self.name in ("grasp", "release") or self.name.endswith(" descent"):
            return np.ones(n, bool)
        if self.name == "push":
            return self.T[:, 2, 3] <= PUSH_HEIGHT_M + 1e-6
        return np.zeros(n, bool)


def _gripper_closed_states(aperture: FloatArray, change_m: float = 0.012) -> NDArray[np.bool_]:
    """Closed / open gripper commands from the hand's aperture, by its changes.

    Holding a 6 cm cube (about 6.5-7 cm) and closing on nothing (1-2 cm) both
    mean "closed" for a gripper, and how far a hand opens varies: one threshold
    (the thesis's mean) mixes them up. Instead the fingers "close" when the
    aperture has fallen ``change_m`` below its maximum since they last opened,
    and "open" when it has risen ``change_m`` above its minimum since they closed.
    """
    a = np.nan_to_num(aperture, nan=float(np.nanmedian(aperture)))
    out = np.zeros(a.size, dtype=bool)
    # Start closed when the hand starts nearer its smallest than its largest aperture.
    closed = bool(a[0] < 0.5 * (np.percentile(a, 5) + np.percentile(a, 95)))
    extreme = a[0]
    for i, v in enumerate(a):
        if closed:
            extreme = min(extreme, v)
            if v > extreme + change_m:
                closed, extreme = False, v
        else:
            extreme = max(extreme, v)
            if v < extreme - change_m:
                closed, extreme = True, v
        out[i] = closed
    return out


def _poses(demo: Demonstrated, a: int = 0, b: int | None = None) -> FloatArray:
    sl = slice(a, b)
    return transform_from_pq(demo.p_ref_tcp[sl], demo.q_ref_tcp[sl])


def plan_replay(demo: Demonstrated) -> list[Phase]:
    """The whole demonstration as one TCP path, the gripper switching with the hand."""
    ok = demo.hand_valid
    if not ok.all():
        raise HandlfdError(
            "the demonstration has hand gaps too long to fill; replay needs the "
            "whole TCP trajectory (process with a larger --max-gap or re-record)."
        )
    closed = _gripper_closed_states(demo.aperture)
    phases = []
    edges = [0, *(np.flatnonzero(np.diff(closed.astype(int))) + 1).tolist(), demo.t.size]
    for a, b in itertools.pairwise(edges):
        b_incl = min(b + 1, demo.t.size)
        phases.append(
            Phase(
                "replay",
                demo.t[a:b_incl],
                _poses(demo, a, b_incl),
                CLOSED_M if closed[a] else OPEN_M,
            )
        )
    return phases


#: A source of generated motions: step index, start and goal TCP poses -> (t, T) or None,
#: the motion's end as generated; or (t, T, end error [m]) when the motion's goal is not the
#: travel's (a TP-GMM's is the human's grasp, the travel's the robot's pre-grasp pose). The
#: executor bends it onto the travel's goal or replaces it (:data:`GENERATED_TOL_M`).
MotionSource = Callable[[int, FloatArray, FloatArray], "tuple[FloatArray, ...] | None"]


def plan_program(
    program: Program,
    motions: MotionSource | None = None,
    *,
    clearance_m: float | None = CLEARANCE_M,
    base_xy: tuple[float, float] | None = None,
    base_chosen: bool = False,
    motion_name: str = "generated",
) -> list[Phase]:
    """Phases for a task program (what ``segmented`` execution runs).

    ``motions``: generated motions (a DMP or TP-GMM per step) for the travels of
    ``pick_up``, ``place``, ``stack`` (to above the grasp or set-down pose) and the rises of
    ``move_to`` / ``move_with``; without them (or for a step without one) the planner's
    straight motions. Every travel is lifted over the cubes it does not handle where it
    would come closer than ``clearance_m`` (None: as generated or planned). A generated
    motion that ends more than :data:`GENERATED_TOL_M` from its goal is bent onto it
    (:func:`onto_goal`), or, beyond :data:`GENERATED_MAX_FIX_M`, replaced by the planner's;
    each travel says what it runs (``motion``, named ``motion_name``). ``base_xy``:
    where the robot stands; the plan is then fitted to its reach: a generated motion that
    leaves it is replaced by the planner's (the phase says which it runs: ``generated``), a
    locate glide that goes on out of reach past its object is shortened, and what is still
    out of reach is pulled into it (:func:`fit_to_reach`; ``base_chosen``: by
    :func:`auto_base`).

    ``move_to`` / ``move_with``: straight point-to-point rises, only as high as
    clearing every object needs. ``pick_up``, ``place``, ``stack``: a
    point-to-point motion to above the grasp (or set-down) pose, then straight
    down to it (open fingers straddle the cube from above: the human's low
    approach would knock objects over with a gripper's wider fingers); the
    gripper closes / opens there and the robot waits until it has. ``push``:
    the cube is pushed along its displacement from behind it with the closed,
    vertical fingers. ``locate``: the demonstrated TCP path in the object's frame.
    """
    phases: list[Phase] = []
    gripper = OPEN_M
    current = program.start_tcp.copy()
    states = program.states()  # where every object is before each step: the forward model
    grasps: dict[int, FloatArray] = {}
    sizes = program.object_sizes()  # footprints that locate steps measured

    def travel(
        i: int,
        name: str,
        goal: FloatArray,
        fallback: Any,
        ignore: set[int],
        start_zone: float = END_ZONE_M,
    ) -> Phase:
        """The phase that takes the TCP from ``current`` to ``goal``: generated or planned."""
        poses, held, obj = states[i].poses, states[i].held, program.steps[i].object
        obstacles = {k: T for k, T in poses.items() if k != held and k not in ignore}
        generated = motions(i, current, goal) if motions is not None else None
        zone = start_zone

        def cleared(tt: FloatArray, TT: FloatArray) -> tuple[Any, ...]:
            if not obstacles:
                return tt, TT, None, zone, END_ZONE_M
            from handlfd.simulation.clearance import ClearanceModel, keep_clear

            inside = None if held is None else invert_transform(grasps[held])
            c = keep_clear(
                tt,
                TT,
                ClearanceModel(obstacles, inside, measured_half_m=sizes),
                CLEARANCE_M if clearance_m is None else clearance_m,
                start_zone=zone,
                lift=clearance_m is not None,
            )
            return c.t, c.T, c.least_m, c.start_zone_m, c.end_zone_m

        result = None
        motion, note, end_error = "planner", None, None
        if generated is not None:
            tg, Tg = generated[0], generated[1]
            # The source's own miss of the step's goal, or its end against the travel's goal.
            end_error = (
                float(generated[2])
                if len(generated) > 2
                else float(np.linalg.norm(Tg[-1, :3, 3] - goal[:3, 3]))
            )
            if end_error > GENERATED_MAX_FIX_M:
                note = f"its end missed the goal by {1000 * end_error:.1f} mm"
            else:
                motion = (
                    motion_name if end_error <= GENERATED_TOL_M else f"{motion_name} (corrected)"
                )
                bent = onto_goal(Tg, goal)
                result = cleared(tg, up_first(bent) if name in RISES else bent)
                if (
                    base_xy is not None
                    and reach_margin(result[1][:, :3, 3], result[1][:, :3, :3], base_xy) < 0
                ):
                    # out of the arm's reach: the planner's motion instead
                    result, motion, note = None, "planner", "it leaves the arm's reach"
        is_generated = result is not None
        if result is None:
            result = cleared(*fallback())
        tt, TT, planned, start_zone, end_zone = result
        return Phase(
            name,
            tt,
            TT,
            gripper,
            object=obj,
            obstacles=tuple(sorted(obstacles)),
            held=held,
            planned_clearance_m=planned,
            start_zone_m=start_zone,
            end_zone_m=end_zone,
            generated=is_generated if generated is not None else None,
            motion=motion,
            motion_note=note,
            generated_end_error_m=end_error,
        )

    def plan_step(i: int, step: Any) -> None:
        """Append the phases of step ``i``."""
        nonlocal current, gripper
        skill, obj = step.skill, step.object
        poses = states[i].poses
        if skill in ("move_to", "move_with"):
            tops = max((T[2, 3] for T in poses.values()), default=0.06)
            clear = tops + (RISE_CLEAR_HELD_M if skill == "move_with" else RISE_CLEAR_M)
            end = current.copy()
            end[2, 3] = max(min(step.params_as(Rise).rise_to_z_m, clear), current[2, 3] + 0.03)
            start = current
            phases.append(
                travel(
                    i,
                    skill,
                    end,
                    lambda a=start, b=end: _p2p(a, b, _p2p_speed(a, b)),
                    set(),  # the cube it leaves too: its contact is the start zone
                    LEAVE_ZONE_M,  # a rise leaves a contact
                )
            )
            current = end
            return
        if skill == "pick_up":
            assert obj is not None
            grasps[obj] = gripper_grasp(step.params_as(PickUp).grasp)
            end = poses[obj] @ grasps[obj]
            gripper = OPEN_M
            above = _lifted(end, PRE_GRASP_M)
            start = current
            phases.append(
                travel(
                    i,
                    skill,
                    above,
                    lambda a=start, b=above, o={obj}, p=poses: _transit(a, b, p, o, holding=False),
                    set(),
                )
            )
            tt, TT = _p2p(above, end, _p2p_speed(above, end, speed=0.08))
            phases.append(Phase(f"{skill} descent", tt, TT, gripper, object=obj))
            gripper = CLOSED_M
            phases.append(Phase("grasp", tt[-1:], TT[-1:], gripper, "grasp", obj, goal=poses[obj]))
            current = end
            return
        if skill in ("place", "stack"):
            assert obj is not None
            target = states[i + 1].poses[obj]
            # Let go a few millimetres above the set-down pose: how the cube sits between the
            # robot's fingers differs a little from the human grasp, and pressing it down onto
            # another cube would shove that one.
            end = _lifted(target @ grasps[obj], RELEASE_ABOVE_M)
            above = _lifted(end, PRE_PLACE_M)
            onto = {step.params.onto} if isinstance(step.params, Stack) else set()
            start = current
            phases.append(
                travel(
                    i,
                    skill,
                    above,
                    lambda a=start, b=above, o={obj, *onto}, p=poses: _transit(
                        a, b, p, o, holding=True
                    ),
                    set(),
                )
            )
            tt, TT = _p2p(above, end, _p2p_speed(above, end, speed=0.08))
            phases.append(Phase(f"{skill} descent", tt, TT, gripper, object=obj))
            gripper = OPEN_M
            phases.append(Phase("release", tt[-1:], TT[-1:], gripper, "release", obj))
            current = end
            return
        if phases and phases[-1].wait_for == "release":
            # Straight from a set-down to a closed-finger skill: leave the released cube with
            # the fingers still open, or closing them would grasp it again.
            up = _lifted(current, 2 * CUBE_HALF_M + 0.02)
            tt, TT = _p2p(current, up, _p2p_speed(current, up))
            phases.append(Phase(skill, tt, TT, OPEN_M, object=obj))
            current = up
        gripper = CLOSED_M
        if skill == "push" and obj is not None:
            T0, T1 = poses[obj], states[i + 1].poses[obj]
            others = {k: T for k, T in poses.items() if k != obj}
            pushed = push_path(current, T0, T1, poses, obj)
            if pushed is not None and push_blocked(pushed[1], others) is not None:
                # Another cube where the fingers come down behind this one: a short run-up.
                short = push_path(current, T0, T1, poses, obj, PUSH_SHORT_RUN_UP_M)
                if short is not None and push_blocked(short[1], others) is None:
                    pushed = short
            if pushed is not None:
                tt, TT = pushed
                phases.append(Phase(skill, tt, TT, gripper, object=obj, goal=T1))
                current = TT[-1]
            return
        if skill == "locate" and obj is not None:
            path = _clear_of_others(poses[obj] @ step.params_as(Locate).path_in_object, poses, obj)
            t_glide = np.linspace(0.0, max(step.duration_s, 0.5), path.shape[0])
            planned = None
            if clearance_m is not None:
                # The hand glided past the object with its fingertips; the gripper's palm is
                # 15 cm long: the whole glide goes up until it keeps the clearance from every
                # cube, the located one too (a glide near the table knocked it over).
                from handlfd.simulation.clearance import ClearanceModel, lifted_clear

                path, planned = lifted_clear(
                    path, ClearanceModel(poses, measured_half_m=sizes), clearance_m
                )
            shortened = 0.0
            if base_xy is not None:
                path, t_glide, shortened = _glide_in_reach(path, t_glide, poses[obj], base_xy)
            tt, TT = _chain(
                _transit(current, path[0], poses, {obj}, holding=False),
                (t_glide, path),
            )
            phases.append(
                Phase(
                    skill,
                    tt,
                    TT,
                    gripper,
                    object=obj,
                    obstacles=tuple(sorted(poses)) if clearance_m is not None else (),
                    planned_clearance_m=planned,
                    shortened_m=shortened,
                    at_object=_near(TT, poses[obj]),
                )
            )
            current = path[-1]
            return
        raise ProgramError(f"the executor has no motion for skill {skill!r}.")

    for i, step in enumerate(program.steps):
        first = len(phases)
        plan_step(i, step)
        for ph in phases[first:]:
            ph.step, ph.what = i + 1, describe_step(step)
    if base_xy is not None:
        steps = [describe_step(s) for s in program.steps]
        fit_to_reach(phases, base_xy, steps, base_chosen=base_chosen)
    return phases


def describe_step(step: Any) -> str:
    """A step as a user reads it: "stack cube 3 onto cube 1"."""
    what = step.skill.replace("_", " ")
    if step.object is not None:
        what += f" cube {step.object}"
    if isinstance(step.params, Stack):
        what += f" onto cube {step.params.onto}"
    return what


#: A locate glide's poses this near [m, horizontally] its object are the ones that locate it.
LOCATE_NEAR_M = 0.10


def _near(T: FloatArray, T_obj: FloatArray) -> NDArray[np.bool_]:
    return np.asarray(np.linalg.norm(T[:, :2, 3] - T_obj[:2, 3], axis=1) <= LOCATE_NEAR_M)


def _glide_in_reach(
    path: FloatArray, t: FloatArray, T_obj: FloatArray, base_xy: tuple[float, float]
) -> tuple[FloatArray, FloatArray, float]:
    """A locate glide (n, 4, 4) cut to its stretch in reach that passes over its object the
    longest, and how long the cut-off stretches were [m]; unchanged when it is all in reach,
    or when no stretch in reach passes over the object (:func:`fit_to_reach` pulls it in)."""
    ok = reach_margins(path[:, :3, 3], path[:, :3, :3], base_xy) >= 0
    if ok.all():
        return path, t, 0.0
    near = _near(path, T_obj)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
    runs = [(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= 2]
    if not runs:
        return path, t, 0.0
    a, b = max(runs, key=lambda r: (int(near[r[0] : r[1]].sum()), r[1] - r[0]))
    if not near[a:b].any():
        return path, t, 0.0
    steps = np.linalg.norm(np.diff(path[:, :3, 3], axis=0), axis=1)
    removed = float(steps[:a].sum() + steps[b - 1 :].sum())
    return path[a:b], t[a:b] - t[a], removed


def fit_to_reach(
    phases: list[Phase],
    base_xy: tuple[float, float],
    steps: list[str] | None = None,
    *,
    base_chosen: bool = False,
) -> None:
    """Pull every pose out of the arm's reach (with the base at ``base_xy``) into it, in
    place (:func:`pulled_into_reach`; shared end poses move alike, so the plan stays
    continuous), and note it on the phase (``clamped``, ``clamped_m``).

    Raises
    ------
    UnreachableError
        When a pose the skill needs where it is (:meth:`Phase.required`) is out of reach;
        the message names the step (``steps``: their descriptions). ``base_chosen``: the
        base was placed by :func:`auto_base` (no base reaches the whole task).
    """
    for ph in phases:
        m = reach_margins(ph.T[:, :3, 3], ph.T[:, :3, :3], base_xy)
        out = m < 0
        if not out.any():
            continue
        need = ph.required() & out
        if need.any():
            what = {"grasp": "grasp", "release": "set-down", "push": "push"}.get(
                ph.name, "approach to the object" if ph.name.endswith("descent") else ph.name
            )
            step = "" if ph.step is None else f"step {ph.step}"
            if ph.step is not None and steps is not None:
                step += f" ({steps[ph.step - 1]})"
            where = f"the robot base at ({base_xy[0]:.2f}, {base_xy[1]:.2f}) m"
            if base_chosen:
                where += ", where it reaches the most of the task (none reaches all of it)"
            raise UnreachableError(
                f"{step or ph.name}: the {what} is out of the arm's reach, "
                f"{1000 * float(-m[need].min()):.0f} mm beyond it from {where}; "
                "move the object nearer the others, or place the base yourself "
                "(--base X,Y[,YAW_DEG])."
            )
        pulled = pulled_into_reach(ph.T, base_xy)
        ph.clamped = int(out.sum())
        ph.clamped_m = float(np.max(np.linalg.norm(pulled[:, :3, 3] - ph.T[:, :3, 3], axis=1)))
        ph.T = pulled


def _plan_with(
    program: Program,
    motions: MotionSource | None,
    scene: SceneConfig | None,
    clearance_m: float | None,
    motion_name: str = "generated",
) -> tuple[list[Phase], SceneConfig]:
    """The plan (with generated motions) and the scene it runs in.

    The base is placed for the task's own poses (the planner's plan); the plan is then
    fitted to the arm's reach from there (:func:`plan_program`).
    """
    given = scene is not None and scene.base_xyz is not None
    scene = _placed(
        scene or SceneConfig(), plan_program(program, clearance_m=clearance_m), program.objects
    )
    base_xy = scene.base_xyz[:2]  # type: ignore[index]
    phases = plan_program(
        program,
        motions,
        clearance_m=clearance_m,
        base_xy=base_xy,
        base_chosen=not given,
        motion_name=motion_name,
    )
    return phases, scene


def _placed(scene: SceneConfig, phases: list[Phase], objects: dict[int, FloatArray]) -> SceneConfig:
    """The scene with its robot base placed (:func:`auto_base`) unless it has one: a task's
    plan must reach the poses its skills need (:meth:`Phase.required`) and the most of the
    rest; a replay every pose."""
    if scene.base_xyz is not None:
        return scene
    from dataclasses import replace

    planned = np.concatenate([ph.T for ph in phases])
    required = wanted = None
    if any(ph.step is not None for ph in phases):
        required = np.concatenate([ph.required() for ph in phases])
        wanted = np.concatenate(
            [ph.at_object if ph.at_object is not None else ph.required() for ph in phases]
        )
    objs = np.array([T[:2, 3] for T in objects.values()]).reshape(-1, 2)
    bx, by, yaw = auto_base(planned[:, :3, 3], planned[:, :3, :3], objs, required, wanted)
    return replace(scene, base_xyz=(bx, by, 0.0), base_yaw=yaw)
