"""The features over time (thesis figs. 3.12-3.19), and every picture of ``handlfd process``.

Matplotlib comes from :mod:`handlfd.processing.plots` (figures drawn by Agg, no pyplot).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from handlfd.features.features import FEATURE_UNITS
from handlfd.processing.plots import (
    new_figure,
    plot_euler,
    plot_kinematics,
    plot_trajectories,
    set_margins,
    shade_segments,
    skill_legend,
)
from handlfd.recording.labels import Labels

if TYPE_CHECKING:
    from handlfd.processing.pipeline import Processed


#: The features' axis labels in the charts (their units, FEATURE_UNITS, say what the
#: values are in processing.json; a chart says what they mean).
FEATURE_AXIS_LABELS = {
    "hand_speed": "hand speed\n[m/s]",
    "object_speed": "object speed\n[m/s]",
    "moving_object": "moving object\n[marker id, 0: none]",
    "fingertip_distance": "fingertip gap\n[0 closed .. 1 widest]",
    "proximity": "proximity\n[m]",
    "tcp_rise_fall": "TCP vertical\n[+1 up, 0, -1 down]",
    "tcp_in_object": "TCP in object\n[m]",
    "object_height": "object height\n[m]",
}


def feature_axis_label(name: str) -> str:
    """The axis label of feature ``name`` in a chart: what it is, in what unit or scale."""
    return FEATURE_AXIS_LABELS.get(name, f"{name}\n[{FEATURE_UNITS.get(name, '')}]")


def plot_features(processed: Processed, path: Path, labels: Labels | None = None) -> None:
    """All features over time, segments shaded by skill (thesis figs. 3.12-3.19)."""
    demo = processed.demonstration
    names = list(demo.feature_names)
    fig = new_figure((13, 1.45 * len(names) + 1))
    axes = fig.subplots(len(names), 1, sharex=True)
    # Room for the two-line axis labels, and above for the skill names and their legend.
    set_margins(
        fig,
        left=0.9,
        right=0.25,
        top=0.72 if labels is not None and len(labels) else 0.15,
        bottom=0.55,
        hspace=0.2,
    )
    for i, (ax, name) in enumerate(zip(axes, names, strict=True)):
        shade_segments(ax, labels, text=i == 0)
        if name in ("object_speed", "proximity", "object_height") and demo.object_ids.size:
            per_object = {
                "object_speed": demo.obj_speed,
                "proximity": demo.proximity,
                "object_height": demo.obj_height,
            }[name]
            for k, marker in enumerate(demo.object_ids):
                ax.plot(demo.t, per_object[:, k], lw=0.7, alpha=0.6, label=f"object {marker}")
        values = demo.feature(name)
        if np.all(np.isnan(values)):  # an object feature of a hand-only recording
            ax.text(0.5, 0.5, "absent: no object in this recording", transform=ax.transAxes,
                    ha="center", va="center", fontsize=8, color="0.4")  # fmt: skip
        else:
            ax.plot(demo.t, values, color="black", lw=1.1, label="target object")
        ax.set_ylabel(feature_axis_label(name), fontsize=7)
        ax.tick_params(labelsize=7)
    if demo.object_ids.size:
        axes[1].legend(fontsize=6, loc="upper right", ncol=4)
    axes[-1].set_xlabel("time [s]")
    skill_legend(fig, labels)
    fig.savefig(path, dpi=85)


#: The pictures of ``handlfd process``, in the order they are drawn.
PLOT_FILES = ("trajectories_3d.png", "euler_angles.png", "tcp_kinematics.png", "features.png")


def write_all(
    processed: Processed,
    folder: Path,
    labels: Labels | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[Path]:
    """Write every processing plot (:data:`PLOT_FILES`) into ``folder``; returns the paths.
    ``progress`` is called with each file's name before it is drawn."""
    draw = {
        "trajectories_3d.png": lambda path: plot_trajectories(processed, path),
        "euler_angles.png": lambda path: plot_euler(processed, path),
        "tcp_kinematics.png": lambda path: plot_kinematics(processed, path, labels),
        "features.png": lambda path: plot_features(processed, path, labels),
    }
    paths = []
    for name in PLOT_FILES:
        if progress is not None:
            progress(name)
        draw[name](folder / name)
        paths.append(folder / name)
    return paths
