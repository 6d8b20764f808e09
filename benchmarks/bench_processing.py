"""Processing quality against ground truth, handlfd beside the plain baseline; and speed.

Quality: synthesized recordings of the four scenarios at clean / realistic /
harsh noise, hand rates 4-30 Hz, seeds never used while tuning (tuning used
201-204). The baseline: linear gap interpolation + 2 Hz zero-phase
Butterworth, no outlier handling (``handlfd.processing.quality``). Figures
are medians over recordings of each recording's median / p95.

Speed: ``process`` of a 60 s recording (30 Hz hand and markers, 3 objects)
on one core, beside a naive per-sample Python loop of the same alignment and
transforms.

    python benchmarks/bench_processing.py [--seeds 1000,1001,1002] [--quick]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse

import numpy as np

from _timing import median_time
from handlfd.benches.processing import baseline_process
from handlfd.geometry import transform_from_pq
from handlfd.processing.quality import errors_against_truth, estimate_of
from handlfd.processing.reference import estimate_reference
from handlfd.synth import SCENARIOS, synthesize
from handlfd.workflow import process

RATES = (4.0, 10.0, 15.0, 30.0)
FIGURES = (
    ("tcp_median_mm", "TCP median [mm]"),
    ("tcp_p95_mm", "TCP p95 [mm]"),
    ("tcp_z_angle_median_deg", "TCP z-axis median [deg]"),
    ("tcp_z_angle_p95_deg", "TCP z-axis p95 [deg]"),
    ("object_median_mm", "object median [mm]"),
    ("object_p95_mm", "object p95 [mm]"),
    ("max_orientation_step_deg", "max orientation step [deg]"),
)


def quality(noise: str, seeds: list[int]) -> tuple[list[dict], list[dict], int]:
    ours, base = [], []
    for si, scenario in enumerate(SCENARIOS):
        for i, seed in enumerate(seeds):
            rate = RATES[(si + i) % len(RATES)]  # every rate equally often
            demo = synthesize(scenario, seed=seed, noise=noise, hand_rate_hz=rate)  # type: ignore[arg-type]
            processed = process(demo.recording)
            ours.append(errors_against_truth(estimate_of(processed.demonstration), demo.truth))
            base.append(
                errors_against_truth(
                    baseline_process(demo.recording, processed.demonstration.t), demo.truth
                )
            )
    return ours, base, len(ours)


def naive_align_and_transform(rec, T_ref_cam) -> list:  # type: ignore[no-untyped-def]
    """Per hand sample: nearest marker observation by scan, 4x4 products in Python."""
    out = []
    for i, t in enumerate(rec.hand_t):
        row = {"keypoints": [T_ref_cam[:3, :3] @ kp + T_ref_cam[:3, 3] for kp in rec.keypoints[i]]}
        for m in rec.object_ids:
            best, best_dt = None, np.inf
            for r in range(rec.frame_t.shape[0]):
                tm = rec.frame_t[r, m]
                if np.isfinite(tm) and abs(tm - t) < best_dt:
                    best, best_dt = r, abs(tm - t)
            if best is not None and best_dt <= 0.1:
                row[m] = T_ref_cam @ transform_from_pq(rec.frame_p[best, m], rec.frame_q[best, m])
        out.append(row)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1000,1001,1002")
    parser.add_argument("--quick", action="store_true", help="one seed, no clean level")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    levels = ("realistic", "harsh") if args.quick else ("clean", "realistic", "harsh")
    if args.quick:
        seeds = seeds[:1]
    print("## Processing quality (medians over recordings; handlfd / baseline)\n")
    print("| noise | figure | handlfd | baseline | better |")
    print("|---|---|---|---|---|")
    all_better = True
    for noise in levels:
        ours, base, n = quality(noise, seeds)
        for key, name in FIGURES:
            a = float(np.median([r[key] for r in ours]))
            b = float(np.median([r[key] for r in base]))
            better = a < b
            if noise != "clean":
                all_better &= better
            print(
                f"| {noise} ({n} rec.) | {name} | {a:.2f} | {b:.2f} | {'yes' if better else 'no'} |"
            )
    print(f"\nhandlfd better on every figure (realistic, harsh): {'yes' if all_better else 'NO'}\n")

    demo = synthesize(
        ",".join(["push,pick_up,place,push"] * 3),
        seed=7,
        hand_rate_hz=30,
        marker_rate_hz=30,
        speed=1.0,
    )
    rec = demo.recording
    ref = estimate_reference(rec)
    fast = median_time(lambda: process(rec), 7)
    naive = median_time(lambda: naive_align_and_transform(rec, ref.T_ref_cam), 1)
    print("## Speed (one core)\n")
    print(
        f"recording: {rec.duration:.1f} s, {rec.n_hand_samples} hand samples at 30 Hz, "
        f"{len(rec.object_ids)} objects\n"
    )
    print("| step | median time [s] |")
    print("|---|---|")
    print(f"| handlfd process (everything) | {fast:.3f} |")
    print(f"| naive per-sample loop (alignment + transforms only) | {naive:.3f} |")
    print(
        f"\nratio naive / handlfd: {naive / fast:.1f}x; "
        f"goal under 0.5 s: {'met' if fast < 0.5 else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
