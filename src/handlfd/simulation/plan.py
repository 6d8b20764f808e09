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
from handlfd.simulation.paths import (
    CLOSED_M,
    OPEN_M,
    PRE_GRASP_M,
    PRE_PLACE_M,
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
    at_push_height,
    behind_contact_m,
    gripper_grasp,
    onto_goal,
    up_first,
)
from handlfd.simulation.reach import _glide_in_reach, _near, _placed, fit_to_reach, push_fitted
from handlfd.simulation.scene import CUBE_HALF_M, SceneConfig, reach_margin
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
    #: The cubes' marker poses (4, 4) a push expects to find them at (where the plan left
    #: them), by marker id.
    found: dict[int, FloatArray] | None = None
    #: The program step (1-based) the phase belongs to.
    step: int | None = None
    #: Poses of this phase that were out of the arm's reach and were pulled into it
    #: (:func:`fit_to_reach`): how many and the farthest [m]; how much of a locate glide
    #: beyond the object was cut off to stay in reach [m]; how far a push's fingers lean
    #: towards the robot base to reach it [deg].
    clamped: int = 0
    clamped_m: float = 0.0
    shortened_m: float = 0.0
    leaned_deg: float = 0.0
    #: The cube a push's fingers lean ``leaned_deg`` towards instead, so that the palm
    #: clears its top (a stack beside the push).
    lean_clears: int | None = None
    #: The poses (n,) of a glide that pass over its object (the ones that locate it).
    at_object: NDArray[np.bool_] | None = None
    #: The step as a user reads it ("stack cube 3 onto cube 1").
    what: str | None = None

    def required(self) -> NDArray[np.bool_]:
        """The poses (n,) that must be reached where planned, or the skill is not done: a
        descent, grasp, release, and a push at pushing height (its way there may move) but
        for a run-up longer than the short one (the plan may come down nearer the cube)."""
        n = self.T.shape[0]
        if self.name in ("grasp", "release") or self.name.endswith(" descent"):
            return np.ones(n, bool)
        if self.name == "push":
            low = at_push_height(self.T)
            if self.goal is None or self.found is None or self.object not in self.found:
                return low
            behind = behind_contact_m(self.T, self.found[self.object], self.goal)
            return low & (behind <= PUSH_SHORT_RUN_UP_M + 1e-3)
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
    planner = _ProgramPlanner(program, motions, clearance_m, base_xy, motion_name)
    phases = planner.phases
    for i, step in enumerate(program.steps):
        first = len(phases)
        planner.plan_step(i, step)
        for ph in phases[first:]:
            ph.step, ph.what = i + 1, describe_step(step)
    if base_xy is not None:
        steps = [describe_step(s) for s in program.steps]
        fit_to_reach(phases, base_xy, steps, base_chosen=base_chosen)
    return phases


#: A planned travel: its times [s] and poses (n, 4, 4), the least clearance it keeps [m]
#: (None: not measured), the zones [m] at its start and goal where none is required.
_Cleared = tuple[FloatArray, FloatArray, float | None, float, float]


