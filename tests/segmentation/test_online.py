"""The online segmenter on short synthesized recordings: what it emits never changes, covers
the recording, follows the grammar (also where finish() joins the emitted part) and agrees
with the offline segmentation; an update's work does not grow with the recording; a marker
lost near the hand holds the cuts after it back.

The agreement level was measured on seeds 3 and 4 of ``pick_up@A,place`` (frame agreement
0.997 and 0.996, edit 100); these tests replay other seeds."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from handlfd import workflow
from handlfd.errors import HandlfdError
from handlfd.recording import Segment
from handlfd.segmentation import OnlineSegmenter
from handlfd.segmentation.metrics import edit_score, frame_accuracy
from handlfd.segmentation.online import replay
from handlfd.skills import default_skill_config
from tests.conftest import synth_cached

logging.getLogger("hmmlearn").setLevel(logging.ERROR)

#: Recordings not used to choose the settings or the level below: (sequence, seed).
HELD_OUT = [("pick_up@A,place", 21), ("push@A", 22)]
#: Frame agreement with the offline segmentation: 0.996 on the tuning seeds.
MIN_AGREEMENT = 0.97


def _demo(rec):  # type: ignore[no-untyped-def]
    return workflow.process(rec).demonstration


@pytest.fixture(scope="module")
def replays() -> list:
    out = []
    for sequence, seed in HELD_OUT:
        rec = synth_cached(sequence, seed, "realistic", 8.0).recording
        emissions: list[tuple[Segment, ...]] = []
        online = OnlineSegmenter(_demo, update_s=0.5)
        labels = replay(rec, online, lambda _, e=emissions, o=online: e.append(o.segments))
        offline = workflow.segment(_demo(rec))
        out.append((rec, labels, emissions, offline))
    return out


def test_emitted_segments_never_change(replays) -> None:
    for _, labels, emissions, _ in replays:
        assert len(emissions) >= 2  # something was emitted before the end
        for earlier in emissions:
            assert labels.segments[: len(earlier)] == earlier


def test_segments_cover_the_recording_and_follow_the_grammar(replays) -> None:
    config = default_skill_config()
    for rec, labels, _, _ in replays:
        labels.check_covers(float(rec.hand_t[0]), float(rec.hand_t[-1]))
        assert labels.segments[0].start == rec.hand_t[0]
        assert labels.segments[-1].end == rec.hand_t[-1]
        for a, b in zip(labels.segments, labels.segments[1:], strict=False):
            assert a.end == b.start and b.end > b.start
        assert config.sequence_problem([str(s.skill) for s in labels]) is None


def test_each_segment_is_emitted_after_it_ends(replays) -> None:
    for rec, labels, _, _ in replays:
        final_at = [s.extra["final_at"] for s in labels]
        assert all(s.extra["final_at"] >= s.end for s in labels)
        assert final_at == sorted(final_at)
        assert final_at[0] < rec.hand_t[-1]  # the first one before the recording ended


def test_online_agrees_with_offline(replays) -> None:
    for rec, labels, _, offline in replays:
        agreement = frame_accuracy(offline, labels)
        edit = edit_score(offline, labels)
        print(f"{rec.meta['sequence']} seed {rec.meta['seed']}: frame agreement "
              f"{agreement:.3f}, edit {edit:.0f}")  # fmt: skip
        assert agreement >= MIN_AGREEMENT
        assert edit >= 95


def test_the_segmenter_continues_from_the_segment_before() -> None:
    # Cut the demonstration where a carry ends (the end of a rise: the segmenter leaves
    # that cut where it is) and segment the rest after it: the same skills follow, the
    # first on the held object, as the grammar wants after move_with.
    from dataclasses import fields, replace

    from handlfd.segmentation.api import load_templates
    from handlfd.segmentation.segmenter import segment

    demo = _demo(synth_cached("scenario1", 23, "realistic", 15.0).recording)
    tpl = load_templates(None)
    offline = workflow.segment(demo)
    n = next(i for i, s in enumerate(offline.segments) if s.skill == "move_with")
    carry = offline.segments[n]
    start = int(np.searchsorted(demo.t, carry.end - 1e-9))
    fixed = {"object_ids", "feature_names", "T_ref_cam", "t_end"}
    rest = replace(
        demo, **{f.name: getattr(demo, f.name)[start:] for f in fields(demo) if f.name not in fixed}
    )
    after = segment(rest, tpl, before=("move_with", carry.object))
    config = default_skill_config()
    assert config.may_follow("move_with", str(after.segments[0].skill))
    assert after.segments[0].object == carry.object
    assert [s.skill for s in after] == [s.skill for s in offline.segments[n + 1 :]]
    with pytest.raises(HandlfdError, match="no skill 'juggle'"):
        segment(rest, tpl, before=("juggle", None))


def test_work_per_update_does_not_grow_with_the_recording() -> None:
    # 33 s of four pick-and-places: an update processes the rows of a window of about
    # window_s seconds (here 6 s; or from margin_s before the last cut if that is earlier),
    # never the recording so far.
    rec = synth_cached(
        "pick_up@A,place,pick_up@B,place,pick_up@A,place,pick_up@B,place", 25, "realistic", 8.0
    ).recording
    online = OnlineSegmenter(_demo, update_s=2.0, window_s=6.0)
    labels = replay(rec, online)
    rows = rec.n_hand_samples + rec.marker_t.shape[0] + rec.frame_t.shape[0]
    sizes = np.array(online.window_rows)
    third = sizes.size // 3
    assert len(labels) >= 12 and sizes.size >= 20
    assert sizes.max() < 0.4 * rows
    assert np.median(sizes[-third:]) <= 1.25 * np.median(sizes[third:-third])


def test_a_marker_lost_near_the_hand_holds_the_cuts_back_from_where_its_cube_is_let_go() -> None:
    """The carried cube's marker is lost from just before the lift to the end of the place.
    The processing fills the gap from what follows it, but a cube the fingers closed round
    and the hand lifted stays in the hand however it is seen again: the pick up and the
    move_with are final before it is seen again (the same cuts as offline), and the place,
    where the cube was set down unseen, waits for it (where it rests is read from there)."""
    from dataclasses import replace

    syn = synth_cached("pick_up@A,place", 24, "realistic", 15.0)
    marker = int(syn.labels.segments[0].object)
    lost = syn.labels.segments[0].end - 0.5
    back = syn.labels.segments[2].end
    rec = syn.recording
    gap_m = (rec.marker_t[:, marker] >= lost) & (rec.marker_t[:, marker] <= back)
    gap_f = (rec.frame_t[:, marker] >= lost) & (rec.frame_t[:, marker] <= back)
    marker_t, marker_p = rec.marker_t.copy(), rec.marker_p.copy()
    frame_t, frame_p, frame_q = rec.frame_t.copy(), rec.frame_p.copy(), rec.frame_q.copy()
    marker_t[gap_m, marker], marker_p[gap_m, marker] = np.nan, np.nan
    frame_t[gap_f, marker], frame_p[gap_f, marker], frame_q[gap_f, marker] = np.nan, np.nan, np.nan
    rec = replace(
        rec, marker_t=marker_t, marker_p=marker_p, frame_t=frame_t, frame_p=frame_p, frame_q=frame_q
    )
    labels, offline = _replayed(rec)
    assert [s.skill for s in labels] == [s.skill for s in syn.labels]
    early = [s for s in labels.segments if s.extra["final_at"] < back]
    assert [s.skill for s in early] == ["pick_up", "move_with"], labels.segments
    for on, off in zip(early, offline.segments, strict=False):
        assert abs(on.end - off.end) <= 0.15, (on, off)


def test_a_pick_up_read_inside_a_lost_marker_s_gap_does_not_let_the_cuts_go() -> None:
    """Harsh noise at 15 Hz, scenario 3 seed 1103: cube 3's marker is lost as the hand sets
    it on cube 2, and the window read the hand rising from it as a pick up inside the gap
    (the fingers alone); taken for a cube carried off, it let the cuts go, and the stack
    was emitted ending at 4.13 s, then a locate. Only a cube carried where its gap starts
    is carried off; the stack waits for the marker and ends where offline's does."""
    rec = synth_cached("scenario3", 1103, "harsh", 15.0).recording
    online_cut, offline_cut = _first_ends(rec, "stack")
    assert abs(online_cut - offline_cut) < 0.15, (online_cut, offline_cut)  # 5.38 and 5.38


