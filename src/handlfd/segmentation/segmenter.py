"""The two-tier segmenter (thesis 3.8) and its search over candidate cuts.

A segmentation is a path over the candidate cuts of tier 1; each segment gets
a skill and a target object. A state is (skill, object): the grammar decides
which skill may follow which, and the held object carries over while it is
held (``move_with``, ``place``, ``stack`` keep the object of the ``pick_up``;
``move_to`` keeps the object the hand leaves). Distinctive skills come
first: a segment in which the TCP clearly rises can only be ``move_to`` or
``move_with``, and one in which it rises noticeably cannot be an approach.

Each (segment, skill, object) is scored by the templates: the weighted mean
over the features of the per-sample HMM log-likelihood, times the segment's
length (so that every sample counts once, whatever the cut), plus a log
prior of the skill's duration.

``search="optimal"`` finds the best path by dynamic programming (a
semi-Markov search over the candidates); ``search="greedy"`` is the thesis's
algorithm: grow prefixes, cut at the best-scoring one, repeat.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.processing.pipeline import Demonstration
from handlfd.recording.labels import Labels, Segment
from handlfd.segmentation.boundaries import cut_times, end_approaches, rise_runs, snap_to_rises
from handlfd.segmentation.candidates import Candidates, candidate_cuts
from handlfd.segmentation.evidence import (
    HAND_FEATURES,
    NEEDS_OBJECTS,
    hand_evidence,
    physical_evidence,
)
from handlfd.segmentation.search import Scored, enter_after, greedy, optimal, transitions
from handlfd.segmentation.templates import (
    Templates,
    hand_features,
    object_features,
    resample_segments,
)
from handlfd.segmentation.unknown import mark_unknown
from handlfd.vocabulary import START, SkillConfig, default_skill_config

FloatArray = NDArray[np.float64]

Search = Literal["greedy", "optimal"]


@dataclass(frozen=True)
class SegmenterConfig:
    """Settings of the HMM segmenter (lengths in metres, times in seconds)."""

    search: Search = "optimal"
    dtw: bool = False
    relative: bool = True
    """Score each skill relative to how well its own training examples fit it."""
    max_span: int = 60
    """A segment joins at most this many candidate intervals."""
    min_duration_s: float = 0.2
    max_duration_s: float = 16.0
    rise_min_m: float = 0.03
    """A rise skill lifts the TCP at least this much."""
    rise_share: float = 0.7
    """A rise skill's TCP rises (faster than 1 cm/s) during at least this share of it."""
    approach_max_rise_m: float = 0.03
    """An approach skill never lifts the TCP by more than this."""
    rise_max_fall_m: float = 0.03
    """A rise skill never lets the TCP come down by more than this from its highest so far."""
    duration_weight: float = 3.0
    """Weight of the log duration prior (per segment) against the per-sample likelihoods."""
    segment_penalty: float = 0.0
    """Added per segment (negative values favour fewer segments)."""
    snap_s: float = 0.6
    """Cuts between an approach and a rise move to the rise's start or end within this."""
    snap_rise_speed: float = 0.02
    """Vertical TCP speed [m/s] that counts as rising for the snap."""
    rise_end_speed: float = 0.01
    """A rise ends where the TCP climbs slower than this [m/s] (the rise/fall dead band)."""
    repeat_penalty: float = -30.0
    """Added when a segment repeats the previous skill on the same object."""
    evidence_penalty: float = -500.0
    """Added when a segment lacks what its skill physically requires (an object that
    rises for move_with, slides for push, ...): a strong prior, not a veto."""
    open_end: bool = False
    """The demonstration goes on after its last sample (online): its last segment may be
    a skill that has only begun. It is scored against the first part of the skill's
    template (as much of it as the segment lasts of the skill's mean duration; not with
    ``dtw``), its duration prior counts only a segment longer than the mean, an approach's
    evidence asks only that nothing so far rules it out (:func:`physical_evidence`,
    :func:`hand_evidence`; a rise's is unchanged: an object rising with the hand is a
    move_with), and a rise needs to have lifted the TCP ``open_rise_min_m`` so far."""
    open_rise_min_m: float = 0.015
    """A last segment under way (``open_end``) is a rise once it lifted the TCP this much."""


