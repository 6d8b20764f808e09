"""How soon the online segmenter's windows show each cut: the lag a perfect confirmation
would have, beside the segmenter's own.

The online segmenter (``bench_online.py``) emits a cut once it is final: old enough
(``settle_s``), seen twice, not held by what the processing may still rewrite. Its lag is
bounded below by its windows: a cut cannot be emitted before an update's window shows it.
This benchmark measures that bound on the same recordings, with the confirmation replaced
by the answer (the offline segmentation, which the online one is judged against): a cut is
"shown" by an update whose window has every segment up to it as the offline segmentation
has it (skill, object, end within ``tolerance_s``).

- **online**: the segmenter as shipped (its lag from each segment's end).
- **floor, own updates**: the first of the online run's own updates that showed the cut:
  the best any confirmation could do on those updates.
- **floor, every S s**: a segmenter that updates every S s (and when the hand turns) and
  emits each cut the first time a window shows it: what the windows' evidence allows at
  that many updates per second, whatever they cost.

Lags are from the offline cut for the floors; every segment but the last, as in
``bench_online.py``; "after the first window" leaves out the segments that end before the
hand stream holds the 30 usable samples processing needs. The cost of an update is about
the same whatever the schedule (30-90 ms at 30 Hz): the updates per second are the cost.

    python benchmarks/bench_online_floor.py [--tune] [--seed-base S] [--every 0.2 0.05]
                                            [--workers 2]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import logging
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from bench_online import HELD_OUT, NOISE, TUNING, _first_window_end
from handlfd import workflow
from handlfd.recording import Segment
from handlfd.segmentation.online import OnlineSegmenter, replay
from handlfd.synth import synthesize

logging.getLogger("hmmlearn").setLevel(logging.ERROR)

#: Each update's time, the segments emitted before it and the segments it found.
Log = list[tuple[float, int, tuple[Segment, ...]]]


def _process(r):  # type: ignore[no-untyped-def]
    return workflow.process(r).demonstration


def _shows(found: tuple[Segment, ...], k: int, j: int, offline: list[Segment], tol: float) -> bool:
    """Whether segments ``found`` (those after the ``k`` emitted ones) have every segment
    from ``k`` to ``j`` as ``offline`` has it, each ending where it does (``tol`` [s])."""
    if not k <= j < len(offline) - 1 or j - k >= len(found) - 1:  # the last one has no end
        return False
    return all(
        (str(seg.skill), seg.object) == (str(off.skill), off.object)
        and abs(seg.end - off.end) <= tol
        for seg, off in zip(found[: j - k + 1], offline[k : j + 1], strict=True)
    )


class _Logged(OnlineSegmenter):
    """The online segmenter as shipped, each update's segments logged."""

    log: Log

    def _settled(self, found, previous):  # type: ignore[no-untyped-def]
        self.log.append((self.now, len(self._emitted), found))
        return super()._settled(found, previous)


class _Answered(OnlineSegmenter):
    """An online segmenter whose confirmation is the answer: each cut is emitted by the
    first update whose window shows it as ``offline`` has it."""

    offline: list[Segment]

    def _settled(self, found, previous):  # type: ignore[no-untyped-def]
        k = len(self._emitted)
        n = 0
        while _shows(found, k, k + n, self.offline, self.tolerance_s):
            n += 1
        return list(found[:n]), None


def _lags(labels_segments: tuple[Segment, ...], ends: list[float], first: float) -> list[Any]:
    return [
        (float(s.extra["final_at"]) - end, end >= first)
        for s, end in zip(labels_segments[:-1], ends, strict=False)
    ]


def _one(case: tuple[str, int, float, str, tuple[float, ...]]) -> dict[str, Any]:
    sequence, seed, rate, noise, every = case
    rec = synthesize(sequence, seed=seed, noise=noise, hand_rate_hz=rate).recording  # type: ignore[arg-type]
    offline = list(workflow.segment(workflow.process(rec).demonstration).segments)
    first = _first_window_end(rec)
    span = float(rec.hand_t[-1] - rec.hand_t[0])
    shipped = _Logged(_process)
    shipped.log = []
    labels = replay(rec, shipped)
    out: dict[str, Any] = {
        "name": f"{sequence} {noise} seed {seed} {rate:g} Hz",
        "online": _lags(labels.segments, [s.end for s in labels.segments], first),
        "online_ups": shipped.updates / span,
    }
    own = []
    for j, off in enumerate(offline[:-1]):
        shown = [now for now, k, found in shipped.log if _shows(found, k, j, offline, 0.15)]
        if shown:
            own.append((shown[0] - off.end, off.end >= first))
    out["own"] = own
    for step in every:
        answered = _Answered(_process, update_s=step)
        answered.offline = offline
        got = replay(rec, answered)
        out[step] = _lags(got.segments, [s.end for s in offline], first)
        out[(step, "ups")] = answered.updates / span
    return out


def _stats(lags: list[tuple[float, bool]]) -> str:
    x = np.array([a for a, _ in lags])
    later = np.array([a for a, ok in lags if ok])
    return (
        f"{np.median(x):.2f} / {np.percentile(x, 95):.2f} | "
        f"{np.median(later):.2f} / {np.percentile(later, 95):.2f} | {len(x)}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tune", action="store_true", help="the tuning recordings")
    parser.add_argument("--seed-base", type=int, help="the held-out sequences, seeds S, S+1, ...")
    parser.add_argument("--every", type=float, nargs="*", default=[0.2, 0.05])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    cases = TUNING if args.tune else HELD_OUT
    kind = "tuning" if args.tune else "held-out"
    if args.seed_base is not None:
        cases = [(seq, args.seed_base + i, rate) for i, (seq, _, rate) in enumerate(HELD_OUT)]
        kind = f"seeds {args.seed_base}-{args.seed_base + len(cases) - 1}"
    every = tuple(args.every)
    jobs = [(seq, seed, rate, noise, every) for noise in NOISE for seq, seed, rate in cases]
    print(f"{kind} recordings; lag median / p95 [s], each segment but the last\n")
    print("| recording | online | floor, own updates | " + " | ".join(
        f"floor, every {s:g} s" for s in every) + " |")  # fmt: skip
    print("|---" * (3 + len(every)) + "|")
    results = []
    with ProcessPoolExecutor(args.workers) as pool:
        for r in pool.map(_one, jobs):
            results.append(r)
            cells = [r["online"], r["own"], *(r[s] for s in every)]
            med = [f"{np.median([a for a, _ in c]):.2f}" if c else "-" for c in cells]
            print(f"| {r['name']} | " + " | ".join(med) + " |", flush=True)
    print("\n| schedule | lag median / p95 | after the first window | segments | updates/s |")
    print("|---|---|---|---|---|")
    ups = float(np.median([r["online_ups"] for r in results]))
    rows = [("online (as shipped)", "online", ups), ("floor, its own updates", "own", ups)]
    rows += [(f"floor, every {s:g} s", s, None) for s in every]
    for name, key, per_s in rows:
        lags = [x for r in results for x in r[key]]
        if per_s is None:
            per_s = float(np.median([r[(key, "ups")] for r in results]))
        print(f"| {name} | {_stats(lags)} | {per_s:.1f} |")


if __name__ == "__main__":
    main()