def test_an_approach_cut_at_the_climb_s_start_waits_for_its_lost_cube_seen_again() -> None:
    """Harsh noise at 12 Hz, seed 610 (push A, pick up B, stack B on A): cube 3's marker is
    lost as the hand takes it, and the processing reads it carried off. Two updates 0.15 s
    apart put the pick up's end where the climb started (14.48 s), the fingers' closing
    (13.9 s) beyond APPROACH_END_S of it in those windows; the window 0.25 s later put it
    at the closing, as offline does. Emitted before the cube was seen again, it cost 0.03
    of the accuracy against the truth. An approach's cut at the climb's start, its work
    ended before, waits for the lost cube."""
    rec = synth_cached("push@A,pick_up@B,stack@B:A", 610, "harsh", 12.0).recording
    online_cut, offline_cut = _first_ends(rec, "pick_up")
    assert abs(online_cut - offline_cut) < 0.1, (online_cut, offline_cut)  # 13.92 and 13.98


@pytest.mark.parametrize(
    ("sequence", "seed", "noise", "rate"),
    [("scenario1", 410, "harsh", 15.0), ("scenario2", 407, "realistic", 12.0)],
)
def test_cuts_held_by_the_processing_are_looked_at_once_it_is_done(
    sequence: str, seed: int, noise: str, rate: float
) -> None:
    """Cuts held back by a marker lost near the hand wait for it to be seen again (and
    for RESEEN_S of it), then for the next update: at the next tick of the clock, up to
    update_s later (harsh 15 Hz seed 410, every 2 s: a move_with emitted 3.9 s after it
    ended, 1.3 s with an update a second; realistic 12 Hz seed 407: a pick up 3.35 s
    against 2.35 s). The update comes once what they wait for has come, whatever the
    clock."""
    rec = synth_cached(sequence, seed, noise, rate).recording
    second, two = (replay(rec, OnlineSegmenter(_demo, update_s=u)) for u in (1.0, 2.0))
    assert [(s.skill, s.object) for s in two] == [(s.skill, s.object) for s in second]
    for a, b in zip(second.segments[:-1], two.segments[:-1], strict=True):
        assert b.extra["final_at"] <= a.extra["final_at"] + 0.3, (a, b)


