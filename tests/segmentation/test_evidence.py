"""The physical evidence per candidate segment, judged for all segments of one start at
once, equals its definition applied to each segment on its own (written out here), also
for a demonstration that goes on after its last sample (online: a segment that ends
there may be a skill that has only begun)."""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import pytest

from handlfd.processing.pipeline import Demonstration
from handlfd.segmentation.candidates import candidate_cuts
from handlfd.segmentation.evidence import (
    CLOSED_END_S,
    CLOSED_M,
    LOCATE_TRAVEL_M,
    PUSH_MAX_LIFT_M,
    TOUCH_CLOSING_M,
    TOUCH_RADIUS_M,
    hand_evidence,
    physical_evidence,
)
from handlfd.segmentation.segmenter import SegmenterConfig, _candidate_pairs
from handlfd.workflow import process
from tests.conftest import synth_cached


def _closes_while(aperture: np.ndarray, at: np.ndarray) -> np.ndarray:
    out = np.zeros(at.shape[1], dtype=bool)
    for k in np.flatnonzero(at[-1]):
        away = np.flatnonzero(~at[:, k])
        first = int(away[-1]) + 1 if away.size else 0
        run = aperture[first:]
        out[k] = bool(np.nanmax(run) - run[-1] > TOUCH_CLOSING_M) if run.size > 1 else False
    return out


def _one_segment(demo: Demonstration, i: int, j: int, begun: bool = False) -> dict[str, np.ndarray]:
    """The evidence of the segment from sample i to j (inclusive), per object; ``begun``:
    the skill may have only begun (nothing so far rules it out)."""
    dt = float(demo.t[1] - demo.t[0])
    obj = np.nan_to_num(demo.p_ref_obj)
    rel = np.nan_to_num(demo.tcp_in_obj, nan=np.inf)
    K = demo.object_ids.size
    seg = obj[i : j + 1]
    path_xy = np.max(np.linalg.norm(seg[:, :, :2] - seg[0, :, :2], axis=-1), axis=0)
    lift = np.max(seg[:, :, 2], axis=0) - seg[0, :, 2]
    gain = seg[-1, :, 2] - seg[0, :, 2]
    descent = np.max(seg[:, :, 2], axis=0) - seg[-1, :, 2]
    rests = (path_xy < 0.03) & (lift < 0.02)
    horizontal = np.linalg.norm(rel[i : j + 1, :, :2], axis=-1)
    above = rel[i : j + 1, :, 2]
    over = (horizontal < 0.04) & (above > 0.005) & (above < 0.07)
    passes = (over.sum(axis=0) * dt >= 0.2) & np.any(horizontal < 0.025, axis=0)
    end = obj[j]
    on_other = np.array(
        [
            any(
                m != k
                and np.linalg.norm(end[k, :2] - end[m, :2]) < 0.045
                and end[k, 2] - end[m, 2] > 0.03
                for m in range(K)
            )
            for k in range(K)
        ]
    )
    aperture = demo.aperture[i : j + 1]
    closes = j > i and bool(np.nanmax(aperture) - aperture[-1] > TOUCH_CLOSING_M)
    tcp_xy = np.nan_to_num(demo.p_ref_tcp[i : j + 1, :2])
    travel = float(np.linalg.norm(tcp_xy[-1] - tcp_xy[0])) if j > i else 0.0
    # The fingers closed (or not seen) at some moment of the last CLOSED_END_S up to j.
    w = max(1, round(CLOSED_END_S / float(demo.t[1] - demo.t[0])))
    closed = bool(np.any(~(demo.aperture[max(j + 1 - w, 0) : j + 1] >= CLOSED_M)))
    at = (horizontal < TOUCH_RADIUS_M) & (above < 0.01) & (above > -0.08)
    touches = _closes_while(aperture, at)
    prox = np.nan_to_num(demo.proximity, nan=np.inf)
    return {
        "pick_up": rests & (((prox[j] < 0.08) & closes) | begun),
        "move_with": gain > 0.02,
        "place": ((descent > 0.015) & ~on_other) | begun,
        "stack": ((descent > 0.005) & on_other) | begun,
        "move_to": np.full(K, np.all(lift < 0.02)),
        "push": ((path_xy > 0.025) | begun)
        & (lift < PUSH_MAX_LIFT_M)
        & (descent < PUSH_MAX_LIFT_M),
        "locate": rests
        & ((passes & (travel >= LOCATE_TRAVEL_M) & closed) | touches | begun)
        & bool(np.all(rests)),
    }


#: Every skill once at least, so that every kind of evidence is seen.
EVERY_SKILL = "pick_up,place,pick_up,stack,locate,push"


