"""The pictures of ``handlfd process`` (thesis figs. 3.6, 3.8, 3.9); the features' (3.12-3.19)
and all of them together are :mod:`handlfd.features.plots`.

Matplotlib is imported here only: figures drawn by Agg (:func:`new_figure`), without pyplot,
their margins fixed (:func:`set_margins`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from handlfd.recording.labels import Labels, Segment

FloatArray = NDArray[np.float64]

if TYPE_CHECKING:
    from handlfd.processing.pipeline import Processed

#: One colour per skill, used by every chart of handlfd.
SKILL_COLORS = {
    "pick_up": "#1f77b4",
    "move_with": "#ff7f0e",
    "place": "#2ca02c",
    "stack": "#d62728",
    "move_to": "#9467bd",
    "push": "#8c564b",
    "locate": "#e377c2",
}
_OTHER = "#7f7f7f"


def _plt():  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def new_figure(figsize: tuple[float, float]):  # type: ignore[no-untyped-def]
    """A figure drawn by Agg without pyplot (which imports more and keeps every figure
    until it is closed): nothing to close, it goes when it is no longer used."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def set_margins(  # type: ignore[no-untyped-def]
    fig, *, left: float, right: float, top: float, bottom: float, **space: float
) -> None:
    """Margins [inch] around the axes, fixed where their labels need them (a layout
    engine measures every text of the figure first, which took as long as drawing it)."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(
        left=left / w, right=1 - right / w, top=1 - top / h, bottom=bottom / h, **space
    )


def shade_segments(ax, labels: Labels | None, *, text: bool = False) -> None:  # type: ignore[no-untyped-def]
    """Shade each segment in its skill's colour (one collection for all of them)."""
    if labels is None or not len(labels):
        return
    from matplotlib.collections import PolyCollection

    def bands(segs: list[Segment]) -> list[list[tuple[float, float]]]:
        """Each segment's span, the axes' full height."""
        return [[(s.start, 0.0), (s.start, 1.0), (s.end, 1.0), (s.end, 0.0)] for s in segs]

    segs = list(labels)
    colors = [SKILL_COLORS.get(str(seg.skill), _OTHER) for seg in segs]
    spans = PolyCollection(
        bands(segs),
        facecolors=colors,
        alpha=0.15,
        linewidths=0,
        transform=ax.get_xaxis_transform(),
    )
    ax.add_collection(spans, autolim=False)
    unknown = [s for s in segs if s.unknown]  # no skill explains them
    if unknown:
        ax.add_collection(
            PolyCollection(
                bands(unknown),
                facecolors="none",
                edgecolors="#444444",
                hatch="///",
                linewidths=0,
                transform=ax.get_xaxis_transform(),
            ),
            autolim=False,
        )
    ax.update_datalim([(segs[0].start, 0.0), (segs[-1].end, 0.0)], updatey=False)
    ax.autoscale_view(scaley=False)
    if text:
        for seg, color in zip(segs, colors, strict=True):
            ax.text(
                (seg.start + seg.end) / 2,
                1.02,
                ("unknown? " if seg.unknown else "") + str(seg.skill),
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="bottom",
                fontsize=7,
                color=color,
            )


def skill_legend(fig, labels: Labels | None) -> None:  # type: ignore[no-untyped-def]
    """A figure legend of the skill colours the shaded segments use (none without labels)."""
    if labels is None or not len(labels):
        return
    from matplotlib.patches import Patch

    skills = list(dict.fromkeys(str(seg.skill) for seg in labels))
    handles = [
        Patch(color=SKILL_COLORS.get(name, _OTHER), alpha=0.3, label=name) for name in skills
    ]
    fig.legend(
        handles=handles, title="skills (shaded)", loc="upper right", fontsize=7,
        title_fontsize=7, ncol=min(len(handles), 7), frameon=False,
    )  # fmt: skip


def on_branch_of(angles_deg: FloatArray, t: FloatArray, ref_t: FloatArray, ref_deg: FloatArray):  # type: ignore[no-untyped-def]
    """``angles_deg`` (at times ``t``) shifted by whole turns onto the branch of the curve
    ``ref_deg`` (at ``ref_t``): within 180 deg of it, so that the raw and the filtered
    angles are wrapped alike (a raw +179 deg beside a filtered -181 deg reads -181)."""
    ok = np.isfinite(ref_deg)
    if not np.any(ok):
        return angles_deg
    ref = np.interp(t, ref_t[ok], ref_deg[ok])
    return ref + (angles_deg - ref + 180.0) % 360.0 - 180.0


