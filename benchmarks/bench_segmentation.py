"""Segmentation speed: segment 60 s, train all 56 templates, batched vs per-call scoring.

Goals (issue 4): segment a 60 s recording at 30 Hz in under 1 s on one core;
train all 56 templates (7 skills x 8 features) in under 10 s. Beside the
batched forward pass, hmmlearn's ``score`` called once per segment and feature
on the same segments; the ratio is printed. Quality is measured by
``handlfd bench segmentation`` (see README).

    python benchmarks/bench_segmentation.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import logging
import tempfile
import time
from pathlib import Path

import numpy as np
from hmmlearn.hmm import GaussianHMM

from _timing import median_time
from handlfd.segmentation.api import load_templates, segment_demonstration
from handlfd.segmentation.hmm import forward_loglik
from handlfd.segmentation.training import segment_examples
from handlfd.synth import synthesize, synthesize_templates
from handlfd.workflow import process

logging.getLogger("hmmlearn").setLevel(logging.ERROR)


def main() -> None:
    tpl = load_templates(None)
    # About 60 s: both halves of scenarios 1 and 4 in one demonstration.
    syn = synthesize(
        "pick_up,place,pick_up,stack,push,pick_up,place,push", seed=5, hand_rate_hz=30, speed=0.55
    )
    demo = process(syn.recording).demonstration
    seg_time = median_time(lambda: segment_demonstration(demo, templates=tpl), 5)
    greedy_time = median_time(
        lambda: segment_demonstration(demo, search="greedy", templates=tpl), 3
    )

    with tempfile.TemporaryDirectory() as tmp:
        folders = synthesize_templates(Path(tmp) / "t", seed=0)
        from handlfd.recording import read_recording

        t0 = time.perf_counter()
        examples: dict = {}
        for f in folders:
            rec = read_recording(f)
            segment_examples(process(rec).demonstration, rec.labels, examples)
        t_process = time.perf_counter() - t0
        from handlfd.segmentation.templates import Templates

        t_fit = median_time(lambda: Templates().fit(examples), 1)

    rng = np.random.default_rng(0)
    X = rng.uniform(0, 1, (400, tpl.length, len(tpl.features)))
    hmms = tpl.skills_["pick_up"].hmms
    batched = median_time(lambda: forward_loglik(hmms, X), 5)
    models = []
    for h in hmms:
        m = GaussianHMM(
            n_components=h.means.size, covariance_type="diag", init_params="", params=""
        )
        m.startprob_, m.transmat_, m.means_, m.covars_ = (
            h.startprob,
            h.transmat,
            h.means[:, None],
            h.vars[:, None],
        )
        models.append(m)

    def per_call() -> None:
        for b in range(X.shape[0]):
            for f, m in enumerate(models):
                m.score(X[b, :, f : f + 1])

    naive = median_time(per_call, 1)
    print("## Segmentation speed (one core)\n")
    print(f"recording: {syn.recording.duration:.1f} s, 30 Hz hand and markers\n")
    print("| step | median time [s] | goal |")
    print("|---|---|---|")
    print(f"| segment (hmm, optimal search) | {seg_time:.3f} | < 1 s per 60 s |")
    print(f"| segment (hmm, greedy search) | {greedy_time:.3f} | |")
    print(f"| train 56 templates: fit only | {t_fit:.2f} | < 10 s |")
    print(f"| train 56 templates: process 63 recordings + fit | {t_process + t_fit:.2f} | |")
    print(f"| score 400 segments x 8 features, batched | {batched:.4f} | |")
    print(f"| the same with hmmlearn per segment and feature | {naive:.3f} | |")
    print(f"\nbatched scorer speed-up over hmmlearn per call: {naive / batched:.0f}x")
    per_60 = seg_time * 60.0 / syn.recording.duration
    print(
        f"segmentation time scaled to 60 s: {per_60:.2f} s ({'met' if per_60 < 1 else 'NOT met'})"
    )


if __name__ == "__main__":
    main()
