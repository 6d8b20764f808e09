"""The README's shell block (section "Commands") runs top to bottom in a fresh folder.

Every command is run as ``python -m handlfd`` with this checkout's sources, in order, in
one temporary folder, and must exit 0. To keep it fast a few size options are made
smaller (``SMALLER``: each must still match its line, so the table cannot go stale), and
the lines that need hardware, a server or files a fresh folder does not have are skipped
with their reason (``SKIPPED``). Lines on ``../shared/data`` run on the real data when it
is beside the repository and are skipped otherwise.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.conftest import REPO, shared_data_dir

README = REPO / "README.md"

#: Size options made smaller for the test: (README text, what the test runs instead).
#: The commands and their order stay the README's; only how much they compute changes.
SMALLER: dict[str, tuple[str, str]] = {
    "handlfd synth templates": ("--seed 100", "--seed 100 --per-skill 2"),
    "handlfd bench segmentation": ("--noise realistic", "--noise realistic --per-scenario 1"),
    "handlfd bench simulation": ("--out bench-sim", "--out bench-sim --per-scenario 1"),
    # The video of a moved run is rendered by `simulate --video` and `demo` as well.
    "handlfd adapt rec1-program.json": (" --video", ""),
}

#: Lines skipped, by their start, and why.
SKIPPED: dict[str, str] = {
    "handlfd ui": "a server that runs until stopped (tests/ui drive it)",
    "handlfd calibrate calib/*.png": "needs photographs of a calibration board (calib/*.png)",
    "handlfd record --video take.mp4": "needs a video file (take.mp4) and its calibration",
    "handlfd record --camera": "needs a camera",
    "handlfd record --realsense": "needs a RealSense recording (take.db3) or device",
    "handlfd import mocap take.tsv": "needs a motion-capture export (take.tsv, mapping.yaml)",
    "handlfd import rosbag take.bag": "needs a ROS bag (take.bag)",
}

#: Lines that read ../shared/data (directly or through the recording imported from it).
SHARED: tuple[str, ...] = (
    "handlfd import fpha",
    "handlfd process fpha-rec",
    "handlfd segment fpha-rec",
)


@dataclass(frozen=True)
class Line:
    number: int
    """Line number in README.md."""
    text: str

    def starts(self, prefix: str) -> bool:
        return self.text == prefix or self.text.startswith(prefix + " ")


def commands_block() -> list[Line]:
    """The commands of the first ``sh`` block under "## Commands", comments dropped."""
    lines = README.read_text().splitlines()
    start = lines.index("## Commands")
    fence = next(i for i in range(start, len(lines)) if lines[i].strip() == "```sh")
    commands: list[Line] = []
    for i in range(fence + 1, len(lines)):
        raw = lines[i]
        if raw.strip() == "```":
            return commands
        text = " ".join(shlex.split(raw, comments=True))
        if text:
            commands.append(Line(i + 1, re.sub(r"\s+#.*$", "", raw).strip()))
    raise AssertionError("README.md: the Commands block has no closing fence")


def planned(line: Line, shared: Path | None) -> tuple[list[str] | None, str]:
    """The argument list the test runs for ``line`` (None: skipped) and why it differs."""
    for prefix, reason in SKIPPED.items():
        if line.starts(prefix):
            return None, reason
    text = line.text
    if any(line.starts(p) for p in SHARED):
        if shared is None:
            return None, "../shared/data is not beside the repository"
        text = text.replace("../shared/data", str(shared))
    for prefix, (old, new) in SMALLER.items():
        if line.starts(prefix):
            text = text.replace(old, new)
    return shlex.split(text), ""


def test_block_is_found_and_every_table_entry_matches_a_line() -> None:
    block = commands_block()
    assert len(block) > 30
    assert all(line.text.startswith("handlfd ") for line in block), [
        line.text for line in block if not line.text.startswith("handlfd ")
    ]
    for prefix, (old, _) in SMALLER.items():
        hits = [line for line in block if line.starts(prefix)]
        assert len(hits) == 1, f"SMALLER {prefix!r} matches {len(hits)} README lines"
        assert old in hits[0].text, f"README line {hits[0].number} has no {old!r}"
    for prefix in [*SKIPPED, *SHARED]:
        assert any(line.starts(prefix) for line in block), f"no README line starts {prefix!r}"


@pytest.mark.slow
def test_readme_commands_run_in_order(tmp_path: Path) -> None:
    path = [str(REPO / "src"), *filter(None, [os.environ.get("PYTHONPATH")])]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(path), "MUJOCO_GL": "egl"}
    shared = shared_data_dir()
    ran = 0
    for line in commands_block():
        args, why = planned(line, shared)
        if args is None:
            print(f"README.md line {line.number} skipped: {why}")
            continue
        proc = subprocess.run(
            [sys.executable, "-m", "handlfd", *args[1:]],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, (
            f"README.md line {line.number}: `{line.text}` exited {proc.returncode}\n"
            f"{proc.stderr[-2000:]}"
        )
        ran += 1
    assert ran >= 28
