"""Obstacle clearance: distances, via-point lifts, and a moved cube in the way of a motion."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco", reason="clearance needs the sim extra (mujoco)")

from handlfd.geometry import invert_transform, rot_z, transform_from_Rp
from handlfd.simulation.clearance import (
    CLEARANCE_M,
    END_ZONE_M,
    ClearanceModel,
    claim_weights,
    keep_clear,
)
from handlfd.simulation.events import Clearance

DOWN = np.diag([1.0, -1.0, -1.0])  # TCP approach axis pointing down, fingers along y


def _cube(x: float, y: float, yaw_deg: float = 0.0):
    return transform_from_Rp(rot_z(np.radians(yaw_deg)), np.array([x, y, 0.06]))


def test_distances_are_those_of_the_gripper_box_and_the_held_cube() -> None:
    model = ClearanceModel({3: _cube(0.5, 0.0)})
    # Fingertips 1.5 cm beyond the TCP: 5 cm above the top leaves 3.5 cm.
    above = transform_from_Rp(DOWN, np.array([0.5, 0.0, 0.11]))
    # Beside it, the palm's 3 cm half width along x: 0.5 + 0.03 + 0.03 + 0.01 -> 1 cm gap.
    beside = transform_from_Rp(DOWN, np.array([0.57, 0.0, 0.03]))
    np.testing.assert_allclose(model.distances(np.stack([above, beside])), [0.035, 0.01], atol=1e-6)
    # Holding a cube whose top is 2 cm above the TCP: its bottom hangs 4 cm below the TCP.
    grasp = transform_from_Rp(DOWN, np.array([0.0, 0.0, -0.02]))  # TCP in the cube's frame
    holding = ClearanceModel({3: _cube(0.5, 0.0)}, invert_transform(grasp))
    high = transform_from_Rp(DOWN, np.array([0.5, 0.0, 0.15]))
    np.testing.assert_allclose(holding.distances(high[None]), [0.15 - 0.04 - 0.06], atol=1e-6)


def test_a_path_through_a_cube_is_lifted_over_it_and_keeps_its_ends() -> None:
    model = ClearanceModel({3: _cube(0.5, 0.0, 30.0)})
    xs = np.linspace(0.3, 0.7, 60)
    path = np.stack([transform_from_Rp(DOWN, np.array([x, 0.0, 0.05])) for x in xs])
    t = np.linspace(0.0, 2.0, 60)
    assert model.distances(path).min() < 0.0  # straight through it (signed distance)
    cleared = keep_clear(t, path, model)
    assert cleared.T.shape == path.shape and np.array_equal(cleared.t, t)
    np.testing.assert_array_equal(cleared.T[[0, -1]], path[[0, -1]])
    assert cleared.least_m is not None and cleared.least_m >= CLEARANCE_M
    # Where it is required (outside the end zones), measured on a fine copy of the path.
    fine = np.linspace(0, 59, 600)
    p = np.stack([np.interp(fine, np.arange(60), cleared.T[:, 2, 3])])
    dense = np.repeat(path[:1], 600, axis=0)
    dense[:, 0, 3] = np.interp(fine, np.arange(60), xs)
    dense[:, 2, 3] = p[0]
    inside = claim_weights(dense[:, :3, 3], END_ZONE_M, END_ZONE_M) > 0.999
    assert model.distances(dense[inside]).min() >= CLEARANCE_M
    # Smooth: the lift has no steps (a via-point bump, not a jump).
    assert np.abs(np.diff(cleared.T[:, 2, 3])).max() < 0.02
    # A path that is already clear is not changed.
    high = path.copy()
    high[:, 2, 3] = 0.25
    np.testing.assert_array_equal(keep_clear(t, high, model).T, high)


@pytest.fixture(scope="module")
def demo_program():
    pytest.importorskip("movement_primitives", reason="DMP motions need movement-primitives")
    from handlfd import workflow
    from handlfd.cli import bundled_demo_path

    program = workflow.teach(workflow.read(bundled_demo_path())).program
    assert all(s.motion is not None for s in program.steps)
    return program


def _clearance_of(result, phase: str, obj: int) -> float:
    return min(
        e.least_m
        for e in result.events
        if isinstance(e, Clearance) and e.phase == phase and e.object == obj
    )


def test_a_moved_cube_in_the_way_of_the_next_motion_is_passed_with_2_cm(demo_program) -> None:
    """Cube 7 (never handled) moved next to cube 2: the demonstrated lift-off of cube 2, run
    as a DMP, swings over it. With the via-points the robot and the cube it carries keep
    2 cm from it (measured on the physics, all robot bodies); without, they do not
    (measured: 26.9 mm kept, 17.8 mm without)."""
    from handlfd.generalization.dmp import dmp_motions
    from handlfd.simulation.executor import simulate_program

    adapted = demo_program.relocated({7: (0.35, 0.10, 0.0)})
    kept = simulate_program(adapted, motions=dmp_motions(adapted), motion_name="dmp")
    assert kept.success, kept.objects
    assert _clearance_of(kept, "move_with", 2) >= CLEARANCE_M
    every = [e.least_m for e in kept.events if isinstance(e, Clearance)]
    assert min(every) >= CLEARANCE_M
    bare = simulate_program(
        adapted, motions=dmp_motions(adapted), motion_name="dmp", clearance_m=None
    )
    assert _clearance_of(bare, "move_with", 2) < CLEARANCE_M


def test_an_obstacle_a_locate_measured_is_as_large_as_measured() -> None:
    beside = transform_from_Rp(DOWN, np.array([0.57, 0.0, 0.03]))[None]
    cube = ClearanceModel({3: _cube(0.5, 0.0)})
    wide = ClearanceModel({3: _cube(0.5, 0.0)}, measured_half_m={3: 0.035})
    small = ClearanceModel({3: _cube(0.5, 0.0)}, measured_half_m={3: 0.02})
    np.testing.assert_allclose(cube.distances(beside) - wide.distances(beside), 0.005, atol=1e-6)
    np.testing.assert_allclose(small.distances(beside), cube.distances(beside))  # never smaller


def test_a_glide_near_the_table_is_raised_whole_until_clear() -> None:
    from handlfd.simulation.clearance import lifted_clear

    model = ClearanceModel({3: _cube(0.5, 0.0)})
    xs = np.linspace(0.38, 0.6, 40)  # starts beside the cube at 2.5 cm: the palm is in it
    z = np.where(np.abs(xs - 0.5) < 0.04, 0.085, 0.025)
    pts = [np.array([x, 0.0, h]) for x, h in zip(xs, z, strict=True)]
    path = np.stack([transform_from_Rp(DOWN, p) for p in pts])
    assert model.distances(path).min() < 0.0
    raised, least = lifted_clear(path, model)
    assert least >= CLEARANCE_M and model.distances(raised).min() >= CLEARANCE_M
    np.testing.assert_allclose(np.diff(raised[:, 2, 3]), np.diff(path[:, 2, 3]))  # same shape
    np.testing.assert_array_equal(raised[:, :2, 3], path[:, :2, 3])