def test_a_rise_before_a_lost_marker_is_not_held_for_the_approach_after_it() -> None:
    """Harsh noise at 15 Hz, scenario 4 seed 302: the hand rises from the first push (a
    move_to ending at 6.5 s), then comes down to pick cube 6 up, whose marker is lost from
    8.0 s to 11.5 s. The move_to waited for the pick up after it to lie before the gap, so
    for cube 6 to be seen again: emitted 5.5 s after it ended. A rise's skill follows from
    the segment before it and its end from the TCP's climb; no filling of the gap moves
    them."""
    rec = synth_cached("scenario4", 302, "harsh", 15.0).recording
    stamps = rec.frame_t[:, 6]
    assert not np.any((stamps > 8.1) & (stamps < 11.4))  # lost while the hand takes it
    labels, offline = _replayed(rec)
    assert frame_accuracy(offline, labels) >= MIN_AGREEMENT
    rise = next(s for s in labels if s.skill == "move_to" and 6.0 < s.end < 7.0)
    assert rise.extra["final_at"] < 11.4


def _replayed(rec):  # type: ignore[no-untyped-def]
    """The recording replayed online (default settings) and segmented offline, after
    checking that both give the same skills and objects."""
    labels = replay(rec, OnlineSegmenter(_demo))
    offline = workflow.segment(_demo(rec))
    assert [(s.skill, s.object) for s in labels] == [(s.skill, s.object) for s in offline]
    return labels, offline