def _states(config: SkillConfig, templates: Templates, n_objects: int) -> list[tuple[str, int]]:
    missing = [s for s in config.names if s not in templates.skills_]
    if missing:
        raise HandlfdError(
            f"the templates have no model for skill(s) {', '.join(missing)}; train templates that "
            "include them (`handlfd templates train`)."
        )
    return [(s, int(k)) for s in config.names for k in range(max(n_objects, 1))]


def _candidate_pairs(
    t: FloatArray, idx: NDArray[np.int64], config: SegmenterConfig
) -> NDArray[np.int64]:
    """The candidate segments as ``(P, 2)`` positions ``(a, b)``, ``a < b``, into ``idx``.

    A segment joins at most ``max_span`` intervals and lasts ``min_duration_s`` to
    ``max_duration_s`` (a first or last segment may be shorter).
    """
    pairs = []
    for a in range(idx.size - 1):
        for b in range(a + 1, min(idx.size, a + 1 + config.max_span)):
            dur = t[idx[b]] - t[idx[a]]
            if dur > config.max_duration_s:
                break
            if dur >= config.min_duration_s or (a == 0 or b == idx.size - 1):
                pairs.append((a, b))
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


@dataclass(frozen=True)
class _Gates:
    """Per candidate segment: which skills it may be, its length in samples and seconds."""

    rise_ok: NDArray[np.bool_]  # (P,) a rise skill may be this segment
    approach_ok: NDArray[np.bool_]  # (P,) an approach skill may be this segment
    n_samples: FloatArray  # (P,)
    durations: FloatArray  # (P,) s


def _gates(
    demo: Demonstration,
    idx: NDArray[np.int64],
    pairs_arr: NDArray[np.int64],
    config: SegmenterConfig,
    runs: list[list[int]],
) -> _Gates:
    """Whether each candidate segment is a rise, or could be an approach, by the TCP height
    (``runs``: the TCP's rises, :func:`~handlfd.segmentation.boundaries.rise_runs`).

    A rise lifts the TCP by ``rise_min_m`` (a last one under way, ``open_end``: by
    ``open_rise_min_m`` so far), climbs for ``rise_share`` of its samples and
    never comes down by ``rise_max_fall_m`` (from its highest so far: a hop over a cube,
    then the rise after the glide behind it, are two rises, not one; bench seed 1089101);
    an approach never lifts it by ``approach_max_rise_m`` (from its lowest so far) and
    neither starts nor ends in the middle of a rise.
    """
    t = demo.t
    z = np.nan_to_num(demo.p_ref_tcp[:, 2])
    rising = np.nan_to_num(demo.v_ref_tcp[:, 2]) > 0.01
    mid_rise = np.zeros(t.size, dtype=bool)  # inside the middle half of a rise's climb
    for r0, r1 in runs:
        z0, z1 = z[r0], z[min(r1, z.size - 1)]
        part = z[r0 : r1 + 1]
        mid_rise[r0 : r1 + 1] = (part > z0 + 0.25 * (z1 - z0)) & (part < z0 + 0.75 * (z1 - z0))
    first, last = idx[pairs_arr[:, 0]], idx[pairs_arr[:, 1]]
    climbing = np.concatenate([[0], np.cumsum(rising)])  # rising samples before each one
    share = (climbing[last + 1] - climbing[first]) / (last - first + 1)
    rise_ok = (z[last] - z[first] > config.rise_min_m) & (share > config.rise_share)
    for p in np.flatnonzero(pairs_arr[:, 1] == idx.size - 1):
        # The recording may end with the hand held still up there.
        rise_ok[p] = _rise_to_the_end(
            z[first[p] : last[p] + 1], rising[first[p] : last[p] + 1], config
        )
    up = np.zeros(len(pairs_arr))  # the most the TCP rises above its lowest so far
    down = np.zeros(len(pairs_arr))  # the most it comes down below its highest so far
    for i in np.unique(first).tolist():
        rows = np.flatnonzero(first == i)
        zs = z[i : int(last[rows].max()) + 1]
        up[rows] = np.maximum.accumulate(zs - np.minimum.accumulate(zs))[last[rows] - i]
        down[rows] = np.maximum.accumulate(np.maximum.accumulate(zs) - zs)[last[rows] - i]
    rise_ok &= down <= config.rise_max_fall_m
    # An approach neither starts nor ends in the middle of a rise (half a rise on either
    # side of a cut would hide the rise in two approaches).
    approach_ok = (up < config.approach_max_rise_m) & ~(mid_rise[first] | mid_rise[last])
    return _Gates(rise_ok, approach_ok, (last - first).astype(np.float64), t[last] - t[first])


