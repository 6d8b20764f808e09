"""Online segmentation against the offline one: lag, agreement, accuracy, cost per sample.

Goals (issue 16), on recordings not used for tuning (the settings and the test levels were
chosen on seeds 3, 4 of ``pick_up@A,place`` and seed 101 of scenario 1), every noise level:
lag from a segment's end to its emission median <= 0.5 s, p95 <= 1.0 s; agreement with the
offline segmentation (edit >= 0.95, frame agreement >= 0.95); frame accuracy against the
truth within 0.02 of the offline one; <= 2 ms of wall time per sample (hand and marker rows).

    python benchmarks/bench_online.py [--update-s 0.5]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import logging
import time

import numpy as np

from handlfd import workflow
from handlfd.segmentation.metrics import edit_score, evaluate, frame_accuracy
from handlfd.synth import synthesize

logging.getLogger("hmmlearn").setLevel(logging.ERROR)

#: (sequence, seed, hand rate [Hz]) per noise level: seeds never used for tuning.
CASES = [("scenario1", 301, 10.0), ("scenario4", 302, 15.0)]
NOISE = ("clean", "realistic", "harsh")


def _row(name: str, value: float, goal: str, ok: bool) -> str:
    return f"| {name} | {value:.3f} | {goal} | {'yes' if ok else 'NO'} |"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--update-s", type=float, default=0.25)
    parser.add_argument("--settle-s", type=float, default=0.5)
    args = parser.parse_args()
    lags, agree, edits, gaps, costs = [], [], [], [], []
    print("| recording | segments | frame agr. | edit | acc. online | acc. offline | ms/sample |")
    print("|---|---|---|---|---|---|---|")
    for noise in NOISE:
        for sequence, seed, rate in CASES:
            syn = synthesize(sequence, seed=seed, noise=noise, hand_rate_hz=rate)  # type: ignore[arg-type]
            rec = syn.recording
            offline = workflow.segment(workflow.process(rec).demonstration)
            t0 = time.perf_counter()
            online = workflow.segment_online(rec, update_s=args.update_s, settle_s=args.settle_s)
            wall = time.perf_counter() - t0
            rows = rec.n_hand_samples + rec.marker_t.shape[0] + rec.frame_t.shape[0]
            lags += [s.extra["final_at"] - s.end for s in online.segments[:-1]]
            agree.append(frame_accuracy(offline, online))
            edits.append(edit_score(offline, online) / 100)
            acc_on = evaluate(syn.labels, online)["frame_accuracy"]
            acc_off = evaluate(syn.labels, offline)["frame_accuracy"]
            gaps.append(acc_off - acc_on)
            costs.append(1000 * wall / rows)
            print(
                f"| {sequence} {noise} seed {seed} {rate:g} Hz | {len(online)} | {agree[-1]:.3f} "
                f"| {edits[-1]:.3f} | {acc_on:.3f} | {acc_off:.3f} | {costs[-1]:.1f} |"
            )
    print(f"\nupdate every {args.update_s} s, settle {args.settle_s} s "
          "(lags: every segment but the last, emitted at the end)\n")  # fmt: skip
    print("| figure | value | goal | met |\n|---|---|---|---|")
    med, p95 = float(np.median(lags)), float(np.percentile(lags, 95))
    print(_row("lag median [s]", med, "<= 0.5", med <= 0.5))
    print(_row("lag p95 [s]", p95, "<= 1.0", p95 <= 1.0))
    print(_row("frame agreement (min)", min(agree), ">= 0.95", min(agree) >= 0.95))
    print(_row("edit agreement (min)", min(edits), ">= 0.95", min(edits) >= 0.95))
    print(_row("offline - online accuracy (max)", max(gaps), "<= 0.02", max(gaps) <= 0.02))
    print(_row("cost [ms/sample] (median)", float(np.median(costs)), "<= 2", np.median(costs) <= 2))


if __name__ == "__main__":
    main()
