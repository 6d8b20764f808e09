"""Whole-command speed: each ``handlfd`` verb as a user runs it, imports and all.

Goals (issue 16), a 60 s recording at 30 Hz: ``segment`` under 1 s without its
chart and under 2 s with it; ``process --no-plots`` under 0.7 s; ``--help``
under 0.3 s; ``inspect`` under 0.5 s. Each command runs as a subprocess
(``python -m handlfd ...``), several times; the median is printed beside two
baselines timed in the same run: the import-only floor (``python -c "import
handlfd.cli"``) and the rule-based segmenter as a whole command (``segment
--method rules --no-chart``), the competitor of the issue. Beside the wall time,
the CPU time (user + system) of the command: on a busy machine it moves less.
Each command runs once untimed first, so that it runs from cached bytecode as an
installed package does.

    python benchmarks/bench_commands.py [--repeats 5] [--keep DIR] [--only WORD]
                                        [--against CHECKOUT]

``--against CHECKOUT`` (another checkout of handlfd, e.g. ``git worktree add /tmp/old
v0``) times its commands in the same run, each run of ours followed by one of its, and
prints the ratio: today's path beside the one it replaces.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: About 60 s at 30 Hz: both halves of scenarios 1 and 4 (16 segments), as in
#: bench_segmentation.py.
SEQUENCE = "pick_up,place,pick_up,stack,push,pick_up,place,push"

#: (name, arguments after ``python``, goal [s] or None); REC, RUN and S are
#: replaced by paths in the temporary folder.
COMMANDS: tuple[tuple[str, tuple[str, ...], float | None], ...] = (
    ("import handlfd.cli (floor)", ("-c", "import handlfd.cli"), None),
    ("handlfd --help", ("-m", "handlfd", "--help"), 0.3),
    ("inspect REC", ("-m", "handlfd", "inspect", "REC"), 0.5),
    (
        "process REC --out RUN --no-plots",
        ("-m", "handlfd", "process", "REC", "--out", "RUN", "--no-plots", "--force"),
        0.7,
    ),
    ("process REC --out RUN", ("-m", "handlfd", "process", "REC", "--out", "RUN", "--force"), None),
    (
        "segment REC --out S.json --no-chart",
        ("-m", "handlfd", "segment", "REC", "--out", "S", "--no-chart", "--force"),
        1.0,
    ),
    ("segment REC --out S.json", ("-m", "handlfd", "segment", "REC", "--out", "S", "--force"), 2.0),
    (
        "segment --method rules --no-chart (competitor)",
        (
            "-m",
            "handlfd",
            "segment",
            "REC",
            "--out",
            "S",
            "--method",
            "rules",
            "--no-chart",
            "--force",
        ),
        None,
    ),
)
FLOOR, COMPETITOR = COMMANDS[0][0], COMMANDS[-1][0]


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_once(args: list[str], env: dict[str, str]) -> tuple[float, float] | None:
    """Wall and CPU time [s] of one run of ``python ARGS``; None when it fails."""
    cpu0, t0 = _children_cpu(), time.perf_counter()
    done = subprocess.run([sys.executable, *args], env=env, capture_output=True, check=False)
    elapsed, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
    return (elapsed, cpu) if done.returncode == 0 else None


def _medians(
    runs: list[tuple[float, float] | None],
) -> tuple[float | None, float | None]:
    """Median wall and CPU time [s] of the runs (None when one of them failed)."""
    ok = [r for r in runs if r is not None]
    if not ok or len(ok) < len(runs):
        return None, None
    return statistics.median(r[0] for r in ok), statistics.median(r[1] for r in ok)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs of each command")
    parser.add_argument("--keep", type=Path, help="synthesize into this folder and keep it")
    parser.add_argument(
        "--only", help="time only the commands whose name holds this word (and the baselines)"
    )
    parser.add_argument(
        "--against", type=Path, help="another checkout of handlfd, timed in the same run"
    )
    args = parser.parse_args()
    commands = [
        c for c in COMMANDS if not args.only or args.only in c[0] or c[0] in (FLOOR, COMPETITOR)
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    env.setdefault("MUJOCO_GL", "egl")
    # An installed package runs from its cached bytecode (pip compiles it; an editable
    # install caches it on the first import). With PYTHONDONTWRITEBYTECODE set and none
    # cached yet, as on the machine these figures were first taken on, every command
    # compiled ~50 modules anew: 50-100 ms of each run.
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    other = None
    if args.against is not None:
        src = args.against / "src"
        if not (src / "handlfd").is_dir():
            parser.error(f"--against: {args.against} is not a checkout of handlfd (no src/handlfd)")
        other = {**env, "PYTHONPATH": str(src.resolve())}
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        rec, run, seg = folder / "rec", folder / "run", folder / "segments.json"
        if not rec.exists():
            synth = ["-m", "handlfd", "synth", SEQUENCE, "--out", str(rec), "--seed", "5"]
            synth += ["--hand-rate", "30", "--speed", "0.55"]
            subprocess.run([sys.executable, *synth], env=env, capture_output=True, check=True)
        paths = {"REC": str(rec), "RUN": str(run), "S": str(seg)}
        medians: dict[str, float | None] = {}
        cpus: dict[str, float | None] = {}
        theirs: dict[str, float | None] = {}
        for name, argv, _ in commands:
            cmd = [paths.get(a, a) for a in argv]
            ours: list[tuple[float, float] | None] = []
            old: list[tuple[float, float] | None] = []
            run_once(cmd, env)  # once untimed: its bytecode cached, as after an install
            if other is not None:
                run_once(cmd, other)
            for _ in range(max(1, args.repeats)):
                ours.append(run_once(cmd, env))
                if other is not None:
                    old.append(run_once(cmd, other))
            medians[name], cpus[name] = _medians(ours)
            theirs[name] = _medians(old)[0] if other is not None else None
    floor, rival = medians[FLOOR], medians[COMPETITOR]
    print("## Whole-command speed (subprocesses, one thread each)\n")
    print(
        f"recording: ~60 s, 30 Hz hand and markers ({SEQUENCE}); medians of {args.repeats}, "
        "after one untimed run each\n"
    )
    against = f" {args.against} [s] | / it |" if other is not None else ""
    print(
        "| command | median [s] | goal [s] | met | / import floor | / rules segmenter | CPU [s] |"
        + against
    )
    print("|---|---|---|---|---|---|---|" + ("---|---|" if other is not None else ""))
    for name, _, goal in commands:
        t, cpu = medians[name], cpus[name]
        old_t = theirs[name]
        tail = ""
        if other is not None:
            ratio = f"{t / old_t:.2f}x" if t and old_t else ""
            tail = f" {'fails' if old_t is None else f'{old_t:.3f}'} | {ratio} |"
        if t is None or cpu is None:
            print(f"| {name} | fails | {goal or ''} | | | | |{tail}")
            continue
        met = "" if goal is None else ("yes" if t < goal else "NO")
        ratio_floor = f"{t / floor:.1f}x" if floor else ""
        ratio_rival = f"{t / rival:.2f}x" if rival else ""
        row = f"| {name} | {t:.3f} | {goal or ''} | {met} | {ratio_floor} | {ratio_rival} |"
        print(f"{row} {cpu:.3f} |{tail}")


if __name__ == "__main__":
    main()
