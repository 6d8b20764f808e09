"""Simulation speed: segmented execution without rendering (goal >= 10x real time), rendering fps.

Quality (success rates, path lengths, thesis table 4.1) is ``handlfd bench simulation``.

    python benchmarks/bench_simulation.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import statistics
import time

from handlfd import workflow
from handlfd.simulation.video import VideoRecorder
from handlfd.synth import SCENARIOS, synthesize


def main() -> None:
    factors, fps = [], []
    for i, scenario in enumerate(SCENARIOS):
        syn = synthesize(scenario, seed=9900 + i, hand_rate_hz=15)
        taught = workflow.teach(syn.recording, motions=False)
        result = workflow.simulate(taught)
        factors.append(result.sim_time_s / result.wall_time_s)
        recorder = VideoRecorder()
        t0 = time.perf_counter()
        with_video = workflow.simulate(taught, video=recorder)
        elapsed = time.perf_counter() - t0
        render_s = max(elapsed - result.wall_time_s, 1e-9)
        fps.append(len(recorder.frames) / render_s)
        print(
            f"{scenario}: {result.sim_time_s:.1f} s simulated in {result.wall_time_s:.2f} s "
            f"({factors[-1]:.0f}x real time), {len(recorder.frames)} frames, success "
            f"{with_video.success}"
        )
    print()
    print("| measure | median | goal |")
    print("|---|---|---|")
    factor = statistics.median(factors)
    print(f"| segmented execution, no rendering | {factor:.0f}x real time | >= 10x |")
    print(f"| offscreen rendering 640x480 (EGL, CPU) | {statistics.median(fps):.0f} frames/s | |")


if __name__ == "__main__":
    main()