def _first_ends(rec, skill: str) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """Where the first ``skill`` segment ends online and offline (:func:`_replayed`)."""
    labels, offline = _replayed(rec)
    online, off = (next(s.end for s in x if s.skill == skill) for x in (labels, offline))
    return online, off


def _assert_online_is_offline(rec) -> None:  # type: ignore[no-untyped-def]
    """The recording replayed online gives the offline segmentation's skills and objects,
    and its frames agree with it."""
    labels, offline = _replayed(rec)
    assert frame_accuracy(offline, labels) >= MIN_AGREEMENT


def test_a_glide_read_as_a_push_before_its_hop_is_held_for_the_rest_of_the_glide() -> None:
    """Harsh noise at 12 Hz, scenario 2 seed 407: the locate's glide hops over cube 5; its
    first half reads as a push of a cube that never slides, which the offline segmenter
    merges with the hop and the glide after it into one locate. Online, the push and the
    hop were emitted before the glide after them was seen: push, move_to, locate where the
    offline segmentation has one locate (edit 0.8 against it)."""
    _assert_online_is_offline(synth_cached("scenario2", 407, "harsh", 12.0).recording)


def test_an_approach_is_not_cut_from_the_approach_still_under_way_after_it() -> None:
    """Harsh noise at 12 Hz, seed 610 (push A, pick up B, stack B on A): while the hand
    came down to set cube 3 on cube 5, the window's last second read as a pick up of cube
    5; two updates agreed, and the stack was emitted ending 2.7 s early, the rest of it
    read as a push. An approach followed by an approach still under way waits for it."""
    _assert_online_is_offline(
        synth_cached("push@A,pick_up@B,stack@B:A", 610, "harsh", 12.0).recording
    )


def _rise_lags(labels) -> list[float]:  # type: ignore[no-untyped-def]
    """How long [s] after it ended each rise but the last segment was emitted."""
    config = default_skill_config()
    return [
        s.extra["final_at"] - s.end
        for s in labels.segments[:-1]
        if config.skills[str(s.skill)].rises
    ]


def test_a_rise_is_emitted_once_the_approach_after_it_shows() -> None:
    """Realistic noise at 10 Hz, scenario 4 seed 23: a rise ends where the approach after
    it starts, but a window that ends 0.5-1 s into that approach showed no pick up, push or
    locate yet (the fingers had not closed, the cube had not slid), and the rise was read
    on to the window's end: each rise was emitted 1.3-1.9 s after it ended. The window's
    last segment is a skill that may have only begun, judged by what rules it out so far."""
    syn = synth_cached("scenario4", 23, "realistic", 10.0)
    labels, _ = _replayed(syn.recording)
    lags = _rise_lags(labels)
    assert len(lags) == 3 and max(lags) < 1.0, lags  # 0.89, 0.83 and 0.76 s


def test_an_update_comes_when_the_hand_turns() -> None:
    """Realistic noise at 10 Hz, scenario 4 seed 23, an update every 2 s at most: every
    cut lies where the hand's climb starts or stops, and an update at once when the raw
    TCP turns (and every confirm_s for a moment after) emits each segment sooner than
    the clock alone, with the same segments."""
    rec = synth_cached("scenario4", 23, "realistic", 10.0).recording
    clock, turns = (replay(rec, OnlineSegmenter(_demo, turns=t)) for t in (False, True))
    assert [(s.skill, s.object) for s in turns] == [(s.skill, s.object) for s in clock]
    lags = [[s.extra["final_at"] - s.end for s in x.segments[:-1]] for x in (clock, turns)]
    assert np.median(lags[1]) < np.median(lags[0]) - 0.15, lags


def test_no_look_for_a_turn_s_cut_once_every_cut_found_is_emitted() -> None:
    """Realistic noise at 15 Hz, scenario 1 seed 23: after a turn, updates came every
    confirm_s for TURN_LOOK_S even once the turn's cut had been found and emitted: 26
    updates for 8 segments (3.25 a segment). Once every cut an update found is emitted, it
    waits for the next turn (or the clock): 22, the same segments emitted as soon."""
    rec = synth_cached("scenario1", 23, "realistic", 15.0).recording
    online = OnlineSegmenter(_demo)
    labels = replay(rec, online)
    assert len(labels) == 8
    assert online.updates <= 3 * len(labels), online.updates
    lags = [s.extra["final_at"] - s.end for s in labels.segments[:-1]]
    assert max(lags) < 0.9, lags  # 0.50-0.86 s


