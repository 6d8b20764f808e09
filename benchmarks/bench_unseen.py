"""Segmented reproduction on recordings unlike the ones the project was tuned on.

Every noise level at hand rates 4-30 Hz, and recordings made with the synthesizer's hand,
camera and dropouts changed beyond what it draws (another hand size, another camera height
and tilt, other dropout patterns), on seeds 80000+ that no tuning ever looked at. Each
recording is processed, segmented by the HMM and executed on the simulated arm; success:
every cube within 2 cm of where the demonstration left it and every step reached.

    python benchmarks/bench_unseen.py [--seeds 2] [--seed 80000] [--workers 2]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import argparse
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from typing import Any

import numpy as np

from handlfd.errors import HandlfdError
from handlfd.synth import SCENARIOS, noise_preset

#: name -> (noise level, hand rate [Hz], synthesize keywords, noise model changes)
CONDITIONS: dict[str, tuple[str, float, dict[str, float], dict[str, Any]]] = {
    **{
        f"{noise} {rate:g} Hz": (noise, rate, {}, {})
        for noise in ("clean", "realistic", "harsh")
        for rate in (4.0, 8.0, 15.0, 30.0)
    },
    "small hand (0.72)": ("realistic", 15.0, {"hand_scale": 0.72}, {}),
    "large hand (1.3)": ("realistic", 15.0, {"hand_scale": 1.3}, {}),
    "camera high, far (1.4 m, 80 deg)": (
        "realistic",
        15.0,
        {"camera_distance_m": 1.4, "camera_elevation_deg": 80.0},
        {},
    ),
    "camera low, tilted (0.6 m, 22 deg)": (
        "realistic",
        15.0,
        {"camera_distance_m": 0.6, "camera_elevation_deg": 22.0},
        {},
    ),
    "long dropouts (1.5 s mean, 5 s max)": (
        "realistic",
        15.0,
        {},
        {"dropout_rate_near_hand_hz": 0.6, "dropout_mean_s": 1.5, "dropout_max_s": 5.0},
    ),
    "flickering markers (3/s near the hand)": (
        "realistic",
        15.0,
        {},
        {"dropout_rate_near_hand_hz": 3.0, "dropout_mean_s": 0.12, "dropout_max_s": 0.4},
    ),
}


def run(job: tuple[str, str, int]) -> dict[str, Any]:
    """One recording of a condition, processed, segmented, executed."""
    from handlfd import workflow
    from handlfd.simulation.events import PushResult
    from handlfd.synth import synthesize

    condition, scenario, seed = job
    noise, rate, keywords, changes = CONDITIONS[condition]
    model = replace(noise_preset(noise), **changes)  # type: ignore[arg-type]
    row: dict[str, Any] = {"condition": condition, "scenario": scenario, "seed": seed}
    try:
        syn = synthesize(scenario, seed=seed, noise=model, hand_rate_hz=rate, **keywords)  # type: ignore[arg-type]
        taught = workflow.teach(syn.recording, with_program=False)
        row["segments_right"] = [s.skill for s in taught.labels.segments] == [
            s.skill for s in syn.labels.segments
        ]
        result = workflow.simulate(taught)
        row.update(
            success=result.success,
            max_error_m=max(v["error_m"] for v in result.objects.values()),
            pushes=[e.error_m for e in result.events if isinstance(e, PushResult)],
            not_reached=[st.what for st in result.steps if not st.reached],
        )
    except HandlfdError as exc:
        row.update(success=False, max_error_m=float("nan"), pushes=[], error=str(exc))
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2, help="Recordings per scenario.")
    parser.add_argument("--seed", type=int, default=80000, help="First seed.")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [
        (c, sc, args.seed + 1000 * ci + 100 * si + k)
        for ci, c in enumerate(CONDITIONS)
        for si, sc in enumerate(SCENARIOS)
        for k in range(args.seeds)
    ]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(run, jobs))
    for r in rows:
        if not r["success"]:
            why = r.get("error") or (
                f"max error {1000 * r['max_error_m']:.0f} mm"
                + (f", not reached: {r['not_reached']}" if r.get("not_reached") else "")
                + ("" if r.get("segments_right") else ", skills segmented wrong")
            )
            print(f"  failed: {r['condition']}, {r['scenario']} seed {r['seed']}: {why}")
    for r in rows:
        off = [p for p in r["pushes"] if p > 0.01]
        if off:
            mm = ", ".join(f"{1000 * p:.1f}" for p in off)
            print(f"  push off by {mm} mm: {r['condition']}, {r['scenario']} seed {r['seed']}")
    print(
        "\n| recordings | runs | skill sequence right | segmented success "
        "| median max error [mm] | pushes within 1 cm | push error median / p95 / max [mm] |"
    )
    print("|---|---|---|---|---|---|---|")
    for name in [*CONDITIONS, None]:
        sel = [r for r in rows if name is None or r["condition"] == name]
        pushes = np.array([p for r in sel for p in r["pushes"]])
        errs = np.array([r["max_error_m"] for r in sel], dtype=float)
        print(
            f"| {name or 'all'} | {len(sel)} | "
            f"{sum(bool(r.get('segments_right')) for r in sel)} | "
            f"{100 * np.mean([r['success'] for r in sel]):.0f} % | "
            f"{1000 * np.nanmedian(errs):.1f} | "
            f"{np.sum(pushes <= 0.01)} of {pushes.size} | "
            + (
                f"{1000 * np.median(pushes):.1f} / {1000 * np.percentile(pushes, 95):.1f} / "
                f"{1000 * pushes.max():.1f} |"
                if pushes.size
                else "|"
            )
        )


if __name__ == "__main__":
    main()
