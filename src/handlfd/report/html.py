"""Build ``report.html`` from a run folder (everything embedded, nothing fetched)."""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Iterable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from handlfd.errors import HandlfdError

REPORT_FILE = "report.html"

#: Plots a run folder may hold, in report order, with their captions.
PROCESSING_PLOTS = (
    ("trajectories_3d.png", "Hand (TCP) and object trajectories in the reference frame"),
    ("tcp_kinematics.png", "TCP position and speed, raw and processed"),
    ("euler_angles.png", "TCP orientation (Euler XYZ), raw and processed"),
)
SEGMENT_PLOTS = (
    ("segments.png", "Features of the demonstration with the segments found"),
    ("segmentation_methods.png", "Segments of every method against the true labels"),
    ("features.png", "Features (finger distance, proximity, velocities, height)"),
)

_CSS = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; color: #222;
       padding: 0 1em; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; }
table { border-collapse: collapse; margin: .6em 0 1.2em; font-size: .92em; }
th, td { border: 1px solid #ccc; padding: .25em .6em; text-align: left; }
th { background: #f2f2f2; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.ok { color: #176317; font-weight: 600; } .bad { color: #a61b1b; font-weight: 600; }
figure { margin: 1em 0; } figure img, video { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: .9em; color: #555; }
.meta { color: #666; font-size: .9em; }
"""


def _e(x: Any) -> str:
    return html.escape(str(x))


def _data_uri(path: Path, mime: str) -> str:
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _table(header: Iterable[str], rows: Iterable[Iterable[Any]]) -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    body = []
    for row in rows:
        cells = []
        for v in row:
            if isinstance(v, _Raw):
                cells.append(f"<td>{v.text}</td>")
            elif isinstance(v, int | float) and not isinstance(v, bool):
                cells.append(f'<td class="num">{_e(v)}</td>')
            else:
                cells.append(f"<td>{_e(v)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


class _Raw:
    """Trusted HTML for a table cell (built here, from escaped parts)."""

    def __init__(self, text: str) -> None:
        self.text = text


def _verdict(ok: bool) -> _Raw:
    return _Raw('<span class="ok">success</span>' if ok else '<span class="bad">failed</span>')


def _figure(path: Path, caption: str) -> str:
    return (
        f'<figure><img alt="{_e(caption)}" src="{_data_uri(path, "image/png")}">'
        f"<figcaption>{_e(caption)}</figcaption></figure>"
    )


def _video(path: Path, caption: str) -> str:
    return (
        f'<figure><video controls muted preload="metadata" '
        f'src="{_data_uri(path, "video/mp4")}"></video>'
        f"<figcaption>{_e(caption)} ({path.stat().st_size / 1e6:.1f} MB)</figcaption></figure>"
    )


def _load_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise HandlfdError(
            f"{path}: not readable JSON ({exc}); re-run the verb that wrote it."
        ) from None


def _summary_section(run: Path, info: dict[str, Any]) -> str:
    summary = info.get("summary")
    if not summary:
        return ""
    hand, markers = summary.get("hand", {}), summary.get("markers", {})
    rows = [
        ("duration", f"{summary.get('duration_s', float('nan')):.1f} s"),
        ("hand samples", f"{hand.get('samples')} at {hand.get('rate_hz', 0):.1f} Hz"),
        ("keypoints missing", f"{100 * hand.get('keypoints_missing_share', 0):.1f} %"),
        ("marker rate", f"{markers.get('rate_hz', 0):.1f} Hz"),
    ]
    marker_rows = [
        (
            m,
            d.get("role", ""),
            f"{100 * d.get('pose_seen_share', 0):.0f} %",
            f"{d.get('longest_gap_s', 0):.2f}",
        )
        for m, d in sorted(markers.get("per_marker", {}).items(), key=lambda kv: int(kv[0]))
    ]
    problems = summary.get("problems") or []
    out = "<h2>Recording</h2>" + _table(("", ""), rows)
    out += _table(("marker", "role", "seen", "longest gap [s]"), marker_rows)
    if problems:
        out += "<p>Problems: " + "; ".join(_e(p) for p in problems) + "</p>"
    return out


def _brief(value: Any) -> str:
    """A processing result as short text: numbers to 3 digits, matrices named, dicts as pairs."""
    if isinstance(value, bool) or value is None:
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.3g}"
    if isinstance(value, list):
        if value and all(isinstance(v, list) for v in value):
            return f"{len(value)}x{len(value[0])} matrix"
        return "[" + ", ".join(_brief(v) for v in value) + "]"
    if isinstance(value, dict):
        return ", ".join(f"{k.replace('_', ' ')} {_brief(v)}" for k, v in value.items())
    return str(value)


def _processing_section(run: Path) -> str:
    parts = [_figure(run / name, cap) for name, cap in PROCESSING_PLOTS if (run / name).is_file()]
    report = run / "processing.json"
    if report.is_file():
        data = _load_json(report)
        rows: list[tuple[str, str]] = []
        for key, value in data.items():
            if key in ("schema", "config", "features"):
                continue
            if key == "objects" and isinstance(value, dict):
                rows += [(f"object {m}", _brief(v)) for m, v in value.items()]
            else:
                rows.append((key.replace("_", " "), _brief(value)))
        parts.insert(0, _table(("processing step", "result"), rows[:30]))
        if isinstance(data.get("config"), dict):
            parts.insert(
                1,
                "<details><summary>processing settings</summary>"
                + _table(("setting", "value"), [(k, _brief(v)) for k, v in data["config"].items()])
                + "</details>",
            )
    return "<h2>Processing</h2>" + "".join(parts) if parts else ""


def _skill_cell(seg: dict[str, Any]) -> Any:
    """A segment's skill, marked when no skill explains it."""
    if seg.get("unknown") is True:
        return f"unknown (nearest: {seg['skill']})"
    return seg["skill"]


def _segments_section(run: Path, info: dict[str, Any]) -> str:
    parts = []
    seg_file = run / "segments.json"
    if seg_file.is_file():
        segs = _load_json(seg_file).get("segments", [])
        parts.append(
            _table(
                ("#", "skill", "object", "start [s]", "end [s]"),
                [
                    (i + 1, _skill_cell(s), s["object"], round(s["start"], 2), round(s["end"], 2))
                    for i, s in enumerate(segs)
                ],
            )
        )
        unknown = [s for s in segs if s.get("unknown") is True]
        if unknown:
            spans = "; ".join(
                f"from {s['start']:.2f} s to {s['end']:.2f} s ({s.get('unknown_why', '')})"
                for s in unknown
            )
            parts.append(
                f"<p><b>Unknown motion:</b> no skill explains the motion {_e(spans)}; "
                "relabel it before a program is made from these segments.</p>"
            )
    metrics = info.get("segmentation")
    if metrics:
        parts.append(
            "<p>Against the true labels: "
            f"frame accuracy {metrics['frame_accuracy']:.3f}, edit score {metrics['edit']:.1f}, "
            f"F1@50 {metrics['f1@50']:.3f}.</p>"
        )
    parts += [_figure(run / name, cap) for name, cap in SEGMENT_PLOTS if (run / name).is_file()]
    return "<h2>Skills</h2>" + "".join(parts) if parts else ""


def _moves_intro(folder: Path, moves: dict[str, Any] | None = None) -> str:
    """What was moved before a run: ``moves`` (marker -> dx, dy [m], dyaw [deg]), or the
    moves the folder's program.json records (``meta.relocated``, an adapted program)."""
    if not moves and (folder / "program.json").is_file():
        meta = _load_json(folder / "program.json").get("meta") or {}
        moves = meta.get("relocated") or {}
    if not moves:
        return ""
    return (
        "<p>Objects moved before the run: "
        + "; ".join(
            f"cube {_e(k)} by {100 * v[0]:+.1f} cm in x, {100 * v[1]:+.1f} cm in y, "
            f"turned {v[2]:+.0f} deg"
            for k, v in sorted(moves.items(), key=lambda kv: int(kv[0]))
        )
        + ".</p>"
    )


def _program_section(run: Path) -> str:
    path = run / "program.json"
    if not path.is_file():
        return ""
    program = _load_json(path)
    rows = []
    for i, s in enumerate(program.get("steps", []), 1):
        params = [k for k in s if k not in ("skill", "object", "duration_s")]
        rows.append(
            (i, s.get("skill"), s.get("object"), s.get("duration_s", ""), ", ".join(params))
        )
    return "<h2>Task program</h2>" + _table(
        ("#", "skill", "object", "duration [s]", "parameters"), rows
    )


def _path_length(demo_file: Path) -> float | None:
    try:
        with np.load(demo_file) as data:
            p = data["p_ref_tcp"]
    except (OSError, KeyError, ValueError):
        return None
    p = p[np.all(np.isfinite(p), axis=1)]
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) if len(p) > 1 else None


def _execution_section(folder: Path, title: str, intro: str = "") -> str:
    """The robot's run of a folder's ``execution.json``: where the objects ended, each
    step, the paths, clearances and goal errors, the DMP plot and the video."""
    path = folder / "execution.json"
    if not path.is_file():
        return ""
    ex = _load_json(path)
    rows = [
        (
            m,
            " ".join(f"{v:.3f}" for v in o["final_position"]),
            " ".join(f"{v:.3f}" for v in o["expected_position"]),
            round(1000 * o["error_m"], 1),
            _verdict(o["error_m"] <= 0.02),
        )
        for m, o in ex.get("objects", {}).items()
    ]
    out = f"<h2>{_e(title)}</h2>{intro}"
    out += (
        f"<p>{_e(ex.get('mode', ''))} execution: "
        f"{_verdict(bool(ex.get('success'))).text}; simulated {ex.get('sim_time_s', 0):.1f} s "
        f"in {ex.get('wall_time_s', 0):.1f} s.</p>"
    )
    out += _table(("object", "final [m]", "expected [m]", "error [mm]", "within 2 cm"), rows)
    out += _steps_table(ex.get("steps", []))
    lengths = [("robot TCP", round(ex.get("path_length_m", 0.0), 3))]
    demo_len = _path_length(folder / "demonstration.npz")
    if demo_len is not None:
        lengths.insert(0, ("demonstrated hand (TCP)", round(demo_len, 3)))
        ratio = 100 * ex.get("path_length_m", 0) / demo_len
        lengths.append(("ratio robot / hand", f"{ratio:.1f} %"))
    out += _table(("path", "length [m]"), lengths)
    out += _events_tables(_read_events(ex.get("events", [])))
    for name, cap in (("dmp.png", "DMPs: demonstrated (grey) and generated motion per segment"),):
        if (folder / name).is_file():
            out += _figure(folder / name, cap)
    if (folder / "video.mp4").is_file():
        out += _video(folder / "video.mp4", f"{title}: the simulated KUKA iiwa 14")
    return out


def _steps_table(steps: list[dict[str, Any]]) -> str:
    """Each program step of ``execution.json``: the motion its travel ran, how near the
    robot came to its end ("" without steps: a replay)."""
    if not steps:
        return ""
    from handlfd.simulation.result import StepRecord

    records = [StepRecord.from_json(st) for st in steps]
    out = "<p>Each step: the motion its travel ran, and how near the robot came to its end:</p>"
    return out + _table(
        (
            "step",
            "skill",
            "motion",
            "generated end off goal [mm]",
            "TCP off end [mm]",
            "reached",
        ),
        [
            (
                st.step,
                st.what,
                (st.motion or "-") + (f" ({st.motion_note})" if st.motion_note else ""),
                "-"
                if st.generated_end_error_m is None
                else round(1000 * st.generated_end_error_m, 1),
                round(1000 * st.end_error_m, 1),
                _verdict(bool(st.reached)),
            )
            for st in records
        ],
    )


def _read_events(events: list[dict[str, Any]]) -> list[Any]:
    """The events of ``execution.json`` this version reads (others, of older runs, left out)."""
    from handlfd.simulation.events import event_from_json

    out = []
    for e in events:
        try:
            out.append(event_from_json(e))
        except (KeyError, ValueError):
            continue
    return out


def _events_tables(events: list[Any]) -> str:
    """The clearances kept on the physics and the generated motions' goal errors."""
    from handlfd.simulation.events import Clearance, DmpGoalErrors, GoalErrors

    out = ""
    clearances = [e for e in events if isinstance(e, Clearance)]
    if clearances:
        out += "<p>Clearance kept from cubes a motion does not handle (on the physics):</p>"
        out += _table(
            ("motion", "object", "least [mm]"),
            [(e.phase, e.object, round(1000 * e.least_m, 1)) for e in clearances],
        )
    for e in events:
        if isinstance(e, GoalErrors):
            name = "DMP" if isinstance(e, DmpGoalErrors) else "TP-GMM"
            out += f"<p>{name} end points against the relocated goals:</p>" + _table(
                ("segment", "object", "error [mm]"),
                [(s.skill, s.object, round(1000 * s.goal_error_m, 2)) for s in e.segments],
            )
    return out


def write_report(
    run: str | Path, out: str | Path | None = None, *, title: str | None = None
) -> Path:
    """Write the report of run folder ``run`` (default ``RUN/report.html``); its path.

    ``title``: the run's name in the heading (default the folder's name; give it when the
    folder is still a staging folder)."""
    from handlfd.recording.csvtable import write_text_atomic

    run = Path(run)
    if not run.is_dir():
        raise HandlfdError(f"{run} is not a run folder; give the --out folder of a handlfd verb.")
    info = _load_json(run / "run.json") if (run / "run.json").is_file() else {}
    sections = [
        _summary_section(run, info),
        _processing_section(run),
        _segments_section(run, info),
        _program_section(run),
        _execution_section(run, "The robot's run", _moves_intro(run)),
    ]
    adapted = run / "adapted"
    if adapted.is_dir():
        moves = (info.get("relocation") or {}).get("moves", {})
        sections.append(_program_section(adapted).replace("Task program", "Adapted program"))
        intro = _moves_intro(adapted, moves)
        sections.append(_execution_section(adapted, "The adapted run", intro))
    body = "".join(s for s in sections if s)
    if not body:
        raise HandlfdError(
            f"{run} holds nothing to report (no plots, segments, program or execution); "
            "give the --out folder of handlfd demo, process, simulate or adapt."
        )
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    name = title or run.name
    doc = (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        f"<title>handlfd report: {_e(name)}</title><style>{_CSS}</style></head><body>"
        f"<h1>handlfd report: {_e(name)}</h1>"
        f'<p class="meta">{_e(info.get("command", "run"))} · written {stamp}</p>'
        f"{body}</body></html>\n"
    )
    path = Path(out) if out is not None else run / REPORT_FILE
    write_text_atomic(path, doc)
    return path
