"""Segmentation under the recording conditions of ``bench_unseen.py``, against the rules.

Each condition of ``bench_unseen.CONDITIONS`` (hand size, camera pose, long marker
dropouts, flickering markers; with ``--rates`` also every noise level at 4-30 Hz) is
synthesized on the four scenarios, processed and segmented by the HMM segmenter and by
the rule-based baseline side by side; the table gives each one's frame accuracy and edit
score against the truth, and the HMM's share of the rules' frame errors. Seeds
``--seed + 1000 * condition + 100 * scenario + k`` are not used for templates or tuning.

    python benchmarks/bench_segmentation_conditions.py [--seeds 3] [--seed 200000]
                                                       [--rates] [--workers 2]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import logging
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from typing import Any

import numpy as np

from bench_unseen import CONDITIONS
from handlfd.synth import SCENARIOS, noise_preset

logging.getLogger("hmmlearn").setLevel(logging.ERROR)
METHODS = ("hmm", "rules")


def run(job: tuple[str, str, int]) -> dict[str, Any]:
    """One recording of a condition, processed and segmented by each method."""
    from handlfd import workflow
    from handlfd.segmentation.metrics import evaluate
    from handlfd.synth import synthesize

    condition, scenario, seed = job
    noise, rate, keywords, changes = CONDITIONS[condition]
    model = replace(noise_preset(noise), **changes)  # type: ignore[arg-type]
    syn = synthesize(scenario, seed=seed, noise=model, hand_rate_hz=rate, **keywords)  # type: ignore[arg-type]
    demo = workflow.process(syn.recording).demonstration
    row: dict[str, Any] = {"condition": condition}
    for method in METHODS:
        m = evaluate(syn.labels, workflow.segment(demo, method=method))
        row[method] = (m["frame_accuracy"], m["edit"])
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="Recordings per scenario.")
    parser.add_argument("--seed", type=int, default=200000, help="First seed.")
    parser.add_argument("--rates", action="store_true", help="Also every noise x rate.")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    names = [c for c in CONDITIONS if args.rates or not c.endswith(" Hz")]
    jobs = [
        (c, sc, args.seed + 1000 * list(CONDITIONS).index(c) + 100 * si + k)
        for c in names
        for si, sc in enumerate(SCENARIOS)
        for k in range(args.seeds)
    ]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(run, jobs))
    print(
        "| recordings | n | HMM frame acc. | HMM edit | rules frame acc. | rules edit "
        "| HMM errors / rules errors |"
    )
    print("|---|---|---|---|---|---|---|")
    for name in [*names, None]:
        sel = [r for r in rows if name is None or r["condition"] == name]
        hmm, rules = (np.array([r[m] for r in sel]) for m in METHODS)
        ratio = (1 - hmm[:, 0].mean()) / max(1 - rules[:, 0].mean(), 1e-9)
        print(
            f"| {name or 'all'} | {len(sel)} | {hmm[:, 0].mean():.4f} | {hmm[:, 1].mean():.1f} "
            f"| {rules[:, 0].mean():.4f} | {rules[:, 1].mean():.1f} | {ratio:.2f} |"
        )


if __name__ == "__main__":
    main()
