"""The motion's structure survives segmentation: every rise is its own move_to / move_with
segment and no segment spans two rises, on repetitive reach-close-rise cycles at an
object that never moves (real grasping experiments look like this) and on the benchmark
scenarios."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from handlfd.recording import Labels, Segment
from handlfd.segmentation.api import segment_demonstration
from handlfd.segmentation.metrics import height_swings, structure_problems
from handlfd.skills import default_skill_config
from handlfd.synth import SCENARIOS, noise_preset, synthesize
from handlfd.workflow import process

logging.getLogger("hmmlearn").setLevel(logging.ERROR)

CYCLES = 20


def _segment(syn) -> Labels:  # type: ignore[no-untyped-def]
    demo = process(syn.recording).demonstration
    return segment_demonstration(demo)


def _one_pair_per_cycle(labels: Labels) -> None:
    skills = [s.skill for s in labels]
    # An object that does not move is not held: touches (locate), not pick ups.
    assert not {"pick_up", "move_with", "place", "stack"} & set(skills), skills
    pairs = [
        (a.skill, b.skill)
        for a, b in zip(labels.segments[::2], labels.segments[1::2], strict=False)
    ]
    assert len(labels) == 2 * CYCLES, skills
    assert all(b == "move_to" and a in ("locate", "push") for a, b in pairs), pairs
    assert sum(a == "locate" for a, _ in pairs) >= CYCLES - 2, skills


@pytest.mark.parametrize(
    ("seed", "noise", "sparse"),
    [(5, "realistic", False), (6, "realistic", True), (7, "harsh", True)],
)
def test_reach_close_rise_cycles_give_one_pair_each(seed: int, noise: str, sparse: bool) -> None:
    model = noise_preset(noise).plus("sparse_markers") if sparse else noise_preset(noise)  # type: ignore[arg-type]
    syn = synthesize("reach_cycles", seed=seed, noise=model, hand_rate_hz=33, marker_rate_hz=33)
    if sparse:  # what a sparse marker set leaves of the hand
        assert np.all(np.isnan(syn.recording.keypoints[:, 14]))
        assert np.isnan(syn.recording.keypoints[:, 8]).any()
    assert [s.skill for s in syn.labels] == ["locate", "move_to"] * CYCLES
    labels = _segment(syn)
    _one_pair_per_cycle(labels)
    truth_z = syn.truth.p_ref_tcp[:, 2]
    assert structure_problems(labels, syn.truth.t, truth_z) == []


def test_structure_problems_finds_a_segment_spanning_rises() -> None:
    syn = synthesize("reach_cycles", seed=8, noise="clean", hand_rate_hz=20)
    t, z = syn.truth.t, syn.truth.p_ref_tcp[:, 2]
    assert structure_problems(syn.labels, t, z) == []
    segs = syn.labels.segments
    # The cut-up glide the old merge made: one locate over many rises.
    merged = Labels((Segment("locate", segs[0].object, segs[0].start, segs[-2].end), segs[-1]))
    problems = structure_problems(merged, t, z)
    assert any("spans" in p and "rises" in p for p in problems), problems
    assert any("not a rise of its own" in p for p in problems)
    rises = [s for s in height_swings(t, z) if s.rising and s.height >= 0.04]
    assert len(rises) == CYCLES


@pytest.mark.parametrize("noise", ["realistic", "harsh"])
def test_benchmark_scenarios_keep_their_structure(noise: str) -> None:
    config = default_skill_config()
    for si, scenario in enumerate(SCENARIOS):
        for i, rate in enumerate((4.0, 12.0, 30.0)):
            syn = synthesize(scenario, seed=7500 + 10 * si + i, noise=noise, hand_rate_hz=rate)  # type: ignore[arg-type]
            labels = _segment(syn)
            assert config.sequence_problem(list(labels.skills)) is None
            t, z = syn.truth.t, syn.truth.p_ref_tcp[:, 2]
            assert structure_problems(syn.labels, t, z) == []  # the truth keeps it
            assert structure_problems(labels, t, z) == [], (scenario, rate, labels.skills)


def test_the_segmentation_benchmark_checks_the_structure_of_every_recording(tmp_path) -> None:
    from handlfd.benches.segmentation import bench_segmentation, write_bench

    result = bench_segmentation(tmp_path, recordings_per_scenario=1, seed_base=7600, charts=False)
    hmm = [r for r in result.rows if r["method"] == "hmm-optimal"]
    assert len(hmm) == 4 and all(r["structure_problems"] == [] for r in hmm)
    # The finger baseline cuts by finger state only: its segments hold the rises.
    assert any(r["structure_problems"] for r in result.rows if r["method"] == "finger")
    text = write_bench(result, tmp_path, "realistic")
    assert "recordings of 4: rules" in text and "hmm-optimal 0." in text
