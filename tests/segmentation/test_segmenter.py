"""The segmenter on recordings it has never seen (templates: seed 0; these: other seeds)."""

from __future__ import annotations

import itertools
import logging

import numpy as np
import pytest

from handlfd.errors import HandlfdError
from handlfd.processing.pipeline import Demonstration
from handlfd.segmentation.api import load_templates, segment_demonstration
from handlfd.segmentation.candidates import candidate_cuts, candidate_recall
from handlfd.segmentation.metrics import evaluate
from handlfd.segmentation.segmenter import SegmenterConfig
from handlfd.skills import default_skill_config
from handlfd.synth import SCENARIOS, Synthesized
from handlfd.workflow import process
from tests.conftest import synth_cached

logging.getLogger("hmmlearn").setLevel(logging.ERROR)

UNSEEN = [
    (sc, 7000 + i, rate)
    for i, (sc, rate) in enumerate(zip(SCENARIOS, (6.0, 12.0, 20.0, 30.0), strict=True))
]


@pytest.fixture(scope="module")
def unseen() -> list:
    out = []
    for scenario, seed, rate in UNSEEN:
        syn = synth_cached(scenario, seed, "realistic", rate)
        out.append((syn, process(syn.recording).demonstration))
    return out


def test_segments_unseen_recordings_well(unseen) -> None:
    tpl = load_templates(None)
    accs, edits = [], []
    for syn, demo in unseen:
        pred = segment_demonstration(demo, templates=tpl)
        m = evaluate(syn.labels, pred)
        accs.append(m["frame_accuracy"])
        edits.append(m["edit"])
        assert m["frame_accuracy"] > 0.85, (syn.meta["scenario"], m)
    assert np.mean(accs) > 0.92 and np.mean(edits) > 90


@pytest.mark.parametrize(
    ("method", "search"), [("hmm", "optimal"), ("hmm", "greedy"), ("rules", "optimal")]
)
def test_output_obeys_grammar_and_covers_the_hand_stream(unseen, method, search) -> None:
    tpl = load_templates(None)
    config = default_skill_config()
    for syn, demo in unseen:
        t_end = float(syn.recording.hand_t[-1])  # the demonstration knows where it ends
        assert demo.t_end == t_end
        pred = segment_demonstration(demo, method=method, search=search, templates=tpl)
        assert config.sequence_problem([str(s.skill) for s in pred]) is None
        assert pred.segments[0].start == syn.recording.hand_t[0]
        assert pred.segments[-1].end == t_end
        for a, b in zip(pred.segments, pred.segments[1:], strict=False):
            assert a.end == b.start and b.end > b.start
        pred.check_covers(float(syn.recording.hand_t[0]), t_end)
        held = {s.object for s in pred if s.skill == "pick_up"}
        for s in pred:
            if s.skill in ("move_with", "place", "stack"):
                assert s.object in held


def test_scoring_every_skill_in_one_pass_changes_no_score(unseen) -> None:
    """The segmenter scores all skills together and the hand's features once per segment
    (they are the same for every object); each value is that of the plain forward pass on
    the one segment, object and skill."""
    from handlfd.segmentation.hmm import forward_loglik_reference
    from handlfd.segmentation.segmenter import _template_loglik
    from handlfd.segmentation.templates import object_features, resample

    tpl = load_templates(None)
    _, demo = unseen[1]
    X = object_features(demo)  # (T, K, F)
    cuts = candidate_cuts(demo).index
    bounds = np.stack([cuts[:-3], cuts[3:]], axis=1)[::3]
    got = _template_loglik(X, bounds, tpl, list(tpl.skill_names), SegmenterConfig())
    assert got.shape == (len(tpl.skill_names), len(bounds), *X.shape[1:])
    for g, (i, j) in enumerate(bounds):
        seg = np.stack([resample(X[i : j + 1, k], tpl.length) for k in range(X.shape[1])])
        for s, skill in enumerate(tpl.skill_names):
            want = forward_loglik_reference(tpl.skills_[skill].hmms, seg) / tpl.length
            want -= tpl.skills_[skill].typical_loglik
            np.testing.assert_allclose(got[s, g], want, rtol=1e-12, atol=0)


