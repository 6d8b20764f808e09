"""Real MuJoCo physics: the simulated iiwa grasps, lifts, places, stacks and pushes cubes."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
mujoco = pytest.importorskip("mujoco", reason="simulation tests need the sim extra (MuJoCo)")

from handlfd.geometry import rot_z  # noqa: E402
from handlfd.simulation.events import Waited  # noqa: E402
from handlfd.simulation.ik import IKSolver, UnreachableError  # noqa: E402
from handlfd.simulation.scene import HOME_Q, SceneConfig, build_model  # noqa: E402
from handlfd.synth import synthesize  # noqa: E402
from handlfd.workflow import process, simulate  # noqa: E402

POS_TOL_M = 1e-3
ROT_TOL_DEG = 1.0
PLACE_TOL_M = 0.02


def test_ik_reaches_targets_within_1mm_1deg() -> None:
    model = build_model(SceneConfig(base_xyz=(-0.32, 0.0, 0.0)), {})
    ik = IKSolver(model)
    rng = np.random.default_rng(0)
    for _ in range(20):
        T = np.eye(4)
        T[:3, :3] = rot_z(rng.uniform(-1.5, 1.5)) @ np.diag([1.0, -1.0, -1.0])
        T[:3, 3] = [rng.uniform(0.15, 0.45), rng.uniform(-0.2, 0.2), rng.uniform(0.03, 0.3)]
        ik.set_arm(HOME_Q)
        _, e_p, e_r = ik.solve(T)
        assert e_p < POS_TOL_M and np.degrees(e_r) < ROT_TOL_DEG


class CubeLog:
    """Video-callback stand-in: logs the cubes' positions at 30 Hz of simulated time."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.p: dict[str, list[np.ndarray]] = {}

    def __call__(self, model, data) -> None:  # type: ignore[no-untyped-def]
        self.t.append(float(data.time))
        for b in range(model.nbody):
            name = model.body(b).name
            if name.startswith("cube"):
                self.p.setdefault(name, []).append(data.xpos[b].copy())


def _run(sequence: str, seed: int, objects: list[int]):  # type: ignore[no-untyped-def]
    syn = synthesize(sequence, seed=seed, noise="clean", hand_rate_hz=30, objects=objects)
    demo = process(syn.recording).demonstration
    log = CubeLog()
    result = simulate(demo, syn.labels, video=log)
    return syn, demo, result, log


def test_a_grasped_cube_is_lifted_and_placed() -> None:
    syn, demo, result, log = _run("pick_up@3,place", seed=21, objects=[3, 4, 6])
    z = np.array(log.p["cube3"])[:, 2]
    assert z.max() - z[0] >= 0.05  # lifted at least 5 cm while grasped
    assert result.objects["3"]["error_m"] < PLACE_TOL_M
    assert result.success
    assert any(isinstance(e, Waited) and e.wait_for == "grasp" and e.secure for e in result.events)
    _check_schema(result)
    _check_state(result, log)


def _check_state(result, log: CubeLog) -> None:  # type: ignore[no-untyped-def]
    """robot_state.npz's arrays: a row per control step, at the commands' times; the cubes
    where the video callback saw them at its frames; the arm near its commands."""
    state = result.state
    assert np.array_equal(state["t"], result.joint_trajectory[:, 0])
    frames = np.searchsorted(state["t"], log.t)
    assert np.array_equal(state["t"][frames], log.t)
    for k, m in enumerate(state["object_ids"]):
        assert np.allclose(state["p_obj"][frames, k], log.p[f"cube{m}"], atol=1e-9)
    assert np.allclose(np.linalg.norm(state["q_tcp"], axis=1), 1.0)
    assert np.all(np.sum(state["q_tcp"][1:] * state["q_tcp"][:-1], axis=1) > 0)  # continuous
    assert np.median(np.abs(state["q_arm"] - result.joint_trajectory[:, 1:8])) < 0.01
    assert str(state["robot_xml"]) == ""


def test_a_stack_stands() -> None:
    syn, demo, result, log = _run("pick_up@4,stack@4:3", seed=22, objects=[3, 4, 6])
    top, bottom = np.array(log.p["cube4"][-1]), np.array(log.p["cube3"][-1])
    assert top[2] - bottom[2] == pytest.approx(0.06, abs=0.01)
    assert np.linalg.norm(top[:2] - bottom[:2]) < PLACE_TOL_M
    assert result.success


