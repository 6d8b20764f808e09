"""Motions no skill explains (thesis 5.2): marked unknown by the shipped templates' rule,
written to segments.json, shown in the chart, the report and the application's timeline,
and refused by ``handlfd program`` until relabelled."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from handlfd.cli import main
from handlfd.errors import HandlfdError
from handlfd.recording import read_recording
from handlfd.recording.labels import UNKNOWN_SKILL, read_labels
from handlfd.segmentation.api import load_templates, segment_demonstration
from handlfd.segmentation.edit import change_segment
from handlfd.segmentation.unknown import (
    UnknownRule,
    shaking,
    still_away,
    unknown_spans,
    winding,
)
from handlfd.synth import synthesize
from handlfd.workflow import process

#: A recording of scenario 1 (realistic noise) with a wave inserted after its first move_to.
SEED = 11


def _segments(foreign: tuple[str, ...]):  # type: ignore[no-untyped-def]
    syn = synthesize("scenario1", seed=SEED, noise="realistic", foreign=foreign)
    return syn, segment_demonstration(process(syn.recording).demonstration)


@pytest.fixture(scope="module")
def waved():  # type: ignore[no-untyped-def]
    return _segments(("wave",))


def test_the_shipped_templates_carry_the_rule() -> None:
    rule = load_templates(None).unknown
    assert rule is not None and rule.n_segments > 100  # calibrated on the template recordings
    assert set(rule.turning_above) == set(load_templates(None).skill_names)


def test_a_wave_is_marked_unknown(waved) -> None:  # type: ignore[no-untyped-def]
    syn, labels = waved
    (truth,) = [s for s in syn.labels if s.skill == UNKNOWN_SKILL]
    assert truth.extra["foreign"] == "wave"
    flagged = unknown_spans(labels)
    cover = sum(max(0.0, min(s.end, truth.end) - max(s.start, truth.start)) for s in flagged)
    assert cover >= 0.5 * (truth.end - truth.start)
    for seg in flagged:  # its best skill kept, with why
        assert seg.skill in load_templates(None).skill_names
        assert isinstance(seg.extra["score"], float) and seg.extra["unknown_why"]


@pytest.mark.parametrize("kind", ["circle", "pause", "shake"])
def test_a_circle_a_pause_away_and_a_shake_are_marked_unknown(kind: str) -> None:
    syn, labels = _segments((kind,))
    (truth,) = [s for s in syn.labels if s.skill == UNKNOWN_SKILL]
    flagged = [s for s in unknown_spans(labels) if s.end > truth.start and s.start < truth.end]
    cover = sum(min(s.end, truth.end) - max(s.start, truth.start) for s in flagged)
    assert cover >= 0.5 * (truth.end - truth.start)
    demo = process(syn.recording).demonstration
    rule = load_templates(None).unknown
    if kind == "pause":  # the hand rests away from the objects longer than any skill's does
        rest = max(still_away(demo, s.start, s.end) for s in flagged)
        assert rest > rule.still_away_above
    elif kind == "circle":  # the path winds one way, more than any skill's
        assert max(winding(demo, s.start, s.end) for s in flagged) > rule.winding_above
        assert winding(demo, truth.start, truth.end) > 0.8 * 2 * np.pi  # about a whole turn
    else:  # back and forth faster than the smoothing keeps, more than any skill's
        assert max(shaking(demo, s.start, s.end) for s in flagged) > rule.shaking_above
        assert any("shakes" in s.extra["unknown_why"] for s in flagged)


def test_a_shake_is_in_the_fast_motion_not_in_the_smoothed_tcp() -> None:
    """A hand shaken 3 times a second: the TCP (smoothed at 1.7 Hz) keeps almost nothing
    of it, the hand's fast motion keeps it; elsewhere the fast motion is noise."""
    syn = synthesize("scenario1", seed=SEED, noise="realistic", foreign=("shake",))
    (truth,) = [s for s in syn.labels if s.skill == UNKNOWN_SKILL]
    demo = process(syn.recording).demonstration
    inside = (demo.t >= truth.start) & (demo.t <= truth.end)
    size = np.linalg.norm(demo.hand_fast, axis=1)
    assert np.nanmax(size[inside]) > 0.02 and np.nanquantile(size[~inside], 0.99) < 0.01
    assert shaking(demo, truth.start, truth.end) > 0.015
    others = [s for s in syn.labels if s.skill != UNKNOWN_SKILL]
    assert max(shaking(demo, s.start, s.end) for s in others) < 0.006