def test_a_cut_between_an_approach_and_a_rise_lies_between_two_samples(unseen) -> None:
    """Such a cut is the first sample of the new state (the first that climbs, or no longer
    climbs or moves): the change came after the sample before it, half a sample earlier on
    average (such cuts were a sample late against the truth: median offset 34 ms at 30 Hz
    on the benchmark's realistic recordings). Every sample keeps its segment: the one that
    starts at or before it."""
    config = default_skill_config()
    for _syn, demo in unseen:
        labels = segment_demonstration(demo)
        dt = float(demo.t[1] - demo.t[0])
        segs = labels.segments
        cuts = [
            b.start
            for a, b in itertools.pairwise(segs)
            if config.skills[str(a.skill)].rises != config.skills[str(b.skill)].rises
        ]
        assert cuts
        phase = (np.array(cuts) - demo.t[0]) / dt % 1.0
        np.testing.assert_allclose(phase, 0.5, atol=1e-6)
        first = np.searchsorted(demo.t, cuts)  # the first sample of each segment after a cut
        idx = labels.index_at(demo.t)
        assert (idx[first] == idx[first - 1] + 1).all()


def test_thesis_baselines_give_states(unseen) -> None:
    syn, demo = unseen[0]
    for method, states in (("finger", {"open", "closed"}), ("proximity", {"near", "far"})):
        pred = segment_demonstration(demo, method=method)
        assert all(s.skill is None for s in pred)
        assert {s.extra["state"] for s in pred} == states


def test_candidates_find_the_true_boundaries(unseen) -> None:
    for syn, demo in unseen:
        cuts = candidate_cuts(demo).times(demo)
        truth = np.array([s.start for s in syn.labels.segments[1:]])
        assert candidate_recall(cuts, truth, 0.5) == 1.0


def test_without_objects_the_hand_alone_is_cut_and_no_program_follows(unseen) -> None:
    from handlfd.skills.program import program_from_demonstration

    syn, demo = unseen[0]
    empty = Demonstration(
        **{
            **demo.__dict__,
            "object_ids": demo.object_ids[:0],
            **{
                k: getattr(demo, k)[:, :0]
                for k in (
                    "p_ref_obj",
                    "q_ref_obj",
                    "obj_observed",
                    "obj_source",
                    "p_obj_tcp",
                    "q_obj_tcp",
                    "obj_speed",
                    "proximity",
                    "obj_height",
                    "tcp_in_obj",
                )
            },
        }
    )
    labels = segment_demonstration(empty, templates=load_templates(None))
    assert len(labels) >= 4 and all(s.object is None for s in labels)
    assert default_skill_config().sequence_problem(list(labels.skills)) is None
    with pytest.raises(HandlfdError, match=r"no objects .* a robot program needs"):
        program_from_demonstration(empty, labels)


def test_too_short_a_recording_is_a_clear_error() -> None:
    from handlfd import workflow
    from handlfd.errors import RecordingError
    from handlfd.synth import synthesize

    short = synthesize("push@2", seed=3, hand_rate_hz=4, speed=1.5).recording
    with pytest.raises(RecordingError, match="processing needs at least 30"):
        workflow.teach(short)


@pytest.mark.parametrize(("scenario", "seed"), [("scenario1", 44004), ("scenario2", 44103)])
def test_a_cube_still_carried_onto_a_stack_is_no_locate(scenario, seed) -> None:
    """While the hand lowers a cube onto another, its TCP glides low over the bottom cube,
    which looks like a locate of it after a place. A locate needs every object at rest.
    (Found on harsh bench recordings at 24 Hz; before, stack -> place + locate.)"""
    syn = synth_cached(scenario, seed, "harsh", 24.0)
    demo = process(syn.recording).demonstration
    labels = segment_demonstration(demo)
    assert [(s.skill, s.object) for s in labels] == [(s.skill, s.object) for s in syn.labels]


def test_a_cube_set_down_onto_another_is_no_push() -> None:
    """Harsh noise at 4 Hz, a fast demonstrator (seed 88001): the cube lowered onto the stack
    moves sideways as it comes down, which read as a short place and a push of the cube on
    top of the stack. A pushed cube slides: it is neither lifted nor set down."""
    syn = synth_cached("scenario1", 88001, "harsh", 4.0)
    demo = process(syn.recording).demonstration
    labels = segment_demonstration(demo)
    assert [(s.skill, s.object) for s in labels] == [(s.skill, s.object) for s in syn.labels]


