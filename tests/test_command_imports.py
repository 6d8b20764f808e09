"""What the quick commands load: no heavy module they do not use; segment --no-chart."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from handlfd.cli import main

HEAVY = (
    "scipy.signal",
    "scipy.spatial",
    "scipy.linalg",  # all of it for one LAPACK routine (processing/lapack.py loads that alone)
    "scipy._lib._util",  # any scipy subpackage: it imports numpy's whole namespace (f2py, ...)
    "numpy.f2py",
    "scipy.ndimage",
    "scipy.fft",
    "matplotlib",
    "mujoco",
    "hmmlearn",
    "pandas",
    "numpy.ma",  # np.median, np.quantile import it (17 ms): processing.running's do without
    "pydantic",  # typer 0.29 checks every option with it: 0.1 s of every command
)


def _loaded(code: str, modules: tuple[str, ...] = HEAVY) -> list[str]:
    """The ``modules`` in sys.modules after running ``code`` in a fresh interpreter."""
    probe = f"{code}\nimport sys\nprint(' '.join(m for m in {modules!r} if m in sys.modules))"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    lines = done.stdout.splitlines()  # the probe's line comes last, after what ``code`` says
    return lines[-1].split() if lines else []


def test_help_and_reading_a_recording_load_no_heavy_module(tmp_path: Path) -> None:
    assert _loaded("import handlfd.cli") == []
    # The help of the command and of a verb: no numerical module at all (numpy alone took
    # a third of `handlfd --help`).
    for argv in (["--help"], ["process", "--help"]):
        code = f"from handlfd.cli import main\nmain({argv!r})"
        assert _loaded(code, ("numpy", "handlfd.workflow")) == [], argv
    code = (
        "from handlfd.cli import main\nfrom handlfd.recording import read_recording, summarize\n"
        "from handlfd.workflow import bundled_demo_path\n"
        "summarize(read_recording(bundled_demo_path()))"
    )
    assert _loaded(code) == []


def test_processing_without_plots_loads_no_scipy_package_filter_or_plotting_module(
    tmp_path: Path,
) -> None:
    code = (
        "from handlfd.cli import main\nfrom handlfd.workflow import bundled_demo_path\n"
        f"main(['process', str(bundled_demo_path()), '--out', {str(tmp_path / 'run')!r}, "
        "'--no-plots'])"
    )
    loaded = _loaded(code)
    assert (tmp_path / "run" / "demonstration.npz").is_file()
    assert loaded == []


def test_segmenting_loads_no_signal_toolbox_or_plotting() -> None:
    code = (
        "from handlfd import workflow\n"
        "from handlfd.segmentation.api import load_templates\n"
        "d = workflow.process(workflow.read(workflow.bundled_demo_path())).demonstration\n"
        "workflow.segment(d, templates=load_templates(None))"
    )
    loaded = _loaded(code)
    assert "scipy.signal" not in loaded
    assert "matplotlib" not in loaded


def test_segment_without_chart_writes_the_same_segments(tmp_path: Path, capsys) -> None:
    rec = tmp_path / "rec"
    assert main(["synth", "scenario4", "--out", str(rec), "--seed", "16", "--hand-rate", "30"]) == 0
    with_chart, without = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["segment", str(rec), "--out", str(with_chart)]) == 0
    assert with_chart.with_suffix(".png").is_file()
    capsys.readouterr()
    assert main(["segment", str(rec), "--out", str(without), "--no-chart"]) == 0
    assert "chart:" not in capsys.readouterr().err
    assert not without.with_suffix(".png").exists()
    a, b = json.loads(with_chart.read_text()), json.loads(without.read_text())
    a.pop("recording", None), b.pop("recording", None)
    assert a == b


def test_lapack_loaded_alone_solves_as_scipy_linalg() -> None:
    code = (
        "import numpy as np\nfrom handlfd.processing.lapack import banded_cholesky_solver\n"
        "dpbsv = banded_cholesky_solver()\n"
        "rng = np.random.default_rng(2)\nab = np.zeros((3, 50))\n"
        "ab[0, 2:], ab[1, 1:], ab[2] = rng.normal(size=48), rng.normal(size=49), 9.0\n"
        "b = rng.normal(size=(50, 3))\n"
        "_, z, info = dpbsv(ab.copy(), b.copy(), lower=0)\n"
        "import sys\nalone = 'scipy.linalg' not in sys.modules\n"
        "from scipy.linalg import solveh_banded\n"
        "print(alone, info == 0, np.array_equal(z, solveh_banded(ab, b)))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["True", "True", "True"]
