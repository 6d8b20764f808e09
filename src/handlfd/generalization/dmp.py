"""Cartesian dynamic movement primitives per segment (thesis 3.9), with movement_primitives.

One DMP (position + orientation quaternion) is learned from each segment of a
demonstration; configured with a new start or goal it generalises the motion,
e.g. to the grasp pose of a relocated object (thesis eq. 3.7). Quaternions are
(x, y, z, w) in handlfd and (w, x, y, z) inside movement_primitives: converted
here only. Integration: the ``euler-cython`` step (0.3 mm vs 2.3 mm for the
default RK4 on a 3 s reach, measured); segments may end moving (a rise that
blends into the next travel), so the final velocity is imitated too.

A DMP starts from rest: a segment the human entered already moving is
reproduced with its shape but without that initial speed (the first
centimetres differ).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.geometry import pq_from_transform
from handlfd.skills.params import StepMotion

if TYPE_CHECKING:
    from handlfd.processing import Demonstration
    from handlfd.recording import Labels
    from handlfd.skills.program import Program

FloatArray = NDArray[np.float64]

N_WEIGHTS = 20
DMP_DT = 0.01
#: Internal Euler step [s]: 2 ms instead of movement_primitives' 1 ms halves the time; the
#: end points move by at most 0.2 mm (measured on scenarios 2 and 4).
INT_DT = 0.002
#: Ridge on the forcing-term weights. Unregularized, a short segment (0.63 s, 20 samples at
#: 30 Hz, HMM-cut) got weights of 1e6 and a reproduction 4.2 m off; 1e-7 keeps it within
#: 1.3 mm; relocated goals within 3.6 mm (3.5 unregularized, 6.1 with 1e-5; bench seeds 9700).
REGULARIZATION = 1e-7


def _require() -> Any:
    from handlfd.extras import require

    return require("movement_primitives.dmp", "sim", "learning DMPs").CartesianDMP


def _to_mp(p: FloatArray, q_xyzw: FloatArray) -> FloatArray:
    q = np.asarray(q_xyzw, dtype=np.float64)
    return np.concatenate([np.asarray(p, dtype=np.float64), q[..., [3, 0, 1, 2]]], axis=-1)


class _TabulatedForcingTerm:
    """A forcing term evaluated once, vectorized, on the integrator's time grid.

    movement_primitives' integrators ask for ``phase(t)`` and ``forcing_term(z)`` at every
    internal step (int_dt = 1 ms), each a small numpy call; here ``phase`` passes the time
    through and ``forcing_term`` looks it up, which makes generation ~2x faster with the
    same result (the grid is the integrator's own).
    """

    def __init__(self, term: Any, duration: float, step: float) -> None:
        self.step = step
        grid = np.arange(0.0, duration + 0.05 + step, step)
        values = term.forcing_term(term.phase(grid))  # (n_dims, n)
        self.columns = [np.ascontiguousarray(values[:, i]) for i in range(grid.size)]

    def phase(self, t: float) -> float:
        return t

    def forcing_term(self, t: float) -> FloatArray:
        i = int(t / self.step + 0.5)
        return self.columns[min(max(i, 0), len(self.columns) - 1)]


@contextmanager
def _tabulated_forcing(dmp: Any) -> Iterator[None]:
    saved = dmp.forcing_term_pos, dmp.forcing_term_rot
    duration = float(dmp.execution_time_)
    dmp.forcing_term_pos = _TabulatedForcingTerm(saved[0], duration, dmp.int_dt)
    dmp.forcing_term_rot = _TabulatedForcingTerm(saved[1], duration, dmp.int_dt)
    try:
        yield
    finally:
        dmp.forcing_term_pos, dmp.forcing_term_rot = saved


@dataclass
class SegmentDMP:
    """The DMP of one segment and the demonstration it was learned from (times from 0)."""

    skill: str
    object: int | None
    t: FloatArray  # (n,)
    p: FloatArray  # (n, 3) [m]
    q: FloatArray  # (n, 4) (x, y, z, w)
    dmp: Any

    def generate(
        self,
        start: FloatArray | None = None,
        goal: FloatArray | None = None,
        *,
        compiled: bool = True,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Times (m,), positions (m, 3), quaternions (m, 4) from ``start`` to ``goal`` (4x4).

        ``compiled=False`` integrates with movement_primitives' pure-Python Euler steps (same
        result, the benchmark's baseline).
        """
        y0 = _to_mp(self.p[0], self.q[0])
        g = _to_mp(self.p[-1], self.q[-1])
        if start is not None:
            ps, qs = pq_from_transform(start)
            y0 = _to_mp(ps, qs if np.dot(qs, self.q[0]) >= 0 else -qs)
        if goal is not None:
            pg, qg = pq_from_transform(goal)
            g = _to_mp(pg, qg if np.dot(qg, self.q[-1]) >= 0 else -qg)
        self.dmp.configure(start_y=y0, goal_y=g)
        # A run time a hair short of the duration (a multiple of DMP_DT, see learn_dmp):
        # movement_primitives samples np.arange(0, run_t + dt, dt), which for a duration of
        # 0.8000000000000007 s ran one 10 ms step past the end (5 mm at 0.5 m/s).
        run_t = float(self.dmp.execution_time_) - 1e-6 * DMP_DT
        if compiled:
            with _tabulated_forcing(self.dmp):
                T, Y = self.dmp.open_loop(
                    run_t=run_t, step_function="euler-cython", quaternion_step_function="cython"
                )
        else:
            T, Y = self.dmp.open_loop(
                run_t=run_t, step_function="euler", quaternion_step_function="python"
            )
        q = Y[:, [4, 5, 6, 3]]
        return T, Y[:, :3].copy(), q / np.linalg.norm(q, axis=1, keepdims=True)


def on_output_grid(t: FloatArray) -> FloatArray:
    """Times from 0, stretched by under 5 ms so that they end on a multiple of DMP_DT (the
    DMP's output then ends exactly at its duration, and the integrator's steps divide it)."""
    t = np.asarray(t, dtype=np.float64) - float(t[0])
    if t.size < 2 or t[-1] <= 0:
        return t
    steps = max(1, int(round(t[-1] / DMP_DT)))
    return t * (steps * DMP_DT / t[-1])


def learn_dmp(t: FloatArray, p: FloatArray, q: FloatArray, n_weights: int = N_WEIGHTS) -> Any:
    """A CartesianDMP imitating positions (n, 3) and quaternions (n, 4; x y z w) over ``t``
    (re-timed by :func:`on_output_grid`)."""
    CartesianDMP = _require()
    t = np.asarray(t, dtype=np.float64)
    if t.size < 3 or t[-1] - t[0] <= 0:
        raise HandlfdError("a DMP needs a segment of at least 3 samples and a positive duration.")
    t = on_output_grid(t)
    q = np.array(q, dtype=np.float64)
    signs = np.cumprod(
        np.concatenate([[1.0], np.where(np.sum(q[1:] * q[:-1], axis=1) < 0, -1.0, 1.0)])
    )
    q *= signs[:, None]
    dmp = CartesianDMP(
        execution_time=float(t[-1]), dt=DMP_DT, n_weights_per_dim=n_weights, int_dt=INT_DT
    )
    dmp.imitate(
        t, _to_mp(p, q), regularization_coefficient=REGULARIZATION, allow_final_velocity=True
    )
    return dmp


def segment_span(t: FloatArray, seg: Any) -> tuple[int, int]:
    """First and last sample (inclusive) of a segment on the time base ``t``: >= 3 samples."""
    a = int(np.clip(np.searchsorted(t, seg.start), 0, t.size - 3))
    b = int(np.clip(np.searchsorted(t, seg.end), a + 2, t.size - 1))
    return a, b


def learn_segment_dmps(demo: Demonstration, labels: Labels) -> list[SegmentDMP]:
    """One DMP per segment of a processed demonstration."""
    out = []
    t = demo.t
    for seg in labels:
        a, b = segment_span(t, seg)
        tt, p, q = (
            on_output_grid(t[a : b + 1]),
            demo.p_ref_tcp[a : b + 1],
            demo.q_ref_tcp[a : b + 1],
        )
        out.append(SegmentDMP(str(seg.skill), seg.object, tt, p, q, learn_dmp(tt, p, q)))
    return out


def step_motion(seg: SegmentDMP) -> StepMotion:
    """A segment's DMP as a program step's motion: duration, weights, start and goal (as
    saved: positions to 6 decimals, quaternions to 6, weights to 4)."""
    from handlfd.geometry import transform_from_pq

    def pose(p: FloatArray, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        pp, qq = pq_from_transform(transform_from_pq(p, q))
        return np.round(pp, 6), np.round(qq, 6)

    return StepMotion(
        round(float(seg.dmp.execution_time_), 6),
        int(seg.dmp.n_weights_per_dim),
        *pose(seg.p[0], seg.q[0]),
        *pose(seg.p[-1], seg.q[-1]),
        np.round(seg.dmp.get_weights(), 4),
    )


def motion_json(seg: SegmentDMP) -> dict[str, Any]:
    """A segment's DMP as a program step's ``motion`` JSON object."""
    return step_motion(seg).to_json()


def dmp_from_motion(
    skill: str, obj: int | None, motion: StepMotion | Any, where: str = "step"
) -> SegmentDMP:
    """The :class:`SegmentDMP` a program step's motion describes (given as a
    :class:`StepMotion` or its JSON object: a clear error if bad)."""
    CartesianDMP = _require()
    if not isinstance(motion, StepMotion):
        motion = StepMotion.from_json(motion, where)
    dmp = CartesianDMP(
        execution_time=motion.duration_s,
        dt=DMP_DT,
        n_weights_per_dim=motion.n_weights,
        int_dt=INT_DT,
    )
    dmp.set_weights(np.array(motion.weights))
    p0, p1 = motion.start_position, motion.goal_position
    q0 = motion.start_quaternion / np.linalg.norm(motion.start_quaternion)
    q1 = motion.goal_quaternion / np.linalg.norm(motion.goal_quaternion)
    if np.dot(q0, q1) < 0:
        q1 = -q1
    return SegmentDMP(
        skill, obj, np.array([0.0, motion.duration_s]), np.stack([p0, p1]), np.stack([q0, q1]), dmp
    )


def attach_motions(program: Program, demo: Demonstration, labels: Labels) -> list[SegmentDMP]:
    """Learn each segment's DMP and store it in the program's steps (their ``motion``)."""
    from dataclasses import replace

    dmps = learn_segment_dmps(demo, labels)
    program.steps[:] = [
        replace(step, motion=step_motion(seg))
        for step, seg in zip(program.steps, dmps, strict=True)
    ]
    return dmps


def program_dmps(program: Program) -> list[SegmentDMP | None]:
    """The DMP of every step that has a motion (None where it has none)."""
    return [
        dmp_from_motion(s.skill, s.object, s.motion, f"program step {i + 1}")
        if s.motion is not None
        else None
        for i, s in enumerate(program.steps)
    ]


def dmp_motions(program: Program, rate_hz: float = 30.0) -> Any:
    """A motion source for the executor: step ``i``'s DMP from ``start`` to ``goal`` (4x4).

    Returns ``(t, T)`` sampled at ``rate_hz`` (its end as the DMP made it), or None for a
    step without a DMP.
    """
    from handlfd.geometry import transform_from_pq

    dmps = program_dmps(program)

    def source(i: int, start: FloatArray, goal: FloatArray) -> Any:
        seg = dmps[i] if i < len(dmps) else None
        if seg is None:
            return None
        t, p, q = seg.generate(start=start, goal=goal)
        n = max(3, int(round(t[-1] * rate_hz)) + 1)
        idx = np.unique(np.linspace(0, t.size - 1, n).round().astype(int))
        # As generated: the executor checks its end against the goal (a DMP converges to
        # within a millimetre) and bends it onto the goal exactly.
        return t[idx], transform_from_pq(p[idx], q[idx])

    return source


#: Columns of segments in dmp.png: up to four, each segment's position above its angles.
DMP_PLOT_COLUMNS = 4
#: The Euler XYZ angles' names in dmp.png, by axis.
ANGLE_NAMES = ("roll (x)", "pitch (y)", "yaw (z)")


def dmp_figure(items: list[tuple[SegmentDMP, tuple[FloatArray, FloatArray, FloatArray]]]) -> Any:
    """The figure of :func:`plot_dmps`: for each segment its demonstrated (grey) and
    generated positions [m] and Euler XYZ angles [deg] over time [s], up to
    :data:`DMP_PLOT_COLUMNS` segments a row, one legend for all."""
    from handlfd.geometry import euler_xyz_from_matrix, matrix_from_quat
    from handlfd.processing.plots import _plt

    plt = _plt()
    n = max(len(items), 1)
    cols = min(n, DMP_PLOT_COLUMNS)
    rows = -(-n // cols)
    fig, axes = plt.subplots(
        2 * rows, cols, figsize=(3.6 * cols + 0.6, 4.4 * rows + 0.9), squeeze=False
    )
    colours = ("C0", "C1", "C2")
    for i, (seg, (T, p, q)) in enumerate(items):
        top, bottom = axes[2 * (i // cols), i % cols], axes[2 * (i // cols) + 1, i % cols]
        e0 = np.degrees(np.unwrap(euler_xyz_from_matrix(matrix_from_quat(seg.q)), axis=0))
        e1 = np.degrees(np.unwrap(euler_xyz_from_matrix(matrix_from_quat(q)), axis=0))
        for c in range(3):
            top.plot(seg.t, seg.p[:, c], color="0.65", lw=2.2)
            top.plot(T, p[:, c], color=colours[c], lw=1.1)
            bottom.plot(seg.t, e0[:, c], color="0.65", lw=2.2)
            bottom.plot(T, e1[:, c], color=colours[c], lw=1.1)
        where = "" if seg.object is None else f" (object {seg.object})"
        top.set_title(f"segment {i + 1}: {seg.skill}{where}", fontsize=9)
        top.set_ylabel("position [m]", fontsize=8)
        bottom.set_ylabel("Euler XYZ [deg]", fontsize=8)
        bottom.set_xlabel("time [s]", fontsize=8)
        for ax in (top, bottom):
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
    for j in range(len(items), rows * cols):  # the empty places of the last row
        axes[2 * (j // cols), j % cols].set_visible(False)
        axes[2 * (j // cols) + 1, j % cols].set_visible(False)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color="0.65", lw=2.2, label="demonstrated")] + [
        Line2D([], [], color=colours[c], lw=1.1, label=f"generated {'xyz'[c]} / {ANGLE_NAMES[c]}")
        for c in range(3)
    ]
    fig.legend(handles=handles, loc="upper center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.5 / fig.get_figheight()))
    return fig


def plot_dmps(
    items: list[tuple[SegmentDMP, tuple[FloatArray, FloatArray, FloatArray]]], path: Any
) -> None:
    """Demonstrated (grey) vs generated positions and Euler angles of every segment's DMP
    (thesis figs. 3.32-3.33), into the PNG ``path``."""
    from handlfd.processing.plots import _plt

    fig = dmp_figure(items)
    fig.savefig(path, dpi=90)
    _plt().close(fig)