def _optimal_one_segment_at_a_time(scored, n_cands: int, allowed, start):  # type: ignore[no-untyped-def]
    """The dynamic programme written plainly: one candidate segment after the other."""
    S = allowed.shape[0]
    best = np.full((n_cands, S), -np.inf)
    back: dict[tuple[int, int], tuple[int, int, int]] = {}
    for b in range(1, n_cands):
        for p in np.flatnonzero(scored.pairs[:, 1] == b):
            a = int(scored.pairs[p, 0])
            seg = np.where(np.isfinite(scored.score[p]), scored.score[p], -np.inf)
            if a == 0:
                cand, prev_state = np.where(start, seg, -np.inf), np.full(S, -1)
            else:
                trans = best[a][:, None] + allowed
                prev_state = np.argmax(trans, axis=0)
                cand = trans[prev_state, np.arange(S)] + seg
            for s in np.flatnonzero(cand > best[b]):
                best[b, s] = cand[s]
                back[(b, int(s))] = (a, int(prev_state[s]), int(p))
    if not np.isfinite(best[-1]).any():
        return None
    path, b, s = [], n_cands - 1, int(np.argmax(best[-1]))
    while b > 0:
        a, s_prev, p = back[(b, s)]
        path.append((a, b, s, p))
        b, s = a, s_prev
    return path[::-1]


def test_a_skill_under_way_for_its_whole_mean_duration_scores_as_a_whole_one(unseen) -> None:
    """The prefix scoring of an open end (the first ``share`` of the template) at share 1
    is the whole template's; shorter shares score shorter resamplings, no longer equal."""
    from handlfd.segmentation.segmenter import _prefix_loglik, _template_loglik
    from handlfd.segmentation.templates import object_features

    tpl = load_templates(None)
    _, demo = unseen[0]
    X = object_features(demo)
    bounds = np.array([[0, 40], [10, 90], [50, 51], [100, 130]])
    config = SegmenterConfig()
    for skill in ("pick_up", "move_with", "locate"):
        whole = _template_loglik(X, bounds, tpl, [skill], config)[0]
        np.testing.assert_allclose(
            _prefix_loglik(X, bounds, tpl, skill, np.ones(4), config), whole, rtol=1e-12
        )
        assert not np.allclose(
            _prefix_loglik(X, bounds, tpl, skill, np.full(4, 0.3), config), whole
        )


def test_the_dynamic_programme_weighs_segments_together_as_one_at_a_time(unseen) -> None:
    """Also on ties (scores of a few values only) and on segments no skill may be."""
    from handlfd.segmentation.boundaries import rise_runs
    from handlfd.segmentation.search import Scored, optimal, transitions
    from handlfd.segmentation.segmenter import _score_segments, _states

    tpl, config = load_templates(None), default_skill_config()
    _, demo = unseen[2]
    cands = candidate_cuts(demo)
    states = _states(config, tpl, demo.object_ids.size)
    runs = rise_runs(demo, SegmenterConfig())
    scored = _score_segments(demo, cands, tpl, config, states, SegmenterConfig(), runs)
    allowed, start = transitions(states, config, -30.0)
    rng = np.random.default_rng(6)
    tied = rng.integers(-2, 1, scored.score.shape).astype(np.float64)
    tied[rng.uniform(size=tied.shape) < 0.3] = np.nan
    n = cands.index.size
    for s in (scored, Scored(scored.pairs, tied, tied)):
        want = _optimal_one_segment_at_a_time(s, n, allowed, start)
        assert want is not None
        assert optimal(s, n, allowed, start) == want


@pytest.mark.parametrize(
    ("noise", "seed", "read_as"),
    [
        ("harsh", 64105, "locate(4), hop, locate(2)"),
        ("harsh", 46105, "push(6), hop, locate(6)"),
        ("harsh", 9105, "locate(7), hop, push(7)"),
        ("realistic", 56105, "locate(7), a hop of 1.6 s, locate(7)"),
    ],
)
def test_a_locate_that_hops_over_its_cube_is_one_locate(noise, seed: int, read_as: str) -> None:
    """Noise at 4 Hz, scenario 2: the locate's glide rises 6 cm over its cube and
    comes down behind it. The halves were read as two approaches around a move_to
    (``read_as``): the second one given another cube, or one of them a push whose cube
    never slides; or the hop's rise walked on while the TCP crept up as the hand glided
    on, too long for a hop. One locate, as demonstrated."""
    syn = synth_cached("scenario2", seed, noise, 4.0)
    labels = segment_demonstration(process(syn.recording).demonstration)
    assert [s.skill for s in labels.segments] == [s.skill for s in syn.labels.segments]
    assert labels.segments[0].object == syn.labels.segments[0].object


