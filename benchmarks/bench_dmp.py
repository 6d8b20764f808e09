"""DMP learning + adaptation speed: every segment's DMP learned and sent to relocated goals.

Per scenario (synthesized, realistic noise, 30 Hz, HMM-free: true segments), the
median wall time of ``learn_segment_dmps`` + ``adapt_with_dmps`` for one
relocated object, beside movement_primitives run as shipped (its Cython Euler
step calling the forcing term at every 1 ms step) and its pure-Python steps
(at handlfd's 2 ms step).
Target: under 0.5 s per recording.

    python benchmarks/bench_dmp.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import contextlib

import numpy as np

import handlfd.generalization.dmp as dmp_module
from _timing import median_time
from handlfd.generalization.relocation import adapt_with_dmps
from handlfd.skills.program import program_from_demonstration
from handlfd.synth import SCENARIOS, synthesize
from handlfd.workflow import process


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print("| scenario | demo [s] | segments | handlfd [s] | shipped [s] | Python [s] | ratio |")
    print("|---|---|---|---|---|---|---|")
    shipped, int_dt = dmp_module._tabulated_forcing, dmp_module.INT_DT
    original = dmp_module.SegmentDMP.generate

    def pure_python(self, start=None, goal=None):  # type: ignore[no-untyped-def]
        return original(self, start, goal, compiled=False)

    ratios = []
    for si, scenario in enumerate(SCENARIOS):
        syn = synthesize(scenario, seed=9800 + si, hand_rate_hz=30.0)
        demo = process(syn.recording).demonstration
        program = program_from_demonstration(demo, syn.labels)
        marker = sorted(program.objects)[0]
        moved = program.relocated({marker: (0.05, -0.04, 20.0)})

        def run(demo=demo, labels=syn.labels, program=program, moved=moved) -> None:  # type: ignore[no-untyped-def]
            adapt_with_dmps(demo, labels, program, moved)

        ours = median_time(run, args.repeats)
        dmp_module._tabulated_forcing = lambda dmp: contextlib.nullcontext()  # type: ignore[assignment]
        dmp_module.INT_DT = 0.001  # movement_primitives' default internal step
        try:
            as_shipped = median_time(run, args.repeats)
        finally:
            dmp_module._tabulated_forcing, dmp_module.INT_DT = shipped, int_dt
        dmp_module.SegmentDMP.generate = pure_python  # type: ignore[method-assign]
        try:
            python = median_time(run, max(1, args.repeats // 2))
        finally:
            dmp_module.SegmentDMP.generate = original  # type: ignore[method-assign]
        ratios.append(as_shipped / ours)
        print(
            f"| {scenario} | {syn.recording.hand_t[-1]:.1f} | {len(syn.labels.segments)} | "
            f"{ours:.3f} | {as_shipped:.3f} | {python:.3f} | {as_shipped / ours:.1f}x |"
        )
    print(f"\nmedian speed-up over movement_primitives as shipped: {np.median(ratios):.1f}x")


if __name__ == "__main__":
    main()
