"""TP-GMM on textbook cases: Gaussian product, GMR with one frame, two-frame generalization."""

from __future__ import annotations

import json

import numpy as np
import pytest

from handlfd.errors import HandlfdError
from handlfd.generalization.tpgmm import TPGMM, Frame, gaussian_product


def rot2(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def test_product_of_two_1d_gaussians_is_the_textbook_formula() -> None:
    m, c = gaussian_product([np.array([1.0]), np.array([4.0])], [np.eye(1) * 1.0, np.eye(1) * 2.0])
    # precision-weighted: var = (1/1 + 1/2)^-1 = 2/3, mean = var * (1/1 * 1 + 1/2 * 4) = 2
    assert c[0, 0] == pytest.approx(2 / 3)
    assert m[0] == pytest.approx(2.0)


def test_with_one_identity_frame_it_is_gmm_regression() -> None:
    rng = np.random.default_rng(0)
    demos = []
    for _ in range(4):
        t = np.linspace(0.0, 2.0, 120)
        x = np.column_stack([np.sin(np.pi * t), 0.5 * t]) + rng.normal(0, 0.002, (120, 2))
        demos.append((t, x))
    frames = [[Frame(np.eye(2), np.zeros(2))] for _ in demos]
    model = TPGMM.fit(demos, frames, n_components=8)
    t, x = model.reproduce(frames[0], n_samples=50)
    truth = np.column_stack([np.sin(np.pi * t), 0.5 * t])
    assert np.abs(x - truth).max() < 0.05
    assert model.priors.sum() == pytest.approx(1.0)


def _reach(start: np.ndarray, goal: np.ndarray, angle: float, n: int = 100):  # type: ignore[no-untyped-def]
    """A reach from ``start`` to ``goal`` with a bump to the side (the 'shape' of the skill)."""
    s = np.linspace(0.0, 1.0, n)
    blend = 3 * s**2 - 2 * s**3
    line = start + blend[:, None] * (goal - start)
    d = (goal - start) / np.linalg.norm(goal - start)
    side = np.array([-d[1], d[0]])
    return s * 1.5, line + (0.1 * np.sin(np.pi * s))[:, None] * side


def _frames(start: np.ndarray, goal: np.ndarray) -> list[Frame]:
    d = goal - start
    R = rot2(float(np.arctan2(d[1], d[0])))
    return [Frame(R, start), Frame(R, goal)]


def test_two_frames_generalize_to_new_start_and_goal() -> None:
    rng = np.random.default_rng(1)
    demos, frames = [], []
    for _ in range(6):
        start = rng.uniform(-0.3, 0.3, 2)
        goal = start + rot2(rng.uniform(-np.pi, np.pi)) @ np.array([rng.uniform(0.4, 0.6), 0.0])
        t, x = _reach(start, goal, 0.0)
        demos.append((t, x + rng.normal(0, 0.001, x.shape)))
        frames.append(_frames(start, goal))
    model = TPGMM.fit(demos, frames, n_components=6)
    for _ in range(5):  # held-out placements
        start = rng.uniform(-0.3, 0.3, 2)
        goal = start + rot2(rng.uniform(-np.pi, np.pi)) @ np.array([0.5, 0.0])
        _, x = model.reproduce(_frames(start, goal), n_samples=100)
        _, truth = _reach(start, goal, 0.0)
        assert np.linalg.norm(x[0] - start) < 0.01
        assert np.linalg.norm(x[-1] - goal) < 0.01
        assert np.abs(x - truth).max() < 0.03  # the bump goes to the correct side


def test_moving_every_frame_together_moves_the_result() -> None:
    rng = np.random.default_rng(2)
    demos, frames = [], []
    for _ in range(5):
        start = rng.uniform(-0.2, 0.2, 2)
        goal = start + rot2(rng.uniform(-1, 1)) @ np.array([0.5, 0.0])
        demos.append(_reach(start, goal, 0.0))
        frames.append(_frames(start, goal))
    model = TPGMM.fit(demos, frames, n_components=5)
    start, goal = np.array([0.1, 0.0]), np.array([0.5, 0.2])
    _, x = model.reproduce(_frames(start, goal))
    R, b = rot2(0.7), np.array([0.3, -0.2])
    _, y = model.reproduce(_frames(R @ start + b, R @ goal + b))
    np.testing.assert_allclose(y, x @ R.T + b, atol=1e-8)


def test_bad_inputs_get_clear_errors() -> None:
    t = np.linspace(0, 1, 5)
    x = np.zeros((5, 2))
    with pytest.raises(HandlfdError, match="needs at least"):
        TPGMM.fit([(t, x)], [[Frame(np.eye(2), np.zeros(2))]], n_components=5)
    with pytest.raises(HandlfdError, match="one list of task frames"):
        TPGMM.fit([(t, x)], [], n_components=1)


def test_learn_writes_a_task_model_that_reproduces_its_demonstrations(tmp_path, capsys) -> None:
    from handlfd.cli import main
    from handlfd.generalization.tpgmm import load_task_model, segment_data
    from handlfd.synth import synthesize
    from handlfd.workflow import process

    recs = []
    for seed in (31, 32, 33, 34):
        syn = synthesize("pick_up@3,place", seed=seed, noise="realistic", hand_rate_hz=30)
        syn.write(tmp_path / f"rec{seed}")
        recs.append(syn)
    args = [str(tmp_path / f"rec{s}") for s in (31, 32, 33, 34)]
    assert main(["learn", *args, "--out", str(tmp_path / "model")]) == 0
    steps = load_task_model(tmp_path / "model")
    assert [s.skill for s in steps] == ["pick_up", "move_with", "place", "move_to"]
    assert steps.recordings == tuple(args)
    # The grasp approach reaches where the demonstrator grasped, from each demo's own frames.
    demo = process(recs[0].recording).demonstration
    seg = next(s for s in recs[0].labels if s.skill == "pick_up")
    _, p, frames = segment_data(demo, seg)
    _, x = steps[0].model.reproduce(frames)
    assert np.linalg.norm(x[-1] - p[-1]) < 0.01

    # adapt --model: the TP-GMMs generalize beside the DMPs, end points reported per step.
    run = tmp_path / "moved"
    move = ["--move", "3=0.04,-0.03,15"]
    assert (
        main(["adapt", args[0], *move, "--model", str(tmp_path / "model"), "--out", str(run)]) == 0
    )
    events = json.loads((run / "execution.json").read_text())["events"]
    report = next(e for e in events if e["event"] == "tpgmm goal errors")["segments"]
    assert [s["skill"] for s in report] == ["pick_up", "move_with", "place", "move_to"]
    # The grasp follows the moved cube and the place target stays: both ends agree with eq. 3.7
    # (measured 4.5 and 4.9 mm). Rises end where the TP-GMM's frames put them, not at eq. 3.7's
    # reference-frame goals (27-41 mm apart), so they are not compared.
    assert report[0]["goal_error_m"] < 0.015
    assert report[2]["goal_error_m"] < 0.015
    assert "TP-GMM end points" in capsys.readouterr().out

    # --motion tpgmm: the TP-GMM paths drive the robot, from the executor's start; their end
    # is the model's (the human's grasp), and the source says how far it is from where the
    # object's frame puts it (the executor bends the path onto its own goal).
    from handlfd import workflow
    from handlfd.generalization.tpgmm import tpgmm_motions

    program = workflow.teach(workflow.read(tmp_path / "rec31")).program
    moved = program.relocated({3: (0.04, -0.03, 15.0)})
    source = tpgmm_motions(steps, moved)
    start, goal = moved.start_tcp, moved.start_tcp.copy()
    goal[:3, 3] = moved.objects[3][:3, 3] + [0.0, 0.0, 0.06]
    t, T, end_error = source(0, start, goal)
    np.testing.assert_allclose(T[0], start, atol=1e-9)
    np.testing.assert_allclose(T[-1, :3, :3], goal[:3, :3], atol=1e-9)
    assert np.linalg.norm(T[-1, :3, 3] - moved.objects[3][:3, 3]) < 0.05  # at the cube
    assert 0.0 <= end_error < 0.015
    assert t[-1] == pytest.approx(steps[0].model.duration_s)
    run = tmp_path / "tp"
    args_tp = [*move, "--model", str(tmp_path / "model"), "--motion", "tpgmm", "--out", str(run)]
    assert main(["adapt", args[0], *args_tp]) == 0
    execution = json.loads((run / "execution.json").read_text())
    assert execution["success"] and execution["mode"] == "program (tpgmm motions)"
    # What each step ran is reported; the grasp approach ran the TP-GMM.
    ran = {st["what"]: st for st in execution["steps"]}
    assert ran["pick up cube 3"]["motion"] in ("tpgmm", "tpgmm (corrected)"), ran
    assert ran["pick up cube 3"]["generated_end_error_m"] < 0.015
    assert all(st["reached"] for st in execution["steps"])

    assert main(["learn", args[0], "--out", str(tmp_path / "m1")]) == 2
    assert "at least two demonstrations" in capsys.readouterr().err
    other = synthesize("push@3", seed=35, noise="realistic", hand_rate_hz=30)
    other.write(tmp_path / "push")
    assert main(["learn", args[0], str(tmp_path / "push"), "--out", str(tmp_path / "m2")]) == 2
    assert "another task" in capsys.readouterr().err
    assert not (tmp_path / "m2").exists()
