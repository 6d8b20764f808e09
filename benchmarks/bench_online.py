"""Online segmentation against the offline one: lag, agreement, accuracy, cost.

Goals (issue 16), on recordings not used for tuning, every noise level: lag from a
segment's end to its emission median <= 0.5 s, p95 <= 1.0 s; agreement with the offline
segmentation (edit >= 0.95, frame agreement >= 0.95); frame accuracy against the truth
within 0.02 of the offline one; <= 2 ms per sample (here: per row fed, hand and marker
rows; CPU time of the replay) and under 6 % of one core (CPU time per second recorded).

The settings were chosen on ``TUNING`` (``--tune`` replays them): first scenario 1 seed
301 at 10 Hz and scenario 4 seed 302 at 15 Hz (the cases of the first online benchmark),
scenario 2 seed 101 at 8 Hz, scenario 3 seed 102 at 30 Hz, scenario 1 seed 103 at 4 Hz and
scenario 4 seed 104 at 20 Hz; then seeds 401-410 (every scenario, 4 to 30 Hz), whose
figures set the window's length and the rule for a locate's hop. The default run replays
``HELD_OUT`` (seeds 601-610, never looked at while tuning): every scenario, hand rates
from 4 to 30 Hz. ``--hand-only`` replays them without any marker, meta.json giving the
camera's up direction (a hand-only recording: its segmentations cannot name a push or a
stack, which the truth has, so accuracy against the truth is low; the offline and online
figures are comparable; the rows fed include the marker rows, all unseen). ``--seed-base
S`` replays the held-out sequences and hand rates with seeds S, S+1, ...: a set never run.

Updates come at the latest every ``--update-s`` and at once when the hand's raw TCP turns
(its climb starts or stops, where every cut lies); ``--no-turns`` leaves only the clock
(the segmenter before turns, at ``--update-s 0.5``). The CPU figures move by 20 % between
runs of the same code on this shared machine; the updates per second do not.

Lags are those of every segment but the last (emitted when the recording ends). The lag
"after the first window" leaves out the segments that end before the hand stream holds
the 30 usable samples processing needs (7.5 s at 4 Hz): nothing can be emitted before.

    python benchmarks/bench_online.py [--tune] [--update-s 2.0] [--settle-s 0.5]
                                      [--confirm-s 0.15] [--window-s 16] [--hand-only]
                                      [--no-turns] [--seed-base S]
    python benchmarks/bench_online.py --window-cost   # processing a window vs the whole
    python benchmarks/bench_online.py --cost 3        # 30 Hz CPU, least of 3 runs each
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import logging
import time

import numpy as np

from handlfd import workflow
from handlfd.recording import Recording
from handlfd.recording import format as fmt
from handlfd.segmentation.metrics import edit_score, evaluate, frame_accuracy
from handlfd.segmentation.online import OnlineSegmenter, replay
from handlfd.synth import synthesize

logging.getLogger("hmmlearn").setLevel(logging.ERROR)

NOISE = ("clean", "realistic", "harsh")
#: (sequence, seed, hand rate [Hz]): the settings were chosen on these.
TUNING = [
    ("scenario1", 301, 10.0),
    ("scenario4", 302, 15.0),
    ("scenario2", 101, 8.0),
    ("scenario3", 102, 30.0),
    ("scenario1", 103, 4.0),
    ("scenario4", 104, 20.0),
    ("scenario1", 401, 4.0),
    ("scenario2", 402, 6.0),
    ("scenario3", 403, 10.0),
    ("scenario4", 404, 15.0),
    ("pick_up@A,place", 405, 24.0),
    ("scenario1", 406, 30.0),
    ("scenario2", 407, 12.0),
    ("scenario3", 408, 20.0),
    ("scenario4", 409, 8.0),
    ("scenario1", 410, 15.0),
]
#: Never looked at while tuning.
HELD_OUT = [
    ("scenario1", 601, 5.0),
    ("scenario2", 602, 4.0),
    ("scenario3", 603, 15.0),
    ("scenario4", 604, 10.0),
    ("pick_up@A,place", 605, 30.0),
    ("scenario1", 606, 20.0),
    ("scenario2", 607, 30.0),
    ("scenario3", 608, 8.0),
    ("scenario4", 609, 24.0),
    ("push@A,pick_up@B,stack@B:A", 610, 12.0),
]


def _row(name: str, value: float, goal: str, ok: bool | None) -> str:
    met = "" if ok is None else ("yes" if ok else "NO")
    return f"| {name} | {value:.3f} | {goal} | {met} |"


def _first_window_end(rec: Recording) -> float:
    """When the hand stream first holds the usable samples processing needs [s]."""
    usable = np.flatnonzero(np.all(rec.keypoint_observed[:, fmt.TCP_KEYPOINTS], axis=1))
    return float(rec.hand_t[usable[min(fmt.MIN_HAND_SAMPLES, usable.size) - 1]])


def _replay(args: argparse.Namespace, sequence: str, seed: int, rate: float, noise: str):  # type: ignore[no-untyped-def]
    syn = synthesize(sequence, seed=seed, noise=noise, hand_rate_hz=rate)  # type: ignore[arg-type]
    rec = syn.hand_only() if args.hand_only else syn.recording
    offline = workflow.segment(workflow.process(rec).demonstration)
    online = OnlineSegmenter(
        lambda r: workflow.process(r).demonstration,
        update_s=args.update_s,
        settle_s=args.settle_s,
        confirm_s=args.confirm_s,
        window_s=args.window_s,
        turns=not args.no_turns,
    )
    wall0, cpu0 = time.perf_counter(), time.process_time()
    labels = replay(rec, online)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    rows = rec.n_hand_samples + rec.marker_t.shape[0] + rec.frame_t.shape[0]
    first = _first_window_end(rec)
    lags = [(s.extra["final_at"] - s.end, s.end >= first) for s in labels.segments[:-1]]
    acc_on = evaluate(syn.labels, labels)["frame_accuracy"]
    acc_off = evaluate(syn.labels, offline)["frame_accuracy"]
    return {
        "name": f"{sequence} {noise} seed {seed} {rate:g} Hz",
        "segments": len(labels),
        "agree": frame_accuracy(offline, labels),
        "edit": edit_score(offline, labels) / 100,
        "acc_on": acc_on,
        "acc_off": acc_off,
        "lags": lags,
        "ms_row": 1000 * cpu / rows,
        "ms_row_wall": 1000 * wall / rows,
        "core": cpu / float(rec.hand_t[-1] - rec.hand_t[0]),
        "updates_s": online.updates / float(rec.hand_t[-1] - rec.hand_t[0]),
        "updates": online.updates,
        "window": max(online.window_rows, default=0),
        "rows": rows,
    }


def quality(args: argparse.Namespace) -> None:
    cases = TUNING if args.tune else HELD_OUT
    kind = "tuning" if args.tune else "held-out"
    if args.seed_base is not None:  # the held-out sequences and rates, other seeds
        cases = [(seq, args.seed_base + i, rate) for i, (seq, _, rate) in enumerate(HELD_OUT)]
        kind = f"seeds {args.seed_base}-{args.seed_base + len(cases) - 1}"
    kind += " hand-only" if args.hand_only else ""
    print(f"{kind} recordings, update every <= "
          f"{args.update_s} s, settle {args.settle_s} s, confirm {args.confirm_s} s, "
          f"window >= {args.window_s} s\n")  # fmt: skip
    print(
        "| recording | segments | frame agr. | edit | acc. online | acc. offline | lag median "
        "| updates | rows per update (max) / all | ms/row | core |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    results = []
    for noise in NOISE:
        for sequence, seed, rate in cases:
            r = _replay(args, sequence, seed, rate, noise)
            results.append(r)
            lag = np.median([x for x, _ in r["lags"]]) if r["lags"] else float("nan")
            print(
                f"| {r['name']} | {r['segments']} | {r['agree']:.3f} | {r['edit']:.3f} "
                f"| {r['acc_on']:.3f} | {r['acc_off']:.3f} | {lag:.2f} | {r['updates']} "
                f"| {r['window']} / {r['rows']} | {r['ms_row']:.2f} | {100 * r['core']:.1f} % |",
                flush=True,
            )
    lags = np.array([x for r in results for x, _ in r["lags"]])
    later = np.array([x for r in results for x, ok in r["lags"] if ok])
    agree = min(r["agree"] for r in results)
    edits = min(r["edit"] for r in results)
    gap = max(r["acc_off"] - r["acc_on"] for r in results)
    ms_row = float(np.median([r["ms_row"] for r in results]))
    core = float(np.median([r["core"] for r in results]))
    print("\n| figure | value | goal | met |\n|---|---|---|---|")
    med, p95 = float(np.median(lags)), float(np.percentile(lags, 95))
    print(_row("lag median [s]", med, "<= 0.5", med <= 0.5))
    print(_row("lag p95 [s]", p95, "<= 1.0", p95 <= 1.0))
    print(_row("lag median after the first window [s]", float(np.median(later)), "", None))
    print(_row("lag p95 after the first window [s]", float(np.percentile(later, 95)), "", None))
    print(_row("frame agreement (min)", agree, ">= 0.95", agree >= 0.95))
    print(_row("edit agreement (min)", edits, ">= 0.95", edits >= 0.95))
    print(_row("offline - online accuracy (max)", gap, "<= 0.02", gap <= 0.02))
    print(_row("CPU per row [ms] (median)", ms_row, "<= 2", ms_row <= 2))
    wall = float(np.median([r["ms_row_wall"] for r in results]))
    print(_row("wall time per row [ms] (median)", wall, "", None))
    print(_row("share of one core (median)", core, "<= 0.06", core <= 0.06))
    per_s = float(np.median([r["updates_s"] for r in results]))
    print(_row("updates per second recorded (median; the same on any machine)", per_s, "", None))


def _window(rec: Recording, t0: float, t1: float) -> Recording:
    """The rows of ``rec`` from ``t0`` to ``t1`` [s] (marker rows by their first block)."""
    h = (rec.hand_t >= t0) & (rec.hand_t <= t1)

    def rows(t: np.ndarray) -> np.ndarray:
        first = np.min(np.where(np.isfinite(t), t, np.inf), axis=1)
        return (first >= t0) & (first <= t1)

    m, f = rows(rec.marker_t), rows(rec.frame_t)
    return Recording(
        rec.hand_t[h], rec.keypoint_t[h], rec.keypoints[h], rec.marker_t[m], rec.marker_p[m],
        rec.frame_t[f], rec.frame_p[f], rec.frame_q[f],
    )  # fmt: skip


def window_cost() -> None:
    """CPU time of processing and segmenting a window of the recording vs all of it."""
    from handlfd.segmentation.api import segment_demonstration

    print("| recording | window [s] | process [ms] | segment [ms] |\n|---|---|---|---|")
    for sequence, seed, rate in [("scenario4", 302, 15.0), ("scenario1", 301, 30.0)]:
        rec = synthesize(sequence, seed=seed, noise="realistic", hand_rate_hz=rate).recording
        end = float(rec.hand_t[-1])
        for span in (3.0, 5.0, 8.0, end):
            sub = _window(rec, max(0.0, 9.0 - span / 2), 9.0 + span / 2) if span < end else rec
            times = []
            for _ in range(5):
                t0 = time.process_time()
                demo = workflow.process(sub).demonstration
                t1 = time.process_time()
                segment_demonstration(demo)
                times.append((t1 - t0, time.process_time() - t1))
            p, s = np.median(times, axis=0)
            print(f"| {sequence} {rate:g} Hz | {span:.1f} | {1000 * p:.0f} | {1000 * s:.0f} |")
        print("| | | | |")


#: A longer demonstration (46 s, 24 segments) for the cost against the naive segmenter.
LONG = (
    "pick_up@A,place,pick_up@B,stack@B:A,pick_up@A,place,push@B,pick_up@C,stack@C:A,"
    "pick_up@B,place,push@A",
    611,
    30.0,
)


def cost(repeats: int) -> None:
    """CPU time of the held-out 30 Hz recordings' replays and of :data:`LONG`'s, the least
    of ``repeats`` runs each (this machine's CPU figures move by 20 % between runs), against
    the naive online segmenter whose every update processes the whole recording so far
    (the held-out recordings last 9-34 s: there, most windows are the whole recording)."""
    cases = [(seq, seed, rate) for seq, seed, rate in HELD_OUT if rate == 30.0]
    print(f"least CPU time of {repeats} replays each\n")
    print("| recording | updates | ms per update | core | naive: updates | ms per update | core |")
    print("|---|---|---|---|---|---|---|")
    cores, ratios = [], []
    for noise in NOISE:
        for sequence, seed, rate in [*cases, LONG]:
            syn = synthesize(sequence, seed=seed, noise=noise, hand_rate_hz=rate)  # type: ignore[arg-type]
            rec = syn.recording
            span = float(rec.hand_t[-1] - rec.hand_t[0])
            row = []
            for window_s in (16.0, 1e9):  # the default window, and all of the recording
                best, updates = np.inf, 0
                for _ in range(repeats):
                    online = OnlineSegmenter(
                        lambda r: workflow.process(r).demonstration, window_s=window_s
                    )
                    cpu0 = time.process_time()
                    replay(rec, online)
                    best = min(best, time.process_time() - cpu0)
                    updates = online.updates
                row.append((updates, 1000 * best / updates, best / span))
            (u, ms, core), (nu, nms, ncore) = row
            if seed == LONG[1]:
                ratios.append(ncore / core)
                sequence = "long"
            else:
                cores.append(core)
            print(
                f"| {sequence} {noise} seed {seed} {rate:g} Hz | {u} | {ms:.0f} | "
                f"{100 * core:.1f} % | {nu} | {nms:.0f} | {100 * ncore:.1f} % |",
                flush=True,
            )
    print("\n| figure | value | goal | met |\n|---|---|---|---|")
    core = float(np.median(cores))
    print(_row("share of one core, held-out 30 Hz (median)", core, "<= 0.06", core <= 0.06))
    ratio = float(np.median(ratios))
    print(_row("long recording: naive segmenter's CPU / this one's (median)", ratio, "", None))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--tune", action="store_true", help="replay the tuning recordings")
    parser.add_argument("--window-cost", action="store_true")
    parser.add_argument("--update-s", type=float, default=2.0)
    parser.add_argument("--settle-s", type=float, default=0.5)
    parser.add_argument("--confirm-s", type=float, default=0.15)
    parser.add_argument("--window-s", type=float, default=16.0)
    parser.add_argument("--hand-only", action="store_true", help="every marker removed")
    parser.add_argument("--no-turns", action="store_true", help="updates every --update-s only")
    parser.add_argument(
        "--seed-base",
        type=int,
        help="the held-out sequences and hand rates with seeds S, S+1, ... (a fresh set)",
    )
    parser.add_argument(
        "--cost",
        type=int,
        metavar="R",
        help="CPU time of the 30 Hz held-out replays, the least of R runs each",
    )
    args = parser.parse_args()
    if args.window_cost:
        window_cost()
    elif args.cost:
        cost(args.cost)
    else:
        quality(args)


if __name__ == "__main__":
    main()