#: At an online window's end, a rise's TCP within this [m] of its top still rises.
STILL_AT_TOP_M = 0.01


def _rise_to_the_end(zs: FloatArray, climb: NDArray[np.bool_], config: SegmenterConfig) -> bool:
    """Whether a last segment (TCP heights ``zs``, climbing samples ``climb``) is a rise, up
    to where it got (nearly) to the top, if it stayed there: at the recording's end, no
    lower than a rise may come down (``rise_max_fall_m``; 1 cm had cut a 0.4 s push with no
    cube sliding off the end of harsh 15 Hz seed 4200300 of the unseen-recordings bench,
    the hand 1.0 cm lower there); at an online window's end (``open_end``), where the hand
    may be starting down to the next approach, within :data:`STILL_AT_TOP_M`."""
    top = int(np.argmax(zs >= zs.max() - 0.005))
    fall = STILL_AT_TOP_M if config.open_end else config.rise_max_fall_m
    if zs[top:].min() > zs.max() - fall:
        climb, zs = climb[: top + 1], zs[: top + 1]
    lift = config.open_rise_min_m if config.open_end else config.rise_min_m
    return bool((zs[-1] - zs[0] > lift) and np.mean(climb) > config.rise_share)


def _score_segments(
    demo: Demonstration,
    cands: Candidates,
    templates: Templates,
    skill_config: SkillConfig,
    states: list[tuple[str, int]],
    config: SegmenterConfig,
    runs: list[list[int]],
) -> Scored:
    """Score every candidate segment as every (skill, object) state the gates let it be
    (``runs``: the TCP's rises, :func:`~handlfd.segmentation.boundaries.rise_runs`)."""
    idx = cands.index
    hand_only = demo.object_ids.size == 0
    # Without objects one "object slot" carries the hand features; the object features
    # weigh nothing there (they are absent, not zero).
    X = object_features(demo) if not hand_only else hand_features(demo)
    present = np.array(
        [not hand_only or f in HAND_FEATURES for f in skill_config.features], dtype=np.float64
    )
    pairs_arr = _candidate_pairs(demo.t, idx, config)
    P = len(pairs_arr)
    S = len(states)
    gates = _gates(demo, idx, pairs_arr, config, runs)
    rise_ok, approach_ok = gates.rise_ok, gates.approach_ok
    judge = hand_evidence if hand_only else physical_evidence
    evidence = judge(demo, idx, pairs_arr, rise_ok | approach_ok, open_end=config.open_end)
    per_sample = np.full((P, S), np.nan)
    score = np.full((P, S), np.nan)
    for rises, gate in ((True, rise_ok), (False, approach_ok)):
        skills = [
            s
            for s in skill_config.names
            if skill_config.skills[s].rises == rises and not (hand_only and s in NEEDS_OBJECTS)
        ]
        if not gate.any() or not skills:
            continue
        bounds = idx[pairs_arr[gate]]  # (G, 2) first and last sample of each segment
        # With an open end, a last segment may be the skill's first part only: one shorter
        # than every skill's mean is scored against their first parts only (below).
        under_way = config.open_end & (pairs_arr[gate, 1] == idx.size - 1)
        shortest = min(templates.skills_[s].duration_mean_s for s in skills)
        whole = ~(under_way & (gates.durations[gate] < shortest)) | config.dtw
        lls = np.full((len(skills), len(bounds), *X.shape[1:]), np.nan)  # (S', G, K, F)
        if whole.any():
            lls[:, whole] = _template_loglik(X, bounds[whole], templates, skills, config)
        for skill, ll in zip(skills, lls, strict=True):
            w = np.asarray(skill_config.feature_weights(skill)) * present
            tpl = templates.skills_[skill]
            share = gates.durations[gate] / tpl.duration_mean_s
            begun = under_way & (share < 1.0) & (not config.dtw)
            if begun.any():
                ll[begun] = _prefix_loglik(X, bounds[begun], templates, skill, share[begun], config)
            mean_ll = (ll * w).sum(axis=-1) / w.sum()  # (G, K)
            z_d = (gates.durations[gate] - tpl.duration_mean_s) / tpl.duration_std_s
            z_d = np.where(under_way, np.maximum(z_d, 0.0), z_d)  # it lasts this long at least
            seg_score = (
                gates.n_samples[gate, None] * mean_ll
                + (config.duration_weight * -0.5 * z_d**2 + config.segment_penalty)[:, None]
            )
            if skill in evidence:  # what the skill physically requires, as a strong prior
                seg_score = seg_score + np.where(
                    evidence[skill][gate], 0.0, config.evidence_penalty
                )
            for si, (s, k) in enumerate(states):
                if s == skill:
                    per_sample[gate, si] = mean_ll[:, k]
                    score[gate, si] = seg_score[:, k]
    return Scored(pairs_arr, score, per_sample)


