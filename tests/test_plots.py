"""The charts say what they show: legends, labelled axes, units that mean something, a
readable size; checked on the matplotlib figures, not on pixels."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
import pytest

from handlfd.features.plots import plot_features, write_all
from handlfd.processing.plots import SKILL_COLORS, on_branch_of
from handlfd.workflow import process
from tests.conftest import synth_cached

matplotlib.use("Agg")


@pytest.fixture()
def figures(monkeypatch) -> list:
    """The figures the plot functions save, kept for the test to read."""
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    kept: list = []
    save = Figure.savefig

    def keep(fig, *args, **kwargs):  # type: ignore[no-untyped-def]
        kept.append(fig)
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    monkeypatch.setattr(plt, "close", lambda fig=None: None)  # pyplot's (the DMP plot) too
    yield kept
    monkeypatch.undo()
    plt.close("all")


def _legend_texts(fig) -> list[str]:
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    return [t.get_text() for lg in legends for t in lg.get_texts()]


@pytest.fixture(scope="module")
def processed_scenario():
    syn = synth_cached("scenario1", 11)
    return process(syn.recording), syn.labels


def test_segment_chart_labels_units_and_skill_legend(processed_scenario, tmp_path, figures):
    processed, labels = processed_scenario
    plot_features(processed, tmp_path / "chart.png", labels)
    (fig,) = figures
    ylabels = " | ".join(ax.get_ylabel() for ax in fig.axes)
    assert "1 (rescaled)" not in ylabels and "[sign]" not in ylabels
    assert "fingertip gap\n[0 closed .. 1 widest]" in ylabels
    assert "TCP vertical\n[+1 up, 0, -1 down]" in ylabels
    texts = _legend_texts(fig)
    assert "skills (shaded)" in [lg.get_title().get_text() for lg in fig.legends]
    assert set(labels.skills) <= set(texts)
    patches = {
        t.get_text(): h
        for lg in fig.legends
        for t, h in zip(lg.get_texts(), lg.legend_handles, strict=True)
    }
    for skill in labels.skills:
        assert matplotlib.colors.to_hex(patches[skill].get_facecolor()) == SKILL_COLORS[skill]
    plot_features(processed, tmp_path / "bare.png", None)
    assert not figures[1].legends  # no segments, no skill legend


def test_every_process_plot_is_written_and_the_kinematics_has_the_legend(
    processed_scenario, tmp_path, figures
):
    processed, labels = processed_scenario
    names = []
    paths = write_all(processed, tmp_path, labels, progress=names.append)
    assert [p.name for p in paths] == names and len(names) == 4
    assert all(p.stat().st_size > 10_000 for p in paths)
    kinematics = figures[names.index("tcp_kinematics.png")]
    assert set(labels.skills) <= set(_legend_texts(kinematics))


def test_raw_and_filtered_orientation_are_wrapped_alike(processed_scenario, tmp_path, figures):
    from handlfd.processing.plots import plot_euler

    processed, _ = processed_scenario
    plot_euler(processed, tmp_path / "euler.png")
    (fig,) = figures
    for ax in fig.axes:
        raw, filtered = ax.get_lines()[:2]
        t_raw, y_raw = (np.asarray(v, dtype=float) for v in raw.get_data())
        t_f, y_f = (np.asarray(v, dtype=float) for v in filtered.get_data())
        ok = np.isfinite(y_raw)
        near = np.interp(t_raw[ok], t_f, y_f)
        assert np.all(np.abs(y_raw[ok] - near) <= 180.0 + 1e-9)  # never a turn apart
    # The rule itself: +179 raw beside -181 filtered reads -181; a real difference stays.
    t = np.array([0.0, 1.0])
    np.testing.assert_allclose(
        on_branch_of(np.array([179.0, 10.0]), t, t, np.array([-181.0, 30.0])), [-181.0, 10.0]
    )


def test_dmp_plot_is_readable_and_labelled(figures, tmp_path: Path) -> None:
    pytest.importorskip("movement_primitives", reason="DMPs need the sim extra")
    from handlfd.generalization.dmp import learn_segment_dmps, plot_dmps

    syn = synth_cached("scenario1", 71, "realistic", 15.0)
    demo = process(syn.recording).demonstration
    dmps = learn_segment_dmps(demo, syn.labels)
    items = [(d, d.generate()) for d in dmps]
    items = (items * 3)[:8]  # eight segments, as in the unreadable strip
    plot_dmps(items, tmp_path / "dmp.png")
    (fig,) = figures
    width, height = fig.get_size_inches() * 90
    assert width <= 1600 and height >= 600 and width / height < 2.5  # not a 1920x440 strip
    texts = _legend_texts(fig)
    assert texts[0] == "demonstrated" and all(t.startswith("generated") for t in texts[1:])
    assert len(texts) == 4
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == 16
    assert all(ax.get_xlabel() == "time [s]" for ax in shown if "Euler" in ax.get_ylabel())
    assert {ax.get_ylabel() for ax in shown} == {"position [m]", "Euler XYZ [deg]"}
    assert all(
        ax.get_title().startswith("segment ") for ax in shown if ax.get_ylabel() == "position [m]"
    )
    from PIL import Image

    with Image.open(tmp_path / "dmp.png") as img:
        assert img.size[0] <= 1600 and img.size[1] >= 600