def test_a_segment_read_under_way_by_the_update_before_needs_no_second_look() -> None:
    """Clean 30 Hz, scenario 1 seed 23: a cut from an approach to a rise, first found by an
    update, is emitted by it when the update before read the approach, under way, as the
    same skill and object from the same start (the approach was seen twice, its end once),
    and the approach's work went on to the cut. Before, every cut waited for a second look
    (0.15 s later, or the next turn), and none was emitted by the update that found it."""
    rec = synth_cached("scenario1", 23, "clean", 30.0).recording
    updates: list[tuple[float, tuple[Segment, ...]]] = []

    class Watched(OnlineSegmenter):
        def _update(self, *, strict: bool):  # type: ignore[no-untyped-def]
            found = super()._update(strict=strict)
            if found is not None:
                updates.append((self.now, found))
            return found

    labels = replay(rec, Watched(_demo))
    offline = workflow.segment(_demo(rec))
    assert edit_score(offline, labels) == 100
    at_first_sight = 0
    for seg in labels.segments[:-1]:
        first = next(
            n
            for n, (_, found) in enumerate(updates)
            if any(abs(f.end - seg.end) <= 0.15 and f.skill == seg.skill for f in found[:-1])
        )
        if updates[first][0] != seg.extra["final_at"]:
            continue
        at_first_sight += 1
        last = updates[first - 1][1][-1]  # the update before's segment under way
        assert (last.skill, last.object) == (seg.skill, seg.object), (seg, last)
        assert not default_skill_config().skills[str(seg.skill)].rises, seg
    assert at_first_sight >= 2, at_first_sight  # the two pick ups


def test_an_approach_whose_work_ended_long_before_the_climb_waits_for_a_second_look() -> None:
    """Realistic noise at 12 Hz, seed 610 (push A, pick up B, stack B on A): the fingers
    closed on cube 3 at 13.85 s and the hand climbed 0.6 s later. Emitted by the update
    that first found it, read under way by the one before, the pick up ended where the
    climb started (14.48 s: the fingers' closing lay beyond APPROACH_END_S of it in that
    window), and the accuracy against the truth fell by 0.03. A cut that is not where the
    approach's work ended waits for the second look, which puts it at the closing."""
    rec = synth_cached("push@A,pick_up@B,stack@B:A", 610, "realistic", 12.0).recording
    online_cut, offline_cut = _first_ends(rec, "pick_up")
    assert abs(online_cut - offline_cut) < 0.1, (online_cut, offline_cut)  # 13.85 and 13.88


def test_a_glide_held_for_a_hop_is_looked_at_once_the_hop_has_lasted_too_long() -> None:
    """A locate, then a move_to under way (the window's last segment): the locate is held
    while the move_to may still be a hop over its cube, shorter than LOCATE_HOP_S (1.5 s),
    and looked at again when it will have lasted that long. Measured to the top of its
    climb while the hand is over the cube, the move_to stays a possible hop past that time:
    no look at once then."""
    from handlfd.segmentation.hops import HopUnderWay, hop_over_at, may_be_a_hop

    found = (Segment("locate", 2, 0.0, 4.0), Segment("move_to", 2, 4.0, 5.2))
    assert hop_over_at(found, (True, False), 0) == pytest.approx(5.5)
    late = (found[0], Segment("move_to", 2, 4.0, 5.6))  # 1.6 s to the window's end
    assert not may_be_a_hop(late, (True, False), 0)
    assert may_be_a_hop(late, (True, False), 0, HopUnderWay(1, end=4.8))  # 0.8 s to its top
    assert not may_be_a_hop(late, (True, False), 0, HopUnderWay(0, end=4.8))  # another's
    # The approach after the hop, under way: a hop's second glide once the hand has passed
    # over the cube, whatever it reads as; none before.
    after = (*found, Segment("pick_up", 5, 5.2, 6.5))
    assert may_be_a_hop(after, (True, False, False), 0, HopUnderWay(1, crossed=True))
    assert not may_be_a_hop(after, (True, False, True), 0, HopUnderWay(1))
    assert may_be_a_hop(after, (True, False, True), 0)  # the window's end not known


