"""Motions no skill explains (thesis 5.2): are they marked unknown, and normal ones not?

The four scenarios are synthesized with one foreign motion of each kind inserted
(``synthesize(..., foreign=(kind,))``: a wave, a shake, a circle, a pause with the hand
away) and without, on seeds that set nothing: the thresholds are calibrated on the template
recordings (``handlfd synth templates --seed 0``, the seeds drawn from seed 0), and the
motions were shaped on seeds 200-205. Each recording is segmented by the shipped templates.

A foreign motion counts as flagged when a segment marked unknown covers at least half of
it. A normal segment is one of the recordings without a foreign motion; its share flagged
is the false alarm rate.

    python benchmarks/bench_unknown.py [--seeds 10] [--first 1000] [--noise clean,realistic,harsh]
        [--hand-rate 15]

A hand stream sampled under about 5.5 Hz cannot show a hand shaken 2.5-3.3 times a second
(its fast motion is not known there, and a shake is marked only when it also turns).
"""

from __future__ import annotations

import argparse

from handlfd.segmentation.api import load_templates
from handlfd.segmentation.unknown import unknown_spans
from handlfd.synth import synthesize
from handlfd.synth.foreign import FOREIGN_KINDS
from handlfd.synth.synthesize import DEFAULT_HAND_RATE_HZ
from handlfd.workflow import process, segment

SCENARIOS = ("scenario1", "scenario2", "scenario3", "scenario4")
TUNING_SEEDS = (
    "template recordings (seed 0) for the thresholds; 200-205 to shape the motions and the "
    "measures, 206-215 (harsh pauses) for the rest measure"
)
GOAL_FLAGGED, GOAL_FALSE = 0.90, 0.05


def _covered(labels, start: float, end: float) -> bool:  # type: ignore[no-untyped-def]
    """Whether segments marked unknown cover at least half of ``[start, end]``."""
    cover = sum(max(0.0, min(s.end, end) - max(s.start, start)) for s in unknown_spans(labels))
    return cover >= 0.5 * (end - start)


def run(noise: str, seeds: list[int], rate: float) -> dict[str, tuple[int, int]]:
    """Per kind (and "normal"): (flagged, total); "refused": the normal recordings with a
    segment marked (``program`` refuses them until relabelled)."""
    templates = load_templates(None)
    out: dict[str, tuple[int, int]] = {}
    refused = recordings = 0
    for kind in ("normal", *FOREIGN_KINDS):
        hit = total = 0
        for scenario in SCENARIOS:
            for seed in seeds:
                foreign = () if kind == "normal" else (kind,)
                synth = synthesize(
                    scenario, seed=seed, noise=noise, foreign=foreign, hand_rate_hz=rate
                )
                labels = segment(process(synth.recording).demonstration, templates=templates)
                if kind == "normal":
                    hit += len(unknown_spans(labels))
                    total += len(labels)
                    refused += bool(unknown_spans(labels))
                    recordings += 1
                    continue
                for truth in (s for s in synth.labels if s.extra.get("foreign") == kind):
                    hit += _covered(labels, truth.start, truth.end)
                    total += 1
        out[kind] = (hit, total)
        if kind == "normal":
            out["refused"] = (refused, recordings)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=10, help="recordings per scenario and kind")
    parser.add_argument("--first", type=int, default=1000, help="the first held-out seed")
    parser.add_argument("--noise", default="clean,realistic,harsh")
    parser.add_argument("--hand-rate", type=float, default=DEFAULT_HAND_RATE_HZ, help="[Hz]")
    args = parser.parse_args()
    seeds = list(range(args.first, args.first + args.seeds))
    print(f"tuning: {TUNING_SEEDS}")
    print(f"held out: seeds {seeds[0]}-{seeds[-1]}, 4 scenarios each, hand {args.hand_rate:g} Hz")
    print(
        f"goals: foreign motions flagged >= {GOAL_FLAGGED:.0%}, normal segments <= {GOAL_FALSE:.0%}"
    )
    for noise in args.noise.split(","):
        result = run(noise, seeds, args.hand_rate)
        print(f"\nnoise {noise}")
        print(f"{'':8s} {'flagged':>9s} {'share':>7s}  goal")
        for kind, (hit, total) in result.items():
            share = hit / max(total, 1)
            if kind == "refused":
                goal = "normal recordings with a segment marked: program refuses them"
            elif kind == "normal":
                met = "met" if share <= GOAL_FALSE else "missed"
                goal = f"<= {GOAL_FALSE:.0%} {met}"
            else:
                goal = f">= {GOAL_FLAGGED:.0%} {'met' if share >= GOAL_FLAGGED else 'missed'}"
            print(f"{kind:8s} {hit:4d}/{total:<4d} {share:7.1%}  {goal}")


if __name__ == "__main__":
    main()