def _often_touching(demo: Demonstration) -> Demonstration:
    """The demonstration with the TCP three times nearer every object and fingers that open
    and close at random, with gaps: touches, and touches that began before a segment."""
    rng = np.random.default_rng(0)
    aperture = 0.05 + np.cumsum(rng.normal(0, 0.004, demo.t.size))
    aperture[rng.uniform(size=demo.t.size) < 0.03] = np.nan
    return replace(demo, aperture=aperture, tcp_in_obj=demo.tcp_in_obj / 3)


@pytest.mark.parametrize(
    ("seed", "rate", "touching", "open_end"),
    [(8, 30.0, False, False), (9, 8.0, True, False), (9, 8.0, True, True)],
)
def test_evidence_of_all_segments_at_once_equals_each_on_its_own(
    seed, rate, touching, open_end
) -> None:
    demo = process(synth_cached(EVERY_SKILL, seed, "realistic", rate).recording).demonstration
    demo = _often_touching(demo) if touching else demo
    idx = candidate_cuts(demo).index
    pairs = _candidate_pairs(demo.t, idx, SegmenterConfig())
    active = np.arange(len(pairs)) % 5 != 0  # some segments left out, as the gates do
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the plain nanmax of a gap
        got = physical_evidence(demo, idx, pairs, active, open_end=open_end)
        wants = [
            _one_segment(demo, int(idx[a]), int(idx[b]), open_end and b == idx.size - 1)
            if on
            else None
            for (a, b), on in zip(pairs, active, strict=True)
        ]
    found = dict.fromkeys(got, 0)
    for p, want in enumerate(wants):
        for skill, values in got.items():
            expected = np.zeros(values.shape[1], dtype=bool) if want is None else want[skill]
            np.testing.assert_array_equal(values[p], expected, err_msg=f"{skill}, segment {p}")
            found[skill] += int(values[p].sum())
    assert all(n > 0 for n in found.values()), found  # every skill's evidence was seen


@pytest.mark.parametrize("seed", [3, 4])
def test_a_glide_with_open_fingers_is_no_locate(seed) -> None:
    """A locate glides with the fingers closed (skills.md); the same path with the fingers
    open is an approach that hovers over its cube (a pick up's), not a locate."""
    syn = synth_cached("locate,move_to,locate", seed, "realistic", 15.0)
    demo = process(syn.recording).demonstration
    for seg in (s for s in syn.labels if s.skill == "locate"):
        i, j = (int(np.searchsorted(demo.t, x)) for x in (seg.start, seg.end))
        j = min(j, demo.t.size - 1)
        idx, pairs, active = np.array([i, j]), np.array([[0, 1]]), np.array([True])
        k = demo.object_index(int(seg.object))
        shown = physical_evidence(demo, idx, pairs, active)["locate"][0, k]
        open_fingers = replace(demo, aperture=np.full(demo.t.size, 0.08))
        assert shown, f"the demonstrated locate at {seg.start:.1f} s lacks its evidence"
        assert not physical_evidence(open_fingers, idx, pairs, active)["locate"][0, k]


def test_an_approach_under_way_is_judged_by_what_rules_it_out_so_far() -> None:
    """Half of a pick up, the fingers still open: not a pick up once the demonstration has
    ended there, a pick up under way while it goes on (online); never one of a cube that
    was carried off meanwhile, nor a push of a cube lifted meanwhile."""
    syn = synth_cached("pick_up@A,place", 5, "realistic", 15.0)
    demo = process(syn.recording).demonstration
    pick = syn.labels.segments[0]
    k = demo.object_index(int(pick.object))
    i = int(np.searchsorted(demo.t, pick.start))
    j = int(np.searchsorted(demo.t, 0.5 * (pick.start + pick.end)))
    idx, pairs, active = np.array([i, j]), np.array([[0, 1]]), np.array([True])
    ended = physical_evidence(demo, idx, pairs, active)
    going_on = physical_evidence(demo, idx, pairs, active, open_end=True)
    assert not ended["pick_up"][0, k] and going_on["pick_up"][0, k]
    # The fingers alone (a hand-only recording) say the same.
    assert not hand_evidence(demo, idx, pairs, active)["pick_up"][0, 0]
    assert hand_evidence(demo, idx, pairs, active, open_end=True)["pick_up"][0, 0]
    lifted = demo.p_ref_obj.copy()
    lifted[i + (j - i) // 2 :, k, 2] += 0.05  # the cube went up halfway through
    carried = replace(demo, p_ref_obj=lifted)
    off = physical_evidence(carried, idx, pairs, active, open_end=True)
    assert not off["pick_up"][0, k] and not off["push"][0, k] and not off["locate"][0, k]