def plot_trajectories(processed: Processed, path: Path) -> None:
    """Raw (camera frame) -> reference frame -> filtered 3D trajectories (thesis fig. 3.9)."""
    demo = processed.demonstration
    fig = new_figure((15, 5))
    from handlfd.geometry import apply_transform

    T_cam_ref = processed.reference.T_cam_ref
    panels = [
        (
            "1) raw, camera frame",
            processed.raw_tcp_cam,
            [tr.raw_p for tr in processed.objects],
            True,
        ),
        (
            "2) reference frame (marker 0)",
            processed.raw_tcp_ref,
            [tr.raw_p for tr in processed.objects],
            False,
        ),
        (
            "3) reference frame, repaired and filtered",
            demo.p_ref_tcp,
            [demo.p_ref_obj[:, k] for k in range(demo.object_ids.size)],
            False,
        ),
    ]
    for i, (title, tcp, objs, in_cam) in enumerate(panels):
        ax = fig.add_subplot(1, 3, i + 1, projection="3d")
        ax.plot(*tcp.T, lw=0.8, color="black", label="TCP")
        for k, obj in enumerate(objs):
            pts = apply_transform(T_cam_ref, obj) if in_cam else obj
            style = "." if i < 2 else "-"
            ax.plot(*pts.T, style, ms=1.5, lw=1.5, label=f"object {demo.object_ids[k]}")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        if i == 2:
            ax.legend(fontsize=7, loc="upper left")
    set_margins(fig, left=0.15, right=0.41, top=0.15, bottom=0.15, wspace=0.09)
    fig.savefig(path, dpi=90)


def plot_euler(processed: Processed, path: Path) -> None:
    """TCP Euler angles before and after filtering (thesis fig. 3.6)."""
    demo = processed.demonstration
    fig = new_figure((11, 7))
    axes = fig.subplots(3, 1, sharex=True)
    names = ("a (about x)", "b (about y)", "c (about z)")
    for c, ax in enumerate(axes):
        filtered = np.degrees(demo.euler_ref_tcp[:, c])
        raw = np.degrees(processed.raw_euler[:, c])
        ax.plot(
            processed.raw_t,
            on_branch_of(raw, processed.raw_t, demo.t, filtered),
            ".",
            ms=2,
            color="0.6",
            label="raw hand frame (as computed per sample)",
        )
        ax.plot(
            demo.t,
            filtered,
            color="C3",
            lw=1.2,
            label="filtered on the rotation group, unwrapped (raw wrapped alike)",
        )
        ax.set_ylabel(f"{names[c]} [deg]")
    axes[0].legend(fontsize=8, loc="upper right")
    axes[0].set_title("TCP orientation, R = Rx(a) Ry(b) Rz(c) (thesis eq. 3.12)")
    axes[-1].set_xlabel("time [s]")
    set_margins(fig, left=0.95, right=0.3, top=0.37, bottom=0.6, hspace=0.11)
    fig.savefig(path, dpi=90)


def plot_kinematics(processed: Processed, path: Path, labels: Labels | None = None) -> None:
    """TCP position, velocity and acceleration per axis (thesis fig. 3.8)."""
    demo = processed.demonstration
    fig = new_figure((14, 8))
    axes = fig.subplots(3, 3, sharex=True)
    # Room for the axis labels, and above for the titles (and the skill legend).
    top = 0.81 if labels is not None and len(labels) else 0.36
    set_margins(fig, left=0.95, right=0.25, top=top, bottom=0.6, hspace=0.12, wspace=0.2)
    series = (
        ("position [m]", demo.p_ref_tcp),
        ("velocity [m/s]", demo.v_ref_tcp),
        ("acceleration [m/s²]", demo.a_ref_tcp),
    )
    for c, axis in enumerate("xyz"):
        for r, (name, data) in enumerate(series):
            ax = axes[r, c]
            shade_segments(ax, labels)
            ax.plot(demo.t, data[:, c], lw=1)
            if r == 0:
                ax.plot(processed.raw_t, processed.raw_tcp_ref[:, c], ".", ms=1.5, color="0.6")
                ax.set_title(f"TCP {axis}")
            if c == 0:
                ax.set_ylabel(name)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    skill_legend(fig, labels)
    fig.savefig(path, dpi=90)