def test_a_glide_held_for_a_hop_is_let_go_before_the_clock_s_next_tick() -> None:
    """Realistic noise at 8 Hz, scenario 2 seed 26: a locate, then a move_to of 1.44 s to
    its climb's top (a possible hop), then the reach for another cube. The locate is held
    until the reach shows, not the hand passing over the cube (1.9 s after it ended), not
    until the clock's next tick (3.5 s)."""
    rec = synth_cached("scenario2", 26, "realistic", 8.0).recording
    labels, _ = _replayed(rec)
    first, after = labels.segments[:2]
    assert (first.skill, after.skill) == ("locate", "move_to")
    assert first.extra["final_at"] - first.end < 2.5


@pytest.mark.parametrize("noise", ["clean", "realistic"])
def test_a_hop_that_stays_up_over_its_cube_is_one_locate(noise: str) -> None:
    """30 Hz, scenario 2 seed 707: the hand rose 6.5 cm beside the located cube in 0.8 s,
    stayed up for a second while it passed over it, then came down and glided on behind
    it; offline this is one locate (a hop). Measured to the window's end, the move_to under
    way lasted longer than a hop may (1.5 s), and the locate's first half was emitted;
    then the glide after it read as a pick up of the cube beside until it ended. The
    move_to lasts to its climb's top while the hand is over the cube, and the glide after
    it may be the hop's while the hand, past the cube, is near it."""
    rec = synth_cached("scenario2", 707, noise, 30.0).recording
    labels, _ = _replayed(rec)  # the offline skills and objects
    assert [s.skill for s in labels.segments[:2]] == ["locate", "move_to"]


def test_a_glide_is_held_while_the_hand_is_over_its_object() -> None:
    """Harsh noise at 30 Hz, scenario 2 seed 1107: the locate of cube 5 hops over it. With
    the hand 2 mm from the cube's axis after the hop's climb, not yet beside it on the
    other side, the approach under way read as a push of cube 7; the hop was taken for
    none, the locate's first half emitted (ending at 4.23 s) and the rest read as a second
    locate. A hand inside the object's footprint is passing over it."""
    rec = synth_cached("scenario2", 1107, "harsh", 30.0).recording
    labels, offline = _replayed(rec)
    assert abs(labels.segments[0].end - offline.segments[0].end) < 0.15  # 6.96 and 6.93


def test_a_glide_is_not_held_for_an_approach_that_has_not_passed_over_its_object() -> None:
    """Realistic noise at 8 Hz, scenario 2 seed 101: a locate, a move_to of 1.46 s, then
    the reach for another cube, which read as a push of a third while under way. Held for
    a hop until the reach ended, the locate was emitted 4.2 s after it ended; the hand had
    not passed over the located cube, so the reach is no hop's second glide."""
    rec = synth_cached("scenario2", 101, "realistic", 8.0).recording
    labels, _ = _replayed(rec)
    first = labels.segments[0]
    assert first.skill == "locate"
    assert first.extra["final_at"] - first.end < 2.0  # 1.8 s


def test_the_look_for_a_turn_s_cut_goes_on_past_an_older_cut_let_go() -> None:
    """Clean, 12 Hz, scenario 2 seed 407: the hand stopped climbing after the move_to that
    follows a locate, and the update at that turn emitted the locate, held until then for a
    hop. Every cut that update found was emitted, but not the one the turn looks for: it
    looks on, and the move_to is emitted 0.8 s after it ends (2.6 s, at the clock's next
    tick, when the looks stopped there)."""
    rec = synth_cached("scenario2", 407, "clean", 12.0).recording
    labels, _ = _replayed(rec)
    first, after = labels.segments[:2]
    assert (first.skill, after.skill) == ("locate", "move_to")
    assert after.extra["final_at"] - after.end < 1.0  # 0.77 s