class _ProgramPlanner:
    """The phases of a task program (:func:`plan_program`), planned step by step: where
    the TCP is (``current``), the gripper's command, the grasp of every cube picked up."""

    def __init__(
        self,
        program: Program,
        motions: MotionSource | None,
        clearance_m: float | None,
        base_xy: tuple[float, float] | None,
        motion_name: str,
    ) -> None:
        self.program, self.motions, self.clearance_m = program, motions, clearance_m
        self.base_xy, self.motion_name = base_xy, motion_name
        self.phases: list[Phase] = []
        self.gripper = OPEN_M
        self.current = program.start_tcp.copy()
        self.states = program.states()  # where every object is before each step: the forward model
        self.grasps: dict[int, FloatArray] = {}
        self.sizes = program.object_sizes()  # footprints that locate steps measured

    def travel(
        self,
        i: int,
        name: str,
        goal: FloatArray,
        fallback: Any,
        ignore: set[int],
        start_zone: float = END_ZONE_M,
    ) -> Phase:
        """The phase that takes the TCP from ``current`` to ``goal``: generated or planned."""
        state = self.states[i]
        poses, held, obj = state.poses, state.held, self.program.steps[i].object
        obstacles = {k: T for k, T in poses.items() if k != held and k not in ignore}
        generated = self.motions(i, self.current, goal) if self.motions is not None else None
        result: _Cleared | None = None
        motion, note, end_error = "planner", None, None
        if generated is not None:
            result, motion, note, end_error = self._generated(
                name, goal, generated, obstacles, held, start_zone
            )
        is_generated = result is not None
        if result is None:
            result = self._cleared(*fallback(), obstacles, held, start_zone)
        tt, TT, planned, start_zone, end_zone = result
        return Phase(
            name,
            tt,
            TT,
            self.gripper,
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

    def _generated(
        self,
        name: str,
        goal: FloatArray,
        generated: tuple[FloatArray, ...],
        obstacles: dict[int, FloatArray],
        held: int | None,
        zone: float,
    ) -> tuple[_Cleared | None, str, str | None, float]:
        """A generated travel bent onto ``goal`` and cleared, or None with why not: what it
        runs (``motion``), why not the generated one, the generated end's error [m]."""
        tg, Tg = generated[0], generated[1]
        # The source's own miss of the step's goal, or its end against the travel's goal.
        end_error = (
            float(generated[2])
            if len(generated) > 2
            else float(np.linalg.norm(Tg[-1, :3, 3] - goal[:3, 3]))
        )
        if end_error > GENERATED_MAX_FIX_M:
            return (
                None,
                "planner",
                f"its end missed the goal by {1000 * end_error:.1f} mm",
                end_error,
            )
        own = self.motion_name
        motion = own if end_error <= GENERATED_TOL_M else f"{own} (corrected)"
        bent = onto_goal(Tg, goal)
        result = self._cleared(tg, up_first(bent) if name in RISES else bent, obstacles, held, zone)
        base_xy = self.base_xy
        if (
            base_xy is not None
            and reach_margin(result[1][:, :3, 3], result[1][:, :3, :3], base_xy) < 0
        ):
            # out of the arm's reach: the planner's motion instead
            return None, "planner", "it leaves the arm's reach", end_error
        return result, motion, None, end_error

    def _cleared(
        self,
        tt: FloatArray,
        TT: FloatArray,
        obstacles: dict[int, FloatArray],
        held: int | None,
        zone: float,
    ) -> _Cleared:
        """A travel lifted over ``obstacles`` where it would come closer than the clearance
        (carrying cube ``held``), ``zone`` [m] at its start left free."""
        if not obstacles:
            return tt, TT, None, zone, END_ZONE_M
        from handlfd.simulation.clearance import ClearanceModel, keep_clear

        inside = None if held is None else invert_transform(self.grasps[held])
        clearance_m = self.clearance_m
        c = keep_clear(
            tt,
            TT,
            ClearanceModel(obstacles, inside, measured_half_m=self.sizes),
            CLEARANCE_M if clearance_m is None else clearance_m,
            start_zone=zone,
            lift=clearance_m is not None,
        )
        return c.t, c.T, c.least_m, c.start_zone_m, c.end_zone_m

    def plan_step(self, i: int, step: Any) -> None:
        """Append the phases of step ``i``."""
        skill, obj = step.skill, step.object
        if skill in ("move_to", "move_with"):
            return self._rise(i, step)
        if skill == "pick_up":
            return self._pick_up(i, step)
        if skill in ("place", "stack"):
            return self._set_down(i, step)
        if self.phases and self.phases[-1].wait_for == "release":
            self._leave_released(skill, obj)
        self.gripper = CLOSED_M
        if skill == "push" and obj is not None:
            return self._push(i, obj)
        if skill == "locate" and obj is not None:
            return self._locate(i, step)
        raise ProgramError(f"the executor has no motion for skill {skill!r}.")

    def _rise(self, i: int, step: Any) -> None:
        """``move_to`` / ``move_with``: a straight rise, as high as clearing every cube needs."""
        skill, poses, current = step.skill, self.states[i].poses, self.current
        tops = max((T[2, 3] for T in poses.values()), default=0.06)
        clear = tops + (RISE_CLEAR_HELD_M if skill == "move_with" else RISE_CLEAR_M)
        end = current.copy()
        end[2, 3] = max(min(step.params_as(Rise).rise_to_z_m, clear), current[2, 3] + 0.03)
        start = current
        self.phases.append(
            self.travel(
                i,
                skill,
                end,
                lambda a=start, b=end: _p2p(a, b, _p2p_speed(a, b)),
                set(),  # the cube it leaves too: its contact is the start zone
                LEAVE_ZONE_M,  # a rise leaves a contact
            )
        )
        self.current = end

    def _pick_up(self, i: int, step: Any) -> None:
        """``pick_up``: to above the grasp, straight down, close and wait for the grasp."""
        skill, obj, poses = step.skill, step.object, self.states[i].poses
        assert obj is not None
        self.grasps[obj] = gripper_grasp(step.params_as(PickUp).grasp)
        end = poses[obj] @ self.grasps[obj]
        self.gripper = OPEN_M
        above = _lifted(end, PRE_GRASP_M)
        start = self.current
        self.phases.append(
            self.travel(
                i,
                skill,
                above,
                lambda a=start, b=above, o={obj}, p=poses: _transit(a, b, p, o, holding=False),
                set(),
            )
        )
        tt, TT = _p2p(above, end, _p2p_speed(above, end, speed=0.08))
        self.phases.append(Phase(f"{skill} descent", tt, TT, self.gripper, object=obj))
        self.gripper = CLOSED_M
        self.phases.append(
            Phase("grasp", tt[-1:], TT[-1:], self.gripper, "grasp", obj, goal=poses[obj])
        )
        self.current = end

    def _set_down(self, i: int, step: Any) -> None:
        """``place`` / ``stack``: to above the set-down pose, straight down, open and wait."""
        skill, obj, poses = step.skill, step.object, self.states[i].poses
        assert obj is not None
        target = self.states[i + 1].poses[obj]
        # Let go a few millimetres above the set-down pose: how the cube sits between the
        # robot's fingers differs a little from the human grasp, and pressing it down onto
        # another cube would shove that one.
        end = _lifted(target @ self.grasps[obj], RELEASE_ABOVE_M)
        above = _lifted(end, PRE_PLACE_M)
        onto = {step.params.onto} if isinstance(step.params, Stack) else set()
        start = self.current
        self.phases.append(
            self.travel(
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
        self.phases.append(Phase(f"{skill} descent", tt, TT, self.gripper, object=obj))
        self.gripper = OPEN_M
        self.phases.append(Phase("release", tt[-1:], TT[-1:], self.gripper, "release", obj))
        self.current = end

    def _leave_released(self, skill: str, obj: int | None) -> None:
        """Straight from a set-down to a closed-finger skill: leave the released cube with
        the fingers still open, or closing them would grasp it again."""
        current = self.current
        up = _lifted(current, 2 * CUBE_HALF_M + 0.02)
        tt, TT = _p2p(current, up, _p2p_speed(current, up))
        self.phases.append(Phase(skill, tt, TT, OPEN_M, object=obj))
        self.current = up

    def _push(self, i: int, obj: int) -> None:
        """``push``: the cube pushed along its displacement from behind it (its run-up
        and lean fitted to the arm's reach, :func:`push_fitted`)."""
        poses = self.states[i].poses
        T1 = self.states[i + 1].poses[obj]
        pushed = push_fitted(self.current, poses, obj, T1, self.base_xy)
        if pushed.path is not None:
            tt, TT = pushed.path
            self.phases.append(
                Phase(
                    "push",
                    tt,
                    TT,
                    self.gripper,
                    object=obj,
                    goal=T1,
                    found=dict(poses),
                    shortened_m=pushed.shortened_m,
                    leaned_deg=pushed.leaned_deg,
                    lean_clears=pushed.clears,
                )
            )
            self.current = TT[-1]

    def _locate(self, i: int, step: Any) -> None:
        """``locate``: the demonstrated glide in the object's frame, clear of the cubes."""
        obj, poses, clearance_m = step.object, self.states[i].poses, self.clearance_m
        path = _clear_of_others(poses[obj] @ step.params_as(Locate).path_in_object, poses, obj)
        t_glide = np.linspace(0.0, max(step.duration_s, 0.5), path.shape[0])
        planned = None
        if clearance_m is not None:
            # The hand glided past the object with its fingertips; the gripper's palm is
            # 15 cm long: the whole glide goes up until it keeps the clearance from every
            # cube, the located one too (a glide near the table knocked it over).
            from handlfd.simulation.clearance import ClearanceModel, lifted_clear

            path, planned = lifted_clear(
                path, ClearanceModel(poses, measured_half_m=self.sizes), clearance_m
            )
        shortened = 0.0
        if self.base_xy is not None:
            path, t_glide, shortened = _glide_in_reach(path, t_glide, poses[obj], self.base_xy)
        tt, TT = _chain(
            _transit(self.current, path[0], poses, {obj}, holding=False),
            (t_glide, path),
        )
        self.phases.append(
            Phase(
                step.skill,
                tt,
                TT,
                self.gripper,
                object=obj,
                obstacles=tuple(sorted(poses)) if clearance_m is not None else (),
                planned_clearance_m=planned,
                shortened_m=shortened,
                at_object=_near(TT, poses[obj]),
            )
        )
        self.current = path[-1]


def describe_step(step: Any) -> str:
    """A step as a user reads it: "stack cube 3 onto cube 1"."""
    what = step.skill.replace("_", " ")
    if step.object is not None:
        what += f" cube {step.object}"
    if isinstance(step.params, Stack):
        what += f" onto cube {step.params.onto}"
    return what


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