def _prefix_loglik(
    X: FloatArray,
    bounds: NDArray[np.int64],
    templates: Templates,
    skill: str,
    share: FloatArray,
    config: SegmenterConfig,
) -> FloatArray:
    """Per-sample log-likelihood (G, K, F) of segments ``bounds`` (G, 2) that are the first
    ``share`` (G,) of a ``skill`` still under way: each resampled to that share of the
    template's length and scored by the template's forward pass (which has no end state:
    the segment may stop in any of the skill's phases)."""
    (K, F), L = X.shape[1:], templates.length
    G = len(bounds)
    lengths = np.clip(np.round(share * L).astype(np.int64), 2, L)
    seg = np.empty((G, L, K, F))  # each resampled to its length, padded with its last row
    for n in np.unique(lengths).tolist():
        rows = np.flatnonzero(lengths == n)
        seg[rows, :n] = resample_segments(X, bounds[rows, 0], bounds[rows, 1], n)
        seg[rows, n:] = seg[rows, n - 1 : n]
    seg = np.swapaxes(seg, 1, 2).reshape(G * K, L, F)
    steps = np.repeat(lengths, K)
    ll = templates.score_skills([skill], seg, relative=config.relative, steps=steps)[0]
    return ll.reshape(G, K, F)


def _template_loglik(
    X: FloatArray,
    bounds: NDArray[np.int64],
    templates: Templates,
    skills: list[str],
    config: SegmenterConfig,
) -> FloatArray:
    """Per-sample log-likelihood of each segment under each skill's template, per object and
    feature: (S, G, K, F) for X (T, K, F) and segments ``bounds`` (G, 2).

    All skills in one forward pass; a feature that is the same for every object (the hand's)
    is scored once per segment, not once per object.
    """
    G, (K, F), L = len(bounds), X.shape[1:], templates.length
    first, last = bounds[:, 0], bounds[:, 1]
    if config.dtw:  # each segment is aligned to each skill's mean first
        batch = np.swapaxes(resample_segments(X, first, last, L), 1, 2).reshape(G * K, L, F)
        return np.stack(
            [
                templates.score(s, batch, dtw=True, relative=config.relative).reshape(G, K, F)
                for s in skills
            ]
        )
    shared = [f for f in range(F) if np.all(X[:, 1:, f] == X[:, :1, f])]
    own = [f for f in range(F) if f not in shared]
    out = np.empty((len(skills), G, K, F))
    if shared:
        seg = resample_segments(X[:, 0, shared], first, last, L)  # (G, L, F')
        ll = templates.score_skills(skills, seg, columns=shared, relative=config.relative)
        out[:, :, :, shared] = ll[:, :, None, :]
    if own:
        seg = resample_segments(X[:, :, own], first, last, L)  # (G, L, K, F')
        seg = np.swapaxes(seg, 1, 2).reshape(G * K, L, len(own))
        ll = templates.score_skills(skills, seg, columns=own, relative=config.relative)
        out[:, :, :, own] = ll.reshape(len(skills), G, K, len(own))
    return out