def test_a_cut_is_looked_at_again_when_its_look_ahead_has_come() -> None:
    """Realistic noise at 4 Hz, scenario 2 seed 25: a cut is final once three hand samples
    came after it (0.75 s at 4 Hz); an update that found the cut before they had come
    waited for the clock's next tick, and the move_to after the stack was emitted 2.4 s
    after it ended. The next look comes when the samples should have."""
    rec = synth_cached("scenario2", 25, "realistic", 4.0).recording
    labels, _ = _replayed(rec)
    stack = [s.skill for s in labels].index("stack")
    after = labels.segments[stack + 1]
    assert after.skill == "move_to" and after.extra["final_at"] - after.end < 1.0  # 0.69 s


def test_an_update_runs_with_one_blas_thread() -> None:
    """Two BLAS threads doubled an update's CPU time for no gain in wall time (its matrices
    are small): every update's processing and segmentation run with one, whatever the
    process was given, which it has again afterwards."""
    from threadpoolctl import threadpool_info, threadpool_limits

    def blas_threads() -> set[int]:
        return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}

    seen: list[set[int]] = []

    def process(rec):  # type: ignore[no-untyped-def]
        seen.append(blas_threads())
        return _demo(rec)

    if not blas_threads():
        pytest.skip("numpy's BLAS is not one threadpoolctl can limit")
    rec = synth_cached("pick_up@A,place", 21, "realistic", 8.0).recording
    with threadpool_limits(limits=2, user_api="blas"):
        assert blas_threads() == {2}
        online = OnlineSegmenter(process)
        replay(rec, online)
        assert blas_threads() == {2}
    assert online.updates >= 3 and len(seen) >= online.updates
    assert all(threads == {1} for threads in seen), seen


def test_a_hand_only_recording_is_processed_in_its_own_up_direction() -> None:
    """Scenario 1 seed 23, realistic 15 Hz, every marker removed and meta.json's camera_up
    set (as the mocap importer writes it): the windows were processed without the meta,
    in a level camera's frame, where the place's descent read as a rise (frame agreement
    0.857 with the offline segmentation). Without markers, nothing the fingers did so far
    rules out an approach under way either: the rises were emitted 1.0-1.4 s after they
    ended, now 0.5-0.6 s."""
    rec = synth_cached("scenario1", 23, "realistic", 15.0).hand_only()
    labels, offline = _replayed(rec)
    assert all(s.object is None for s in labels)
    assert frame_accuracy(offline, labels) >= MIN_AGREEMENT  # 0.995
    lags = _rise_lags(labels)
    assert len(lags) == 3 and max(lags) < 0.8, lags


def test_a_hand_alone_is_not_held_for_a_hop_over_an_object() -> None:
    """Scenario 2 seed 23, realistic 12 Hz, every marker removed: a hand alone's
    approaches are locates, and each locate, short move_to and locate was held back as a
    glide that may hop over its object, which the segmenter merges only with an object
    to pass over: the locates were emitted 1.5-6.9 s after they ended."""
    rec = synth_cached("scenario2", 23, "realistic", 12.0).hand_only()
    labels, _ = _replayed(rec)
    lags = [s.extra["final_at"] - s.end for s in labels.segments[:-1] if s.skill == "locate"]
    assert len(lags) == 5 and max(lags) < 0.8, lags  # 0.56-0.68 s (0.90 without the turns)


def test_late_markers_land_where_they_belong() -> None:
    rec = synth_cached("pick_up@A,place", 21, "realistic", 8.0).recording
    online = OnlineSegmenter(_demo, update_s=1e9)  # no updates: only the rows are compared
    for i in range(rec.n_hand_samples):
        online.add_hand(rec.hand_t[i], rec.keypoints[i], rec.keypoint_t[i])
    for i in reversed(range(rec.frame_t.shape[0])):  # every pose arrives late, newest first
        online.add_frame_row(rec.frame_t[i], rec.frame_p[i], rec.frame_q[i])
    got = online.recording()
    assert np.array_equal(got.frame_t, rec.frame_t, equal_nan=True)
    assert np.array_equal(got.keypoints, rec.keypoints, equal_nan=True)


