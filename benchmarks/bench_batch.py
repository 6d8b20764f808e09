"""Batch speed: 16 recordings through the chain on 2 workers against 1.

Goal (issue 17): 2 workers at least 1.7x faster than 1 on 2 cores. The recordings are
synthesized (the four scenarios, 15 Hz hand, four seeds each, realistic noise, demonstrated
at the synthesizer's speed, or ``--speed`` times it);
each batch (process, segment, program with the DMPs, segmented simulation: a run folder
per recording) is timed whole, imports, worker start-up and all, into a fresh folder:
1 worker (this process) beside 2 local processes and, when Ray is installed, a local Ray of
2 workers. The summaries must agree apart from their timings; the script says so (and
exits 1 when they do not). The machine is shared: medians over ``--repeats``, each
repeat running every engine once, one after the other.

    python benchmarks/bench_batch.py [--repeats 1] [--per-scenario 4] [--speed 1] [--keep DIR]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from handlfd import workflow
from handlfd.extras import missing
from handlfd.synth import SCENARIOS, synthesize
from handlfd.workflow.batch import TIMING_COLUMNS

GOAL = 1.7
SEEDS_FROM = 1700


def recordings(root: Path, per_scenario: int, speed: float) -> Path:
    """``per_scenario`` recordings of each scenario in ``root/recs``, demonstrated at
    ``speed`` (1: the synthesizer's demonstrator, 1.5: half as fast again)."""
    recs = root / "recs"
    for name in SCENARIOS:
        for k in range(per_scenario):
            seed = SEEDS_FROM + k
            synthesize(name, seed=seed, hand_rate_hz=15.0, speed=speed).write(
                recs / f"{name}-{seed}"
            )
    return recs


def _cpu() -> float:
    """CPU time [s] of this process and its finished children."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def timed(recs: Path, out: Path, engine: str, workers: int) -> tuple[float, list[dict]]:
    """Wall time [s] of one batch into a fresh ``out``, and its rows."""
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    result = workflow.batch([recs], out, workers=workers, engine=engine)  # type: ignore[arg-type]
    return time.perf_counter() - t0, result.rows


def _without_timings(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--per-scenario", type=int, default=4)
    parser.add_argument(
        "--speed", type=float, default=1.0, help="The demonstrator's speed (1.5: shorter)."
    )
    parser.add_argument(
        "--keep", type=Path, default=None, help="Keep the recordings and runs here."
    )
    args = parser.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    root = args.keep or Path(tempfile.mkdtemp(prefix="bench-batch-"))
    recs = recordings(root, args.per_scenario, args.speed)
    n = len(list(recs.iterdir()))
    runs = [("inline", 1), ("processes", 2)]
    if missing("ray", "cluster", "batch") is None:
        runs.append(("ray", 2))
    else:
        print("Ray not installed (pip install 'handlfd[cluster]'): its row is left out")
    walls: dict[tuple[str, int], list[float]] = {r: [] for r in runs}
    cpus: dict[tuple[str, int], list[float]] = {r: [] for r in runs}
    summaries: dict[tuple[str, int], list[dict]] = {}
    load0 = os.getloadavg()[0]
    for _ in range(max(1, args.repeats)):
        for engine, workers in runs:
            c0 = _cpu()
            wall, rows = timed(recs, root / f"out-{engine}-{workers}", engine, workers)
            walls[engine, workers].append(wall)
            cpus[engine, workers].append(_cpu() - c0)
            summaries[engine, workers] = _without_timings(rows)
    base = statistics.median(walls["inline", 1])
    print(f"\n{n} recordings ({args.per_scenario} per scenario, 15 Hz, speed {args.speed:g}), "
          f"{os.cpu_count()} CPUs, median of {max(1, args.repeats)}; load average "
          f"{load0:.1f} before, {os.getloadavg()[0]:.1f} after (other work on the machine "
          "takes its share of the CPUs from every engine)")  # fmt: skip
    print("| engine | workers | wall [s] | CPU [s] | speed-up vs 1 worker | goal |")
    print("|---|---|---|---|---|---|")
    for engine, workers in runs:
        wall = statistics.median(walls[engine, workers])
        cpu = statistics.median(cpus[engine, workers])
        goal = (
            "" if workers == 1 else f">= {GOAL}x: " + ("met" if base / wall >= GOAL else "not met")
        )
        cpu_cell = "-" if engine == "ray" else f"{cpu:.1f}"  # Ray's workers are not children
        print(f"| {engine} | {workers} | {wall:.1f} | {cpu_cell} | {base / wall:.2f}x | {goal} |")
    first = summaries["inline", 1]
    same = all(s == first for s in summaries.values())
    ok = sum(1 for r in first if r["success"] and not r["error"])
    print(f"\nsummary the same on every engine apart from timings: {'yes' if same else 'NO'}")
    print(f"recordings through the chain and run successfully: {ok} of {n}")
    if args.keep is None:
        shutil.rmtree(root, ignore_errors=True)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