def segment(
    demo: Demonstration,
    templates: Templates,
    *,
    config: SegmenterConfig | None = None,
    skill_config: SkillConfig | None = None,
    candidates: Candidates | None = None,
    t_end: float | None = None,
    before: tuple[str, int | None] | None = None,
) -> Labels:
    """Segment a processed demonstration into skills.

    ``t_end``: the last hand sample [s], where the last segment ends (the
    uniform time base may stop a fraction of a sample before it; default ``demo.t_end``).
    ``before``: the (skill, object) of a segment that ends where the demonstration starts
    (the part already segmented): the first segment follows it by the grammar, at its
    transition's cost; default None, the demonstration starts the sequence.

    A demonstration without objects (a hand-only recording) is cut by the hand
    features and the fingers alone (:func:`hand_evidence`); its segments name no object.

    Raises
    ------
    HandlfdError
        No segmentation the grammar allows.
    """
    config = config or SegmenterConfig()
    skill_config = skill_config or default_skill_config()
    cands = candidates or candidate_cuts(demo)
    states = _states(skill_config, templates, demo.object_ids.size)
    runs = rise_runs(demo, config)
    scored = _score_segments(demo, cands, templates, skill_config, states, config, runs)
    allowed, start = transitions(states, skill_config, config.repeat_penalty)
    if before is not None:
        start = enter_after(before, states, demo.object_ids, allowed, scored)
    search = optimal if config.search == "optimal" else greedy
    path = search(scored, cands.index.size, allowed, start)
    if path is None and config.search == "greedy":
        path = optimal(scored, cands.index.size, allowed, start)
    if path is None:
        raise HandlfdError(
            "no skill sequence allowed by the grammar explains this demonstration; check the "
            "recording (is the hand tracked throughout?) or the skill config."
        )
    t = demo.t
    bounds = [int(cands.index[a]) for a, _, _, _ in path] + [int(cands.index[path[-1][1]])]
    rises = [skill_config.skills[states[s][0]].rises for _, _, s, _ in path]
    bounds = snap_to_rises(demo, bounds, rises, runs, config.snap_s)
    bounds = end_approaches(demo, bounds, [skill_config.skills[states[s][0]] for *_, s, _ in path])
    times = cut_times(t, bounds, rises)
    segs = []
    for n, (_a, _b, s, p) in enumerate(path):
        skill, k = states[s]
        segs.append(
            Segment(
                skill,
                int(demo.object_ids[k]) if demo.object_ids.size else None,
                times[n],
                times[n + 1],
                {"score": round(float(scored.per_sample[p, s]), 4)},
            )
        )
    labels = finish_labels(
        _approaches_merged(demo, _merge_split_locates(demo, segs)),
        demo.end if t_end is None else t_end,
        {"method": "hmm", "search": config.search},
    )
    return mark_unknown(demo, labels, templates.unknown)  # segments no skill explains


#: A move_to between two locates of one object shorter than this [s] may be the hand rising
#: over the object in the middle of one locate (a glide near the table, skills.md).
LOCATE_HOP_S = 1.5
#: Horizontally this far [m] from its vertical axis the TCP is beside a cube, not over it.
FOOTPRINT_RADIUS_M = 0.035


def _merge_split_locates(demo: Demonstration, segs: list[Segment]) -> list[Segment]:
    """locate, a hop over X, locate -> one locate(X).

    A glide near the table rises over its object and comes down behind it: the
    cut-up glide reads locate, move_to, locate. It is one locate when the short
    move_to starts on one side of the object and the second locate ends on the
    other (the hand passed over it), and a glide passes over its object once. (Either
    part may have been given another object: the glide only reaches its object at the
    hop; harsh 4 Hz seed 64105.) A part read as a push whose object never slides is a
    glide too (harsh 4 Hz seeds 46105, 9105: push, hop, locate and locate, hop, push).
    A hand that rises from the object and reaches for it again (repeated
    touches) is two locates and a move_to: every such rise stays its own segment.
    """
    out: list[Segment] = []
    merged: set[int] = set()  # indices into out of locates that already hold a hop
    for seg in segs:
        if (
            len(out) >= 2
            and glides(demo, seg)
            and out[-1].skill == "move_to"
            and out[-1].end - out[-1].start < LOCATE_HOP_S
            and glides(demo, out[-2])
            and len(out) - 2 not in merged
        ):
            first = out[-2]
            over = [
                m
                for m in (seg.object, first.object)
                if _passes_over(demo, m, out[-1].start, seg.end)
            ]
            if over:
                out[-2:] = [Segment("locate", over[0], first.start, seg.end, dict(first.extra))]
                merged.add(len(out) - 1)
                continue
        out.append(seg)
    return out


