"""Continuity of the gripper frame on real hands and on synthetic closing fingers.

For each recording: the peak angular speed of the TCP orientation handlfd derives
(``q_ref_tcp``: the thesis's frame kept defined by the palm, smoothed), beside a plain
palm-based frame built on the raw keypoints (opening direction index MCP -> middle MCP,
approach axis index MCP -> TCP; defined whatever the fingertips do) and beside the
thesis's frame (thumb -> index opening) on the same smoothed keypoints, smoothed the
same way. A ratio above 1 means the frame spins faster than the raw palm turns: the
opening direction lost its meaning (fingers closed on a coin, thumb and index in line
with the approach axis). Goal: no recording above 1.0x.

Real: every FPHA sequence in ../shared/data (hand only, 30 fps, real estimator noise).
Synthetic: pushes and locates (fingers closed to 1-2 cm) at realistic and harsh noise,
seeds never used elsewhere.

    python benchmarks/bench_gripper_frame.py [--data ../shared/data]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from handlfd.capture import import_fpha
from handlfd.geometry import matrix_from_quat
from handlfd.mapping import angular_speed, palm_frame_from_keypoints, tcp_frame_from_keypoints
from handlfd.mapping.tcp import quats_where_valid
from handlfd.processing import ProcessingConfig
from handlfd.processing.rotations import smooth_orientation
from handlfd.recording.format import INDEX_MCP, INDEX_TIP, THUMB_TIP
from handlfd.synth import synthesize
from handlfd.workflow import process

SYNTHETIC = [
    ("push@A,push@B,locate@C", seed, noise, rate)
    for seed, noise, rate in ((61001, "realistic", 15.0), (61002, "realistic", 30.0),
                              (61003, "harsh", 10.0), (61004, "harsh", 30.0))
]  # fmt: skip


def _peak(t: np.ndarray, R: np.ndarray) -> float:
    ok = np.all(np.isfinite(R.reshape(len(R), -1)), axis=1)
    return float(np.degrees(np.nanmax(angular_speed(t[ok], R[ok]))))


def row(name: str, rec) -> tuple[str, float, float, float]:  # type: ignore[no-untyped-def]
    demo = process(rec).demonstration
    ours = _peak(demo.t, matrix_from_quat(np.nan_to_num(demo.q_ref_tcp, nan=np.nan)))
    palm = _peak(rec.hand_t, palm_frame_from_keypoints(rec.keypoints))
    kp = demo.keypoints_ref
    _, R_thesis, _ = tcp_frame_from_keypoints(kp[:, INDEX_MCP], kp[:, INDEX_TIP], kp[:, THUMB_TIP])
    q = smooth_orientation(
        demo.t, quats_where_valid(R_thesis), ProcessingConfig().orientation_cutoff_hz
    )
    ok = np.all(np.isfinite(q), axis=1)
    thesis = _peak(demo.t[ok], matrix_from_quat(q[ok]))
    return name, ours, palm, thesis


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = Path(__file__).resolve().parents[1].parent / "shared" / "data"
    parser.add_argument("--data", type=Path, default=default)
    args = parser.parse_args()
    rows = []
    for path in sorted((args.data / "fpha").glob("*/*/*/skeleton.txt")):
        rows.append(row("FPHA " + "/".join(path.parts[-4:-1]), import_fpha(path)))
    if not rows:
        print(f"(no FPHA sequences under {args.data}: real rows skipped)\n")
    for seq, seed, noise, rate in SYNTHETIC:
        syn = synthesize(seq, seed=seed, noise=noise, hand_rate_hz=rate)  # type: ignore[arg-type]
        rows.append(row(f"synthetic {noise} {rate:g} Hz seed {seed}", syn.recording))
    print("## Peak angular speed of the gripper frame [deg/s] (ratio to the raw palm frame)\n")
    print("| recording | handlfd | raw palm frame | ratio | thesis frame, smoothed | ratio |")
    print("|---|---|---|---|---|---|")
    ratios, thesis_ratios = [], []
    for name, ours, palm, thesis in rows:
        ratios.append(ours / palm)
        thesis_ratios.append(thesis / palm)
        print(
            f"| {name} | {ours:.0f} | {palm:.0f} | {ours / palm:.2f}x | {thesis:.0f} | "
            f"{thesis / palm:.2f}x |"
        )
    print("\n| recordings | handlfd, worst / median | thesis frame (smoothed), worst / median |")
    print("|---|---|---|")
    for group in ("FPHA", "synthetic"):
        sel = [i for i, r in enumerate(rows) if r[0].startswith(group)]
        if not sel:
            continue
        ours = [ratios[i] for i in sel]
        thesis = [thesis_ratios[i] for i in sel]
        print(
            f"| {group} ({len(sel)}) | {max(ours):.2f}x / {np.median(ours):.2f}x | "
            f"{max(thesis):.2f}x / {np.median(thesis):.2f}x |"
        )
    print(f"\ngoal (no recording above 1.0x): {'met' if max(ratios) <= 1.0 else 'NOT met'}")


if __name__ == "__main__":
    main()