def test_rows_from_a_start_are_the_rows_in_time_order_and_a_copy() -> None:
    from handlfd.segmentation.rows import Rows

    rng = np.random.default_rng(3)
    keys = np.round(rng.uniform(0.0, 10.0, 100), 1)  # late rows and rows of one key
    rows = Rows()
    for i, k in enumerate(keys):
        rows.add(float(k), np.array([float(i)]), np.full((2, 3), float(k)))
    order = np.argsort(keys, kind="stable")  # a key's rows in the order they came
    start = rows.first_at(4.0)
    index, values = rows.stacked([(1,), (2, 3)], start)
    assert np.array_equal(index[:, 0], order[start:])
    assert np.array_equal(values[:, 0, 0], np.sort(keys)[start:])
    values[:] = -1.0  # the caller's own copy
    assert np.array_equal(rows.stacked([(1,), (2, 3)], start)[1][:, 1, 2], np.sort(keys)[start:])
    assert [a.shape for a in rows.stacked([(1,), (2, 3)], 100)] == [(0, 1), (0, 2, 3)]


def test_bad_settings_and_use_after_finish_are_refused() -> None:
    with pytest.raises(HandlfdError, match="update_s must be a positive"):
        OnlineSegmenter(_demo, update_s=0.0)
    with pytest.raises(HandlfdError, match="settle_s must be a positive"):
        OnlineSegmenter(_demo, settle_s=float("nan"))
    with pytest.raises(HandlfdError, match="margin_s must be 0 s or more"):
        OnlineSegmenter(_demo, margin_s=-1.0)
    with pytest.raises(HandlfdError, match="max_pending_s must be a positive"):
        OnlineSegmenter(_demo, max_pending_s=0.0)
    online = OnlineSegmenter(_demo)
    with pytest.raises(HandlfdError, match="marker must be 0 to 7"):
        online.add_marker(0.0, 9, np.zeros(3))
    rec = synth_cached("pick_up@A,place", 21, "realistic", 8.0).recording
    online = OnlineSegmenter(_demo, update_s=1e9)
    replay(rec, online)
    with pytest.raises(HandlfdError, match="has finished"):
        online.add_hand(rec.hand_t[-1] + 1.0, rec.keypoints[-1])


def test_segment_online_writes_final_at(tmp_path, capsys) -> None:
    import json

    from handlfd.cli import main

    folder = synth_cached("pick_up@A,place", 21, "realistic", 8.0).write(tmp_path / "rec")
    out = tmp_path / "s.json"
    assert main(["segment", str(folder), "--online", "--method", "rules", "--out", str(out)]) == 2
    assert "--online" in capsys.readouterr().err and not out.exists()
    assert main(["segment", str(folder), "--online", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["online"] is True
    assert all(s["final_at"] >= s["end"] for s in data["segments"])


def test_a_motion_no_skill_explains_is_emitted_marked() -> None:
    """The online segmenter marks what the offline one marks (thesis 5.2): a wave between
    two pick ups is emitted as a segment marked unknown, with why; the others are not."""
    from handlfd.segmentation.unknown import unknown_spans
    from handlfd.synth import synthesize

    syn = synthesize("pick_up@A,place,pick_up@B", seed=23, foreign=("wave",), hand_rate_hz=15)
    (truth,) = [s for s in syn.labels if s.extra.get("foreign") == "wave"]
    online = OnlineSegmenter(_demo, update_s=0.5)
    labels = replay(syn.recording, online)
    marked = unknown_spans(labels)
    assert marked and all(s.extra["unknown_why"] for s in marked)
    cover = sum(max(0.0, min(s.end, truth.end) - max(s.start, truth.start)) for s in marked)
    assert cover >= 0.5 * (truth.end - truth.start)
    assert all(s.end > truth.start and s.start < truth.end for s in marked)
    offline = workflow.segment(_demo(syn.recording))
    assert [s.skill for s in unknown_spans(offline)] == [s.skill for s in marked]
