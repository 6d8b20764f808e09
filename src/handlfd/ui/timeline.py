"""The segments of a demonstration as one bar of coloured blocks (the web application's
timeline), and the one-line label of a segment."""

from __future__ import annotations

import html
from typing import Any

from handlfd.processing.plots import SKILL_COLORS

#: The colour of a skill that :data:`SKILL_COLORS` does not name.
OTHER_COLOR = "#7f7f7f"


def segment_label(n: int, seg: Any) -> str:
    """``n: skill(object) start-end s``, the segment's entry in the segment list."""
    obj = "" if seg.object is None else f"({seg.object})"
    unknown = " UNKNOWN (no skill explains it)" if seg.unknown else ""
    return f"{n}: {seg.skill}{obj} {seg.start:.2f}-{seg.end:.2f} s{unknown}"


def timeline_html(labels: Any, t0: float, t1: float, t: float | None = None) -> str:
    """The segments as one bar of coloured blocks (with the time cursor)."""
    span = max(t1 - t0, 1e-9)
    blocks = []
    for n, seg in enumerate(labels, 1):
        width = 100 * (seg.end - seg.start) / span
        color = SKILL_COLORS.get(str(seg.skill), OTHER_COLOR)
        unknown = seg.unknown  # no skill explains it: hatched, named
        if unknown:
            color = f"repeating-linear-gradient(45deg,{color} 0 4px,#222 4px 8px)"
        obj = "" if seg.object is None else str(seg.object)
        title = html.escape(segment_label(n, seg))
        blocks.append(
            f'<div class="hl-seg" data-skill="{html.escape(str(seg.skill))}" '
            f'data-object="{obj}" data-unknown="{str(unknown).lower()}" title="{title}" '
            f'style="flex:0 0 {width:.3f}%;'
            f"background:{color};color:#fff;font-size:10px;overflow:hidden;white-space:nowrap;"
            "text-overflow:clip;padding:2px 1px;border-right:1px solid #fff;"
            'box-sizing:border-box">'
            f"{'? ' if unknown else ''}{html.escape(str(seg.skill))}</div>"
        )
    cursor = ""
    if t is not None:
        x = 100 * min(max((t - t0) / span, 0.0), 1.0)
        cursor = (
            f'<div style="position:absolute;left:{x:.2f}%;top:-2px;bottom:-2px;width:2px;'
            'background:#111"></div>'
        )
    legend = " ".join(
        f'<span style="color:{c}">&#9632;</span>&nbsp;{html.escape(s)}'
        for s, c in SKILL_COLORS.items()
    )
    return (
        '<div class="hl-timeline" style="padding:4px 8px">'
        '<div style="position:relative;display:flex;height:22px;border:1px solid #999">'
        f"{''.join(blocks)}{cursor}</div>"
        f'<div style="display:flex;justify-content:space-between;font-size:10px;color:#666">'
        f"<span>{t0:.1f} s</span><span>{t1:.1f} s</span></div>"
        f'<div style="font-size:10px;line-height:1.5">{legend}</div></div>'
    )
