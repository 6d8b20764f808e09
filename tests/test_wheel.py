"""The wheel a user installs: it builds, carries the package data, and ``handlfd demo`` runs
from it in a fresh virtual environment, in a folder outside the repository.

Nothing is downloaded: the wheel is built without build isolation by an interpreter that has
setuptools and wheel (the test's own, else another Python 3.11 or newer on the machine),
and installed without its dependencies; the fresh environment borrows them from the test's
environment through a .pth file that comes after the wheel (that environment's own handlfd,
an editable install of this repository, is not on it: a plain path in a .pth file does not
run the .pth files of the folder it names).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import time
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "src" / "handlfd"

# The data the package reads at run time (importlib.resources), named here so that a file
# dropped from the source tree fails too.
REQUIRED = [
    "handlfd/py.typed",
    *(
        f"handlfd/data/demo/{name}"
        for name in (
            "hand_trajectory.csv",
            "object_trajectory.csv",
            "coordinate_frame.csv",
            "labels.json",
            "meta.json",
            "truth.npz",
        )
    ),
    "handlfd/segmentation/default_templates.json",
    "handlfd/vocabulary/default_skills.toml",
    "handlfd/skills/program.schema.json",
    "handlfd/simulation/execution.schema.json",
    "handlfd/simulation/assets/iiwa14.xml",
    "handlfd/simulation/assets/gripper.xml",
    "handlfd/capture/models/hand_landmarker.task",
    "handlfd/capture/models/LICENSE-mediapipe.txt",
]

BUILD_CHECK = (
    "import sys\n"
    "assert sys.version_info >= (3, 11)\n"
    "import setuptools, pip\n"
    "try:\n"
    "    import setuptools.command.bdist_wheel\n"
    "except ImportError:\n"
    "    import wheel.bdist_wheel\n"
)

# pip without the network and without the dependencies (they are borrowed, see above).
OFFLINE = ("--no-deps", "--no-index")

pytestmark = pytest.mark.slow


def _builder() -> str | None:
    """An interpreter (3.11 or newer) that builds wheels offline: setuptools, pip and
    bdist_wheel; the test's own first. None when there is none."""
    candidates = [sys.executable, getattr(sys, "_base_executable", sys.executable)]
    candidates += [shutil.which(name) for name in ("python3", "python3.11")]
    candidates += ["/usr/bin/python3", "/usr/bin/python3.11"]
    for python in dict.fromkeys(c for c in candidates if c and Path(c).exists()):
        check = subprocess.run([python, "-c", BUILD_CHECK], capture_output=True, timeout=60)
        if check.returncode == 0:
            return python
    return None


def _package_files() -> list[str]:
    """Every file of the source package that is not Python (what package-data must carry)."""
    return sorted(
        path.relative_to(PACKAGE.parent).as_posix()
        for path in PACKAGE.rglob("*")
        if path.is_file() and path.suffix not in (".py", ".pyc") and "__pycache__" not in path.parts
    )


def _run(cmd: list[str], **kwargs) -> subprocess.CompletedProcess[str]:
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=240, **kwargs)
    assert done.returncode == 0, f"{' '.join(cmd)} exited {done.returncode}:\n{done.stderr[-3000:]}"
    return done


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict:
    """The wheel built from a copy of the sources (the build leaves nothing in the repository),
    and the seconds each step took."""
    builder = _builder()
    if builder is None:
        pytest.skip("no interpreter here builds wheels offline (setuptools, pip and wheel)")
    times: dict[str, float] = {}
    root = tmp_path_factory.mktemp("wheel")
    source = root / "source"
    source.mkdir()
    start = time.perf_counter()
    shutil.copytree(
        REPO / "src",
        source / "src",
        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info"),
    )
    for name in ("pyproject.toml", "README.md", "LICENSE", "MANIFEST.in"):
        if (REPO / name).exists():
            shutil.copy2(REPO / name, source / name)
    dist = root / "dist"
    _run(
        [
            builder,
            "-m",
            "pip",
            "wheel",
            *OFFLINE,
            "--no-build-isolation",
            "-w",
            str(dist),
            str(source),
        ],
        cwd=root,
    )
    times["build"] = time.perf_counter() - start
    (wheel,) = dist.glob("handlfd-*.whl")
    return {"root": root, "wheel": wheel, "times": times}


def test_the_wheel_carries_the_package_data(built) -> None:
    with zipfile.ZipFile(built["wheel"]) as whl:
        names = set(whl.namelist())
        (metadata,) = [n for n in names if n.endswith(".dist-info/METADATA")]
        meta = whl.read(metadata).decode()
        (entry_points,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
        scripts = whl.read(entry_points).decode()
    wanted = dict.fromkeys([*REQUIRED, *_package_files()])
    missing = [name for name in wanted if name not in names]
    assert not missing, f"the wheel lacks {', '.join(missing)}"
    assert "handlfd/cli/info.py" in names
    for extra in ("sim", "ui", "capture"):
        assert f"Provides-Extra: {extra}" in meta
    assert "handlfd = handlfd.cli:main" in scripts


def test_handlfd_demo_runs_from_the_wheel_outside_the_repository(built, capsys) -> None:
    times = built["times"]
    root: Path = built["root"]
    venv = root / "venv"
    base = getattr(sys, "_base_executable", sys.executable)
    start = time.perf_counter()
    _run([base, "-m", "venv", "--without-pip", str(venv)])
    python = venv / "bin" / "python"
    times["venv"] = time.perf_counter() - start

    start = time.perf_counter()
    _run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            str(python),
            "install",
            *OFFLINE,
            "-q",
            str(built["wheel"]),
        ]
    )
    purelib = _run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"])
    # The dependencies from the test's environment, after the wheel on sys.path.
    deps = Path(sysconfig.get_path("purelib"))
    Path(purelib.stdout.strip(), "zz-test-dependencies.pth").write_text(f"{deps}\n")
    times["install"] = time.perf_counter() - start

    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "_HANDLFD_COMPLETE")}
    env.setdefault("MUJOCO_GL", "egl")
    work = root / "elsewhere"
    work.mkdir()
    where = _run(
        [
            str(python),
            "-c",
            "import handlfd, importlib.metadata as m; "
            "print(handlfd.__file__); print(m.version('handlfd'))",
        ],
        cwd=work,
        env=env,
    ).stdout.split()
    assert Path(where[0]).is_relative_to(venv), f"handlfd came from {where[0]}, not the wheel"
    handlfd = venv / "bin" / "handlfd"
    version = _run([str(handlfd), "--version"], cwd=work, env=env).stdout.strip()
    assert version == f"handlfd {where[1]}"

    start = time.perf_counter()
    _run([str(handlfd), "demo", "--out", "run"], cwd=work, env=env)
    times["demo"] = time.perf_counter() - start
    report = work / "run" / "report.html"
    assert report.is_file() and report.stat().st_size > 100_000
    assert not (REPO / "run").exists()
    with capsys.disabled():
        print("\nwheel: " + ", ".join(f"{step} {seconds:.1f} s" for step, seconds in times.items()))
    assert sum(times.values()) < 180, f"over the 3-minute budget: {times}"