def test_a_hand_stream_too_sparse_to_show_a_shake_shows_none() -> None:
    """At 4 Hz a hand shaken 3 times a second cannot be seen: the fast motion is not known
    (NaN), not read as still, and no segment is marked for shaking."""
    syn = synthesize("scenario1", seed=SEED, noise="realistic", foreign=("shake",), hand_rate_hz=4)
    demo = process(syn.recording).demonstration
    assert np.isnan(demo.hand_fast).all()
    assert all(shaking(demo, s.start, s.end) == 0.0 for s in syn.labels)


def test_a_rest_away_is_measured_whole_and_not_on_the_table() -> None:
    """A pause cut in two by the segmenter is one rest for both halves; the same rest with
    the hand on the table (where a locate or a touch rests) or at a glide's height over a
    cube is no rest away; 14 cm up it is."""
    from dataclasses import replace

    syn = synthesize("scenario1", seed=SEED, noise="realistic", foreign=("pause",))
    (truth,) = [s for s in syn.labels if s.skill == UNKNOWN_SKILL]
    demo = process(syn.recording).demonstration
    whole = still_away(demo, truth.start, truth.end)
    assert whole > load_templates(None).unknown.still_away_above
    mid = 0.5 * (truth.start + truth.end)
    assert still_away(demo, truth.start, mid) == still_away(demo, mid, truth.end) == whole
    for height, rest in ((0.03, 0.0), (0.10, 0.0), (0.14, whole)):  # the table, a glide, away
        held = demo.p_ref_tcp.copy()
        held[:, 2] = height
        assert still_away(replace(demo, p_ref_tcp=held), truth.start, truth.end) == rest


def test_a_slow_demonstrator_waiting_at_glide_height_is_no_pause_away() -> None:
    """Seed 885100 of the unseen-recordings bench (realistic, 8 Hz, a demonstrator at half
    the usual speed): before its locate the hand waits 1.9 s 8.7 cm over the table, 13 cm
    from the cube it will glide over. That rest was read as a pause away (over 1.5 s, more
    than 10 cm from every object, above 5 cm) and the program refused; it is the glide's
    start. The pauses away the synthesizer inserts are still marked (the test above)."""
    syn = synthesize("scenario2", seed=885100, noise="realistic", hand_rate_hz=8)
    assert syn.recording.meta["speed"] < 0.55
    demo = process(syn.recording).demonstration
    assert syn.labels.segments[0].skill == "locate"
    assert still_away(demo, 4.8, 6.4) == 0.0  # the wait
    labels = segment_demonstration(demo)
    assert not [s for s in labels if s.unknown]
    assert [s.skill for s in labels] == [s.skill for s in syn.labels]


def test_a_rule_written_before_shakes_and_circles_reads() -> None:
    rule = load_templates(None).unknown
    assert 0.005 <= rule.shaking_above < 0.03 and np.pi <= rule.winding_above < 2 * np.pi
    old = {k: v for k, v in rule.to_json().items() if k not in ("shaking_above_m", "winding_above")}
    again = UnknownRule.from_json(old)
    assert again.shaking_above == np.inf and again.winding_above == np.inf
    assert again.turning_above == UnknownRule.from_json(rule.to_json()).turning_above


def test_the_same_recording_without_the_wave_has_no_mark() -> None:
    syn, labels = _segments(())
    assert not any(s.skill == UNKNOWN_SKILL for s in syn.labels)
    assert unknown_spans(labels) == []
    assert all("unknown" not in s.extra for s in labels)