def test_a_pushed_cube_moves_in_the_pushed_direction() -> None:
    syn, demo, result, log = _run("push@6", seed=23, objects=[3, 4, 6])
    k = list(syn.truth.object_ids).index(6)
    wanted = syn.truth.p_ref_obj[-1, k, :2] - syn.truth.p_ref_obj[0, k, :2]
    path = np.array(log.p["cube6"])
    moved = path[-1, :2] - path[0, :2]
    cos = float(np.dot(moved, wanted) / (np.linalg.norm(moved) * np.linalg.norm(wanted)))
    assert cos > 0.95
    assert abs(np.linalg.norm(moved) - np.linalg.norm(wanted)) < PLACE_TOL_M
    assert result.success


def test_replay_runs_and_is_reported() -> None:
    syn = synthesize(
        "pick_up@3,place", seed=24, noise="realistic", hand_rate_hz=15, objects=[3, 5, 6]
    )
    demo = process(syn.recording).demonstration
    result = simulate(demo, mode="replay")
    assert result.mode == "replay" and result.path_length_m > 0.3
    assert result.correction_path_m == 0.0  # a replay corrects nothing
    assert set(result.objects) == {"3", "5", "6"}
    assert result.joint_trajectory.shape[1] == 9
    _check_schema(result)


def _check_schema(result) -> None:  # type: ignore[no-untyped-def]
    """execution.json as written (through JSON) against its schema."""
    import json

    jsonschema = pytest.importorskip("jsonschema")
    from handlfd.simulation.executor import execution_schema

    jsonschema.validate(json.loads(json.dumps(result.to_json())), execution_schema())


def test_an_unreachable_pose_is_a_clear_error() -> None:
    syn = synthesize("pick_up@3,place", seed=25, noise="clean", objects=[3, 5, 6])
    demo = process(syn.recording).demonstration
    with pytest.raises(UnreachableError, match="out of the arm's reach"):
        simulate(
            demo, mode="segmented", labels=syn.labels, scene=SceneConfig(base_xyz=(1.6, 1.6, 0.0))
        )


def test_another_arm_from_an_mjcf_file_gets_the_gripper(tmp_path) -> None:
    """A Menagerie-style arm: its own joint names, an attachment site, no gripper, no servos."""
    import re
    from importlib import resources

    text = resources.files("handlfd.simulation").joinpath("assets", "iiwa14.xml").read_text()
    start = text.index('<body name="gripper"')
    end = text.index("</body>", text.index('<site name="tcp"')) + len("</body>")
    text = text[:start] + '<site name="attachment_site" pos="0 0 0.045"/>' + text[end:]
    text = re.sub(r"<actuator>.*</actuator>", "", text, flags=re.S)
    text = re.sub(r'name="joint(\d)"', r'name="arm_a\1"', text)
    arm = tmp_path / "my_arm.xml"
    arm.write_text(text)
    syn = synthesize("pick_up@3,place", seed=26, noise="clean", hand_rate_hz=30, objects=[3, 5])
    demo = process(syn.recording).demonstration
    result = simulate(
        demo, mode="segmented", labels=syn.labels, scene=SceneConfig(robot_xml=str(arm))
    )
    assert result.success, result.objects
    assert str(result.state["robot_xml"]) == str(arm)  # the export cannot render it again
    with pytest.raises(Exception, match="no flange site"):
        simulate(
            demo,
            mode="segmented",
            labels=syn.labels,
            scene=SceneConfig(robot_xml=str(arm), flange_site="nowhere"),
        )


def test_a_locate_straight_after_a_stack_leaves_the_stack_standing() -> None:
    # stack -> locate with no rise between (the grammar allows it): the fingers must leave the
    # released cube open, and the glide over the lower cube must pass over the one now on it.
    from handlfd.simulation.executor import simulate_program
    from handlfd.skills.program import Program, program_from_demonstration

    syn = synthesize(
        "pick_up@4,stack@4:3,locate@3", seed=25, noise="clean", hand_rate_hz=30, objects=[3, 4, 6]
    )
    demo = process(syn.recording).demonstration
    program = program_from_demonstration(demo, syn.labels)
    skills = [s.skill for s in program.steps]
    j = skills.index("stack")
    assert skills[j + 1 : j + 3] == ["move_to", "locate"]
    steps = [s for i, s in enumerate(program.steps) if i != j + 1]
    program = Program(program.objects, steps, program.start_tcp, "edited", {})
    program.check()
    log = CubeLog()
    result = simulate_program(program, video=log)
    top, bottom = np.array(log.p["cube4"][-1]), np.array(log.p["cube3"][-1])
    assert top[2] - bottom[2] == pytest.approx(0.06, abs=0.01)
    assert np.linalg.norm(top[:2] - bottom[:2]) < PLACE_TOL_M
    assert result.success