def test_a_hop_and_the_rise_after_the_glide_behind_it_are_not_one_rise() -> None:
    """Unseen-recordings bench, harsh noise at 8 Hz, seed 1089101: the locate's glide hops
    6.7 cm over its cube, comes down behind it and glides on; then the hand rises. The hop
    and that rise were read as one move_to (climbing for 74 % of it, the 6.7 cm descent
    between them included) whose path turns 8 rad, marked a motion no skill explains. A
    rise never comes down by more than 3 cm: the hop stays in the locate."""
    syn = synth_cached("scenario2", 1089101, "harsh", 8.0)
    labels = segment_demonstration(process(syn.recording).demonstration)
    assert [s.skill for s in labels.segments] == [s.skill for s in syn.labels.segments]
    locate, rise = labels.segments[0], labels.segments[1]
    truth = syn.labels.segments[0]
    assert locate.skill == "locate" and abs(locate.end - truth.end) < 0.3
    assert rise.skill == "move_to" and not rise.unknown


def test_a_hand_held_up_at_the_recording_s_end_ends_the_last_rise() -> None:
    """Unseen-recordings bench, harsh noise at 15 Hz, seed 4200300: the recording ends 0.4 s
    after the last move_to's climb, the hand 1.0 cm below its top, 20 cm from any cube.
    Held "still up there" only within 1 cm, the move_to was cut at the climb's end and the
    rest read as a 0.4 s push of a cube that never slid. Up to the end, a last rise may come
    down as far as any rise may."""
    syn = synth_cached("scenario4", 4200300, "harsh", 15.0)
    labels = segment_demonstration(process(syn.recording).demonstration)
    assert [s.skill for s in labels.segments] == [s.skill for s in syn.labels.segments]
    assert labels.segments[-1].skill == "move_to"


def test_a_pick_up_that_pauses_on_its_cube_is_no_touch() -> None:
    """Harsh noise at 12 Hz, seed 52002: the hand comes down on cube 6 and rests on it for
    2.5 s before it closes the fingers; the aperture's noise read the pause as the fingers
    closing, a touch: locate(6) for the approach, pick_up(6) its last second. A touch ends
    with a rise; a hand that stays on the cube and grasps it picks it up."""
    syn = synth_cached("scenario1", 52002, "harsh", 12.0)
    labels = segment_demonstration(process(syn.recording).demonstration)
    assert [(s.skill, s.object) for s in labels] == [(s.skill, s.object) for s in syn.labels]
    second = labels.segments[4]  # the second pick up starts where the rise before it ends
    assert abs(second.start - syn.labels.segments[4].start) < 0.3


@pytest.mark.parametrize(
    ("scenario", "seed", "rate"), [("scenario2", 84105, 4.0), ("scenario4", 84304, 8.0)]
)
def test_a_push_whose_approach_passes_over_its_cube_is_one_push(scenario, seed, rate) -> None:
    """Harsh noise: the hand passes 3 cm over the cube it will push, comes down behind it
    and pushes it without rising in between. The approach read as a locate of the cube,
    the push only what followed: one push, as demonstrated."""
    syn = synth_cached(scenario, seed, "harsh", rate)
    labels = segment_demonstration(process(syn.recording).demonstration)
    assert [(s.skill, s.object) for s in labels] == [(s.skill, s.object) for s in syn.labels]


@pytest.mark.parametrize(
    ("noise", "seed", "rate"),
    [("harsh", 52101, 12.0), ("harsh", 46101, 12.0), ("realistic", 58102, 18.0)],
)
def test_a_locate_that_comes_down_behind_its_cube_ends_once_down(noise, seed, rate) -> None:
    """Scenario 2: the locate's glide hops over its cube and comes down behind it, then the
    hand rises. The glide ends when the hand rises or stops (skills.md), not when it stops
    travelling across the table: its cut was 0.3-0.45 s off (early, before the hand was
    down; or, where it came down without travelling and paused there, late: at the rise)."""
    syn = synth_cached("scenario2", seed, noise, rate)
    labels = segment_demonstration(process(syn.recording).demonstration)
    locate, truth = labels.segments[0], syn.labels.segments[0]
    assert (locate.skill, truth.skill) == ("locate", "locate")
    assert abs(locate.end - truth.end) < 0.15, (locate.end, truth.end)


def test_a_tcp_that_creeps_up_as_the_fingers_close_is_still_picking_up() -> None:
    """Harsh noise at 24 Hz, seed 86004: after the hand has come down on cube 3 the TCP
    creeps up a centimetre (1.5 cm/s for 0.6 s) while the fingers close, then the hand
    rises. The rise starts where the climb starts, not at the creep: the pick up was cut
    1 s early, and its rise read from the creep on."""
    syn = synth_cached("scenario1", 86004, "harsh", 24.0)
    labels = segment_demonstration(process(syn.recording).demonstration)
    assert [(s.skill, s.object) for s in labels] == [(s.skill, s.object) for s in syn.labels]
    pick, truth = labels.segments[4], syn.labels.segments[4]
    assert (pick.skill, truth.skill) == ("pick_up", "pick_up")
    assert abs(pick.end - truth.end) < 0.25, (pick.end, truth.end)  # 0.18 s early


