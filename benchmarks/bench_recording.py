"""Read + validate a 10-minute recording (30 Hz hand and markers).

Goal (issue 2): under 0.3 s. Beside it, a naive reader (Python's csv module,
one float() per field, a Python loop per row and block) on the same files.

    python benchmarks/bench_recording.py [--minutes 10] [--repeats 7]
"""

from __future__ import annotations

import argparse
import csv
import tempfile
from pathlib import Path

import numpy as np

from _timing import median_time
from handlfd.recording import FRAME_FILE, HAND_FILE, OBJECT_FILE, read_recording, validate_recording
from handlfd.synth import synthesize


def naive_read(folder: Path) -> dict[str, list[list[float]]]:
    """What a first script would do: csv.reader and float() per field, blocks in Python."""
    out: dict[str, list[list[float]]] = {}
    for name, width in ((HAND_FILE, 5), (OBJECT_FILE, 5), (FRAME_FILE, 8)):
        rows = []
        with open(folder / name, newline="") as fh:
            for row in csv.reader(fh):
                values = [float(x) if x else float("nan") for x in row]
                blocks = [values[i : i + width] for i in range(0, len(values), width)]
                rows.append([v for b in blocks for v in (b if any(b) else [np.nan] * width)])
        out[name] = rows
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    reps = max(1, int(np.ceil(args.minutes * 60 / 19)))
    while True:
        sequence = ",".join(["push,pick_up,place,push"] * reps)
        demo = synthesize(sequence, seed=1, hand_rate_hz=30, marker_rate_hz=30, speed=1.0)
        if demo.recording.duration >= args.minutes * 60:
            break
        reps += max(1, reps // 10)
    with tempfile.TemporaryDirectory() as tmp:
        folder = demo.write(Path(tmp) / "long")
        sizes = sum((folder / n).stat().st_size for n in (HAND_FILE, OBJECT_FILE, FRAME_FILE))
        rec = validate_recording(read_recording(folder))
        fast = median_time(lambda: validate_recording(read_recording(folder)), args.repeats)
        naive = median_time(lambda: naive_read(folder), max(1, args.repeats // 2))
    print(
        f"recording: {rec.duration / 60:.1f} min, {rec.n_hand_samples} hand rows, "
        f"{rec.frame_t.shape[0]} marker rows, {sizes / 1e6:.1f} MB of CSV"
    )
    print()
    print("| reader | median time [s] | MB/s |")
    print("|---|---|---|")
    print(f"| handlfd read_recording + validate | {fast:.3f} | {sizes / 1e6 / fast:.0f} |")
    print(f"| naive csv + float() loop (read only) | {naive:.3f} | {sizes / 1e6 / naive:.0f} |")
    print()
    print(
        f"speed-up over naive: {naive / fast:.1f}x; goal < 0.3 s: "
        f"{'met' if fast < 0.3 else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