def test_a_push_beside_a_moved_stack_turns_the_palm_and_leaves_the_stack_standing() -> None:
    # Relocating cube 7 puts the stack (6 on 7) 8 cm beside where the push of cube 5 starts:
    # a palm across the push would clip the upper cube (seen in bench_relocation).
    from handlfd.simulation.executor import simulate_program
    from handlfd.skills.program import program_from_demonstration

    syn = synthesize("scenario3", seed=12201, noise="realistic", hand_rate_hz=15)
    demo = process(syn.recording).demonstration
    program = program_from_demonstration(demo, syn.labels)
    assert [s.skill for s in program.steps][2:5] == ["stack", "move_to", "push"]
    moved = program.relocated({7: (-0.0975, 0.1444, 14.5)})
    result = simulate_program(moved)
    assert result.success, {k: v["error_m"] for k, v in result.objects.items()}
    assert result.objects["6"]["final_position"][2] > 0.1  # still on top of cube 7


def test_success_reads_a_demonstrated_stack_at_the_height_a_cube_rests_at() -> None:
    """Harsh noise at 4 Hz, seed 488001: cube 7, stacked and hidden under the hand, ends the
    demonstration 2.1 cm too low (9.9 cm for 12); the robot stacked it right and the run
    failed on that height."""
    from handlfd.segmentation.api import segment_demonstration
    from handlfd.synth import synthesize

    syn = synthesize("scenario1", seed=488001, noise="harsh", hand_rate_hz=4)
    demo = process(syn.recording).demonstration
    k = demo.object_index(7)
    assert abs(demo.p_ref_obj[-1, k, 2] - 0.12) > 0.015  # the camera's height is off
    labels = segment_demonstration(demo)
    result = simulate(demo, labels)
    assert result.objects["7"]["expected_position"][2] == pytest.approx(0.12)
    assert result.success, result.objects


def test_success_reads_a_demonstrated_stack_on_the_cubes_under_it() -> None:
    """Harsh noise at 15 Hz, seed 590000 of the unseen-recordings bench: cube 5's marker
    is lost while the hand lowers it onto cube 4, and it ends the demonstration 4.3 cm
    above its place, nearer two cubes up than one. With one cube under it, it rests one up:
    the robot stacked it right and the run failed on that height."""
    from handlfd.segmentation.api import segment_demonstration
    from handlfd.simulation.result import _at_rest
    from handlfd.synth import synthesize

    # Each height the nearest a cube can rest at on what is under it.
    p = np.array([[0.3, 0.1, 0.05], [0.31, 0.1, 0.17], [0.3, 0.3, 0.17], [0.0, 0.0, np.nan]])
    np.testing.assert_allclose(_at_rest(p)[:, 2], [0.06, 0.12, 0.06, np.nan])
    p[2] = [0.3, 0.11, 0.25]  # on the other two
    np.testing.assert_allclose(_at_rest(p)[:, 2], [0.06, 0.12, 0.18, np.nan])

    syn = synthesize("scenario1", seed=590000, noise="harsh", hand_rate_hz=15)
    demo = process(syn.recording).demonstration
    # The processing now carries the lost cube until the fingers open over the stack
    # (0.131 m); it left it where the hand was lowest, 0.163 m: put it back up there.
    k = demo.object_index(5)
    lost = demo.t > np.nanmax(syn.recording.frame_t[:, 5])
    assert abs(demo.p_ref_obj[-1, k, 2] - 0.12) < 0.015
    demo.p_ref_obj[lost, k, 2] += 0.163 - demo.p_ref_obj[-1, k, 2]
    assert demo.p_ref_obj[-1, k, 2] > 0.155  # nearer 0.18 than 0.12
    result = simulate(demo, segment_demonstration(demo))
    truth = syn.truth.p_ref_obj[-1, list(syn.truth.object_ids).index(5)]
    assert truth[2] == pytest.approx(0.12, abs=0.002)
    assert result.objects["5"]["expected_position"][2] == pytest.approx(0.12)
    assert result.success, result.objects