def _cut_and_truth(syn: Synthesized, cut: int, *, objects: bool = True) -> tuple[float, float]:
    """The synthesized recording processed and segmented: its skills (and their objects,
    unless ``objects`` is False) as demonstrated, then the start [s] of segment ``cut``
    and of the truth's."""
    labels = segment_demonstration(process(syn.recording).demonstration)
    key = (lambda s: (s.skill, s.object)) if objects else (lambda s: s.skill)
    assert [key(s) for s in labels] == [key(s) for s in syn.labels]
    return labels.segments[cut].start, syn.labels.segments[cut].start


@pytest.mark.parametrize(
    ("noise", "seed", "rate", "cut"), [("realistic", 50304, 8.0, 4), ("harsh", 86303, 4.0, 5)]
)
def test_a_rise_ends_and_starts_where_the_tcp_stops_and_starts_climbing(
    noise, seed, rate, cut
) -> None:
    """Scenario 4. Realistic 8 Hz seed 50304: the TCP stops climbing at the top of the
    carry, then bobs up a few millimetres under noise; the move_with was read on through
    the bob, 0.55 s late. Harsh 4 Hz seed 86303: the place was cut 1 s before the climb of
    the move_to after it started. The cut goes to the rise's end or start, inside the
    segment read as the rise, however far it is from where the templates put it."""
    got, truth = _cut_and_truth(synth_cached("scenario4", seed, noise, rate), cut)
    assert abs(got - truth) < 0.25, (got, truth)


@pytest.mark.parametrize(
    ("scenario", "seed", "rate", "cut"),
    [("scenario3", 90205, 8.0, 5), ("scenario4", 90301, 24.0, 2)],
)
def test_a_bob_beside_a_rise_that_stops_between_is_not_part_of_it(
    scenario, seed, rate, cut
) -> None:
    """Harsh noise. 8 Hz seed 90205: as the push ends the TCP bobs up 1.2 cm, stops, and
    0.15 s later the move_to's climb starts; the bob and the climb were one rise and the
    push was cut 0.59 s early. 24 Hz seed 90301: the TCP stops at the top of the move_to,
    then bobs up; the move_to was read on through the bob, 0.23 s late. What climbs less
    than a rise on the far side of a stop is not part of the rise."""
    got, truth = _cut_and_truth(synth_cached(scenario, seed, "harsh", rate), cut)
    assert abs(got - truth) < 0.15, (got, truth)


@pytest.mark.parametrize(("seed", "rate", "cut"), [(52001, 8.0, 5), (90002, 12.0, 6)])
def test_a_creep_faster_than_the_snap_speed_is_not_the_rise(seed, rate, cut) -> None:
    """Harsh noise, scenario 1. 8 Hz seed 52001: down on cube 6, the TCP creeps up 1.5 cm
    at 3 cm/s (faster than the 2 cm/s that counts as climbing) while the fingers close,
    then rises; the pick up was cut 0.79 s early, at the creep. 12 Hz seed 90002: after the
    carry the TCP creeps on as the hand travels; the move_with was read on through it, 0.37
    s late. The rise is walked out from its fast climb to the dip beside the creep."""
    got, truth = _cut_and_truth(synth_cached("scenario1", seed, "harsh", rate), cut)
    assert abs(got - truth) < 0.15, (got, truth)


@pytest.mark.parametrize(
    ("scenario", "seed", "noise", "rate", "cut"),
    [("scenario4", 56301, "realistic", 24.0, 5), ("scenario2", 84100, "harsh", 8.0, 5)],
)
def test_a_release_ends_where_the_climb_gathers_speed(scenario, seed, noise, rate, cut) -> None:
    """The fingers open over the set-down cube while the TCP creeps up under a centimetre a
    second, then the hand rises. The rise starts where its speed starts to grow fast, not
    at the creep: realistic 24 Hz seed 56301's place was cut 0.28 s early, harsh 8 Hz seed
    84100's stack 0.45 s early."""
    syn = synth_cached(scenario, seed, noise, rate)
    got, truth = _cut_and_truth(syn, cut, objects=False)
    assert abs(got - truth) < 0.15, (got, truth)
