"""The search over candidate cuts: the grammar as transition costs between (skill, object)
states, the best path by dynamic programming (``optimal``, semi-Markov) or the thesis's
greedy prefixes (``greedy``), and the entry after a segment that came before."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.vocabulary import SkillConfig

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Scored:
    """Scores of all candidate segments: score[pair, state] (NaN where not allowed)."""

    pairs: NDArray[np.int64]  # (P, 2) candidate positions (a, b), a < b
    score: FloatArray  # (P, S)
    per_sample: FloatArray  # (P, S)


def transitions(
    states: list[tuple[str, int]], config: SkillConfig, repeat_penalty: float
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """cost[prev, next] (0 allowed, -inf not) and allowed_start[next] over (skill, object) states.

    Repeating the same skill on the same object costs ``repeat_penalty``: a
    time-normalised template fits two halves of one approach better than the
    whole, and this prior keeps one motion one segment.
    """
    # Skills done while holding keep the held object; move_to keeps the object it leaves.
    keeps_object = {n for n, sk in config.skills.items() if sk.held == "yes"} | {"move_to"}
    S = len(states)
    cost = np.full((S, S), -np.inf)
    start = np.zeros(S, dtype=bool)
    for j, (s, k) in enumerate(states):
        start[j] = config.may_follow(None, s)
        for i, (s0, k0) in enumerate(states):
            if not config.may_follow(s0, s):
                continue
            if s in keeps_object and k != k0:
                continue
            cost[i, j] = repeat_penalty if (s0, k0) == (s, k) else 0.0
    return cost, start


def enter_after(
    before: tuple[str, int | None],
    states: list[tuple[str, int]],
    object_ids: NDArray[np.int64],
    allowed: FloatArray,
    scored: Scored,
) -> NDArray[np.bool_]:
    """The states a first segment may be after ``before`` (skill, object marker; any
    object's state of that skill when the marker is None or not in the demonstration); the
    transition's cost (the repeat penalty) is added to the first segments' scores."""
    skill, marker = before
    ids = [int(i) for i in object_ids]
    prev = [
        i
        for i, (s, k) in enumerate(states)
        if s == skill and (marker not in ids or ids[k] == marker)
    ]
    if not prev:
        raise HandlfdError(f"no skill {skill!r} in the skill config to continue from.")
    entry = allowed[prev].max(axis=0)  # (S,) the best transition into each state
    first = scored.pairs[:, 0] == 0
    scored.score[first] += entry[None, :]
    return np.isfinite(entry)


def optimal(scored: Scored, n_cands: int, allowed: NDArray[np.bool_], start: NDArray[np.bool_]):  # type: ignore[no-untyped-def]
    """The best path over the candidates (dynamic programming, semi-Markov): the segments
    that end at one candidate are weighed together, the first best one kept on a tie."""
    S = allowed.shape[0]
    best = np.full((n_cands, S), -np.inf)
    back = np.zeros((n_cands, S, 3), dtype=np.int64)  # (a, previous state, pair) per (b, s)
    seg_all = np.where(np.isfinite(scored.score), scored.score, -np.inf)
    order = np.argsort(scored.pairs[:, 1], kind="stable")
    ends = scored.pairs[order, 1]
    for b in range(1, n_cands):
        rows = order[np.searchsorted(ends, b) : np.searchsorted(ends, b, side="right")]
        if rows.size == 0:
            continue
        a = scored.pairs[rows, 0]
        trans = best[a][:, :, None] + allowed  # allowed: transition costs (S_prev, S)
        prev_state = np.argmax(trans, axis=1)  # (m, S)
        cand = np.take_along_axis(trans, prev_state[:, None, :], axis=1)[:, 0] + seg_all[rows]
        first = a == 0
        cand[first] = np.where(start, seg_all[rows[first]], -np.inf)
        prev_state[first] = -1
        win = np.argmax(cand, axis=0)  # (S,) the first of the best
        value = cand[win, np.arange(S)]
        better = value > best[b]
        best[b, better] = value[better]
        back[b, better] = np.stack([a[win], prev_state[win, np.arange(S)], rows[win]], axis=1)[
            better
        ]
    last = n_cands - 1
    if not np.isfinite(best[last]).any():
        return None
    path = []
    b, s = last, int(np.argmax(best[last]))
    while b > 0:
        a_, s_prev, p = (int(v) for v in back[b, s])
        path.append((a_, b, s, p))
        b, s = a_, s_prev
    return path[::-1]


def greedy(scored: Scored, n_cands: int, allowed: NDArray[np.bool_], start: NDArray[np.bool_]):  # type: ignore[no-untyped-def]
    by_start: dict[int, list[int]] = {}
    for p, (a, _) in enumerate(scored.pairs):
        by_start.setdefault(int(a), []).append(p)
    path = []
    a, state = 0, -1
    while a < n_cands - 1:
        ok = start if state < 0 else np.isfinite(allowed[state])
        best, choice = -np.inf, None
        for p in by_start.get(a, []):
            vals = np.where(ok & np.isfinite(scored.per_sample[p]), scored.per_sample[p], -np.inf)
            s = int(np.argmax(vals))
            # A prefix that leaves a remainder no skill can follow is no choice.
            if vals[s] > best:
                best, choice = vals[s], (int(scored.pairs[p, 1]), s, p)
        if choice is None:
            return None
        b, s, p = choice
        path.append((a, b, s, p))
        a, state = b, s
    return path