def test_segments_json_chart_and_program(waved, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    syn, labels = waved
    rec = syn.write(tmp_path / "rec")
    # labels.json with the reserved skill "unknown" reads back.
    assert UNKNOWN_SKILL in read_recording(rec).labels.skills
    seg_file = tmp_path / "segments.json"
    assert main(["segment", str(rec), "--out", str(seg_file)]) == 0
    assert "unknown (nearest:" in capsys.readouterr().out
    assert seg_file.with_suffix(".png").stat().st_size > 10_000
    data = json.loads(seg_file.read_text())
    marked = [s for s in data["segments"] if s.get("unknown") is True]
    assert marked and all(isinstance(s["score"], float) for s in marked)
    # program refuses, naming the time span
    code = main(
        ["program", str(rec), "--segments", str(seg_file), "--out", str(tmp_path / "p.json")]
    )
    err = capsys.readouterr().err
    assert code == 2 and not (tmp_path / "p.json").exists()
    first = marked[0]
    assert f"from {first['start']:.2f} s to {first['end']:.2f} s" in " ".join(err.split())
    # The user relabels: the segment keeps its skill, the mark is deleted.
    for s in marked:
        for key in ("unknown", "turning", "unknown_why"):
            s.pop(key)
    seg_file.write_text(json.dumps(data))
    code = main(
        ["program", str(rec), "--segments", str(seg_file), "--out", str(tmp_path / "p.json")]
    )
    assert code == 0 and (tmp_path / "p.json").is_file()


def test_relabelling_in_the_editor_drops_the_mark(waved) -> None:  # type: ignore[no-untyped-def]
    _, labels = waved
    i = next(n for n, s in enumerate(labels) if s.extra.get("unknown") is True)
    edited = change_segment(labels, i, str(labels.segments[i].skill), labels.segments[i].object)
    assert "unknown" not in edited.segments[i].extra
    assert edited.segments[i].extra["score"] == labels.segments[i].extra["score"]


def test_the_report_and_the_timeline_name_it(waved, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from handlfd.recording.labels import write_labels
    from handlfd.report.html import write_report
    from handlfd.ui.timeline import timeline_html

    _, labels = waved
    run = tmp_path / "run"
    run.mkdir()
    write_labels(labels, run / "segments.json")
    text = write_report(run).read_text(encoding="utf-8")
    first = unknown_spans(labels)[0]
    assert "Unknown motion" in text and f"from {first.start:.2f} s to {first.end:.2f} s" in text
    assert "unknown (nearest: " in text
    bar = timeline_html(labels, labels.segments[0].start, labels.segments[-1].end)
    assert bar.count('data-unknown="true"') == len(unknown_spans(labels))


def test_foreign_motions_of_the_synthesizer() -> None:
    with pytest.raises(HandlfdError, match="unknown foreign motion 'dance'"):
        synthesize("scenario1", seed=1, foreign=("dance",))
    with pytest.raises(HandlfdError, match="after a move_to"):
        synthesize("pick_up@A,move_with,place", seed=1, foreign=("wave",))
    syn = synthesize("scenario2", seed=3, noise="clean", foreign=("shake", "circle", "pause"))
    kinds = [s.extra.get("foreign") for s in syn.labels if s.skill == UNKNOWN_SKILL]
    assert sorted(kinds) == ["circle", "pause", "shake"]
    assert syn.meta["foreign"] == ["shake", "circle", "pause"]
    # Without foreign motions the seed's recording is the one it always was.
    a = synthesize("scenario2", seed=3, noise="clean")
    assert a.labels.skills == tuple(s for s in syn.labels.skills if s != UNKNOWN_SKILL)


def test_labels_with_unknown_segments_read(tmp_path: Path) -> None:
    path = tmp_path / "labels.json"
    path.write_text(
        json.dumps(
            {
                "segments": [
                    {"skill": "move_to", "object": None, "start": 0.0, "end": 1.0},
                    {
                        "skill": "unknown",
                        "object": None,
                        "start": 1.0,
                        "end": 2.0,
                        "foreign": "wave",
                    },
                ]
            }
        )
    )
    assert read_labels(path).skills == ("move_to", "unknown")


def test_a_locate_that_hops_over_its_cube_is_no_circle_in_the_air() -> None:
    """Unseen-recordings bench, harsh noise at 4 Hz, seed 1088100: the locate glides along
    the table, hops over its cube (down, up over, down) and drifts sideways both ways. Seen
    in the xz plane, nearly square to the glide, its direction turned one way through 4.7
    rad, more than a circle in the air is marked at; in the plane the path spans it turns
    about 2 rad, and the program is made."""
    syn = synthesize("scenario2", seed=1088100, noise="harsh", hand_rate_hz=4)
    demo = process(syn.recording).demonstration
    labels = segment_demonstration(demo)
    assert [s.skill for s in labels] == [s.skill for s in syn.labels]
    assert not unknown_spans(labels), [s.extra.get("unknown_why") for s in unknown_spans(labels)]
    (locate,) = [s for s in labels if s.skill == "locate"]
    assert winding(demo, locate.start, locate.end) < np.pi


def test_a_long_slow_push_is_no_wave() -> None:
    """Unseen-recordings bench, harsh noise at 8 Hz, seed 1789300: the last push, right,
    takes 7 s; the noise turns its slow path 12.7 rad in all, more than push's threshold,
    and it was marked a motion no skill explains. A wave turns again and again within a
    few seconds: within any 3 s the push turns 8.6 rad, and the program is made."""
    from handlfd.segmentation.unknown import TURN_WINDOW_S, turning

    syn = synthesize("scenario4", seed=1789300, noise="harsh", hand_rate_hz=8)
    demo = process(syn.recording).demonstration
    labels = segment_demonstration(demo)
    assert [s.skill for s in labels] == [s.skill for s in syn.labels]
    assert not unknown_spans(labels), [s.extra.get("unknown_why") for s in unknown_spans(labels)]
    push = labels.segments[-2]
    assert push.skill == "push" and push.end - push.start > 2 * TURN_WINDOW_S
    assert turning(demo, push.start, push.end) < load_templates(None).unknown.turning_above["push"]
