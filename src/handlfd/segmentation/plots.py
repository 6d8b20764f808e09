"""Segmentation charts like thesis figs. 4.3-4.6: one bar per method, coloured by skill."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from handlfd.processing.plots import SKILL_COLORS, new_figure
from handlfd.recording.labels import Labels

STATE_COLORS = {"closed": "#f2b600", "near": "#f2b600", "open": "#4a90d9", "far": "#4a90d9"}


def plot_segmentations(rows: Sequence[tuple[str, Labels]], path: Path, title: str = "") -> None:
    """Horizontal bars: ground truth and each method's segments over time."""
    fig = new_figure((13, 0.55 * len(rows) + 1.3))
    ax = fig.subplots()
    for r, (_name, labels) in enumerate(rows):
        y = len(rows) - 1 - r
        for seg in labels:
            unknown = seg.unknown
            if seg.skill is not None:
                color = SKILL_COLORS.get(str(seg.skill), "#7f7f7f")
                text = str(seg.skill)
            else:
                state = str(seg.extra.get("state", ""))
                color = STATE_COLORS.get(state, "#bbbbbb")
                text = state
            ax.barh(
                y,
                seg.end - seg.start,
                left=seg.start,
                height=0.7,
                color=color,
                edgecolor="white",
                linewidth=0.8,
                hatch="///" if unknown else None,  # no skill explains it
            )
            if seg.end - seg.start > 0.9:
                ax.text(
                    (seg.start + seg.end) / 2,
                    y,
                    f"unknown? {text}" if unknown else text,
                    ha="center",
                    va="center",
                    fontsize=6.5,
                    color="white",
                )
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([name for name, _ in rows][::-1], fontsize=8)
    ax.set_xlabel("time [s]")
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()  # the methods' names differ in length
    fig.savefig(path, dpi=90)