def _approaches_merged(demo: Demonstration, segs: list[Segment]) -> list[Segment]:
    """locate(X) ending on X, then pick_up(X) -> one pick_up(X); locate(X), then push(X)
    -> one push(X).

    A locate ends when the hand rises or stops (skills.md); the rise after a touch (a
    locate ending on its object, the fingers closing) is a move_to. A hand that comes down
    on the object, stays on it and closes its fingers there is one pick up that paused:
    noise on the aperture can read its pause as a touch (harsh 12 Hz seed 52002: the
    approach read as a locate, the pick up only its last second). A glide that passes over
    the object ends beside it, not on it, and stays a locate. A hand that passes over a
    cube, comes down behind it and pushes it without rising in between approached it to
    push it (harsh 4-8 Hz seeds 84105, 84304: a push's approach over its cube read as a
    locate of it).
    """
    out: list[Segment] = []
    for seg in segs:
        prev = out[-1] if out else None
        if (
            prev is not None
            and prev.skill == "locate"
            and seg.skill in ("pick_up", "push")
            and seg.object is not None
            and prev.object == seg.object
            and (seg.skill == "push" or _ends_on(demo, prev))
        ):
            out[-1] = Segment(seg.skill, seg.object, prev.start, seg.end, dict(seg.extra))
            continue
        out.append(seg)
    return out


def _ends_on(demo: Demonstration, seg: Segment) -> bool:
    """Whether the TCP is within the footprint of the segment's object as it ends."""
    if seg.object is None or seg.object not in demo.object_ids:
        return False
    i = int(np.clip(np.searchsorted(demo.t, seg.end), 0, demo.t.size - 1))
    rel = demo.tcp_in_obj[i, demo.object_index(seg.object), :2]
    return bool(np.all(np.isfinite(rel)) and np.linalg.norm(rel) < FOOTPRINT_RADIUS_M)


def glides(demo: Demonstration, seg: Segment, slide_m_s: float = 0.02) -> bool:
    """A locate, or a push whose object never slides (no faster than ``slide_m_s``): a
    glide."""
    if seg.skill == "locate":
        return True
    if seg.skill != "push" or seg.object is None or seg.object not in demo.object_ids:
        return False
    i0, i1 = np.searchsorted(demo.t, [seg.start, seg.end])
    speed = demo.obj_speed[i0 : i1 + 1, demo.object_index(seg.object)]
    return bool(np.nan_to_num(speed).max(initial=0.0) <= slide_m_s)


def _passes_over(demo: Demonstration, marker: int | None, t0: float, t1: float) -> bool:
    """Whether the TCP is beside the object at ``t0`` and beside it on the other side at
    ``t1`` (horizontally outside its footprint both times, offsets pointing apart)."""
    if marker is None or marker not in demo.object_ids:
        return False
    k = demo.object_index(marker)
    i0, i1 = (int(np.clip(np.searchsorted(demo.t, t), 0, demo.t.size - 1)) for t in (t0, t1))
    a, b = demo.tcp_in_obj[i0, k, :2], demo.tcp_in_obj[i1, k, :2]
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return False
    outside = min(np.linalg.norm(a), np.linalg.norm(b)) > FOOTPRINT_RADIUS_M
    return bool(outside and float(a @ b) < 0.0)


def finish_labels(segs: list[Segment], t_end: float | None, extra: dict[str, object]) -> Labels:
    """Labels from segments, the last one stretched to ``t_end`` when given."""
    if t_end is not None and segs and t_end > segs[-1].end:
        last = segs[-1]
        segs[-1] = Segment(last.skill, last.object, last.start, float(t_end), last.extra)
    return Labels(tuple(segs), extra=extra)


__all__ = ["START", "SegmenterConfig", "segment"]
