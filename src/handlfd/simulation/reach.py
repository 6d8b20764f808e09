"""A plan fitted to the arm's reach: the robot base placed where it reaches the task, the
poses out of reach pulled into it, a locate glide cut to its stretch in reach."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from handlfd.simulation.ik import UnreachableError
from handlfd.simulation.paths import (
    PUSH_LEANS_DEG,
    PUSH_SHORT_RUN_UP_M,
    at_push_height,
    leaned_towards,
    push_blocked,
    push_path,
    push_run_up_m,
)
from handlfd.simulation.scene import (
    SceneConfig,
    auto_base,
    pulled_into_reach,
    reach_margin,
    reach_margins,
)

if TYPE_CHECKING:
    from handlfd.simulation.plan import Phase

FloatArray = NDArray[np.float64]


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


def push_in_reach(T: FloatArray, base_xy: tuple[float, float]) -> bool:
    """Whether a push path's poses (n, 4, 4) at pushing height are in the arm's reach."""
    low = at_push_height(T)
    return not low.any() or reach_margin(T[low, :3, 3], T[low, :3, :3], base_xy) >= 0


class FittedPush(NamedTuple):
    """A push fitted to the arm's reach (:func:`push_fitted`): its path (t, T) (None:
    nothing to push), how much of its run-up was cut for the reach [m], how far its fingers
    lean towards the robot base [deg], or towards the cube ``clears`` whose top the palm
    would clip upright (a stack beside it)."""

    path: tuple[FloatArray, FloatArray] | None
    shortened_m: float = 0.0
    leaned_deg: float = 0.0
    clears: int | None = None


#: The leans [deg] tried, least first, for a push whose palm would clip a tall neighbour
#: upright: the palm 6.5 cm above the TCP moves 0.6-2.7 cm away from it.
CLEAR_LEANS_DEG = (5.0, 10.0, 15.0, 20.0, 25.0)


def push_fitted(
    current: FloatArray,
    poses: dict[int, FloatArray],
    obj: int,
    goal: FloatArray,
    base_xy: tuple[float, float] | None,
) -> FittedPush:
    """The push of cube ``obj`` from its pose in ``poses`` to ``goal`` from TCP pose
    ``current`` (:func:`~handlfd.simulation.paths.push_path`) with the arm based at
    ``base_xy`` (None: not placed yet): with its 4 cm run-up; with a short one where
    another cube is behind the cube, or where that brings it into the arm's reach; else,
    out of the arm's inner reach upright, with its fingers leaned towards the base (the
    least of :data:`~handlfd.simulation.paths.PUSH_LEANS_DEG` that reaches, its 4 cm
    run-up first). Out of reach every way: the 4 cm run-up (:func:`fit_to_reach` names the
    step)."""
    T0 = poses[obj]
    others = {k: T for k, T in poses.items() if k != obj}
    pushed = push_path(current, T0, goal, poses, obj)
    if pushed is None:
        return FittedPush(None)

    def cut(path: tuple[FloatArray, FloatArray]) -> float:  # of the 4 cm run-up [m]
        return max(push_run_up_m(pushed[1], T0, goal) - push_run_up_m(path[1], T0, goal), 0.0)

    hit = push_blocked(pushed[1], others)
    blocked = hit is not None
    out = base_xy is not None and not push_in_reach(pushed[1], base_xy)
    if not (blocked or out):
        return FittedPush(pushed)
    short = push_path(current, T0, goal, poses, obj, PUSH_SHORT_RUN_UP_M)
    short_hit = push_blocked(short[1], others) if short is not None else None
    if (
        short is not None and short_hit is None and (blocked or push_in_reach(short[1], base_xy))  # type: ignore[arg-type]
    ):
        return FittedPush(short, shortened_m=0.0 if blocked else cut(short))
    if blocked:
        # The palm clips a tall neighbour at every turn and run-up: the fingers leaned
        # towards it, the palm and the wrist away from it (bench_relocation --seed 40000,
        # scenario 2: a push beside a moved stack knocked its top cube off).
        hit = short_hit or hit  # the short run-up's blocker, else the 4 cm one's
        assert hit is not None
        found = leaned_push(
            current, T0, goal, poses, obj, others[hit[0]][:2, 3], 0.04,
            lambda p: base_xy is None or push_in_reach(p[1], base_xy), CLEAR_LEANS_DEG,
        )  # fmt: skip
        if found is not None:
            return FittedPush(found[0], leaned_deg=found[1], clears=hit[0])
        return FittedPush(pushed)
    assert base_xy is not None
    found = leaned_push(
        current, T0, goal, poses, obj, base_xy, 0.04, lambda p: push_in_reach(p[1], base_xy)
    )
    if found is not None:
        return FittedPush(found[0], shortened_m=cut(found[0]), leaned_deg=found[1])
    return FittedPush(pushed)


def leaned_push(
    current: FloatArray,
    T0: FloatArray,
    goal: FloatArray,
    poses: dict[int, FloatArray],
    obj: int,
    base_xy: tuple[float, float] | FloatArray,
    run_up_m: float,
    reaches: Callable[[tuple[FloatArray, FloatArray]], bool],
    leans: tuple[float, ...] | None = None,
) -> tuple[tuple[FloatArray, FloatArray], float] | None:
    """The push of cube ``obj`` from its marker pose ``T0`` to ``goal`` from TCP pose
    ``current`` among ``poses`` (:func:`~handlfd.simulation.paths.push_path`'s arguments)
    with its fingers leaned towards the robot base at ``base_xy`` (or any point: the wrist
    moves away from it): the least of ``leans`` (default
    :data:`~handlfd.simulation.paths.PUSH_LEANS_DEG`), with a ``run_up_m`` run-up first,
    then the short one, whose path is clear of the other cubes and ``reaches`` (the
    caller's reach check: the planner's :func:`push_in_reach`, the runner's, which pulls
    the way there into reach); the path and its lean [deg], None when none is."""
    others = {k: T for k, T in poses.items() if k != obj}
    leans = PUSH_LEANS_DEG if leans is None else leans
    for deg, run_up in itertools.product(leans, (run_up_m, PUSH_SHORT_RUN_UP_M)):
        lean = leaned_towards(np.asarray(base_xy), T0[:2, 3], deg)
        path = push_path(current, T0, goal, poses, obj, run_up, lean=lean)
        if path is not None and push_blocked(path[1], others) is None and reaches(path):
            return path, deg
    return None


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
