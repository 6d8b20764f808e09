"""Output folders that are never half-written and never silently mixed with old results.

Everything is written into a hidden staging folder beside the target and
renamed into place only when complete. An existing, non-empty target is
refused unless ``force`` is given, and even then only when it looks like a
folder handlfd wrote (so a mistyped ``--out ~`` cannot delete a home folder).
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from handlfd.errors import OutputExistsError
from handlfd.recording.csvtable import default_mode

#: Files whose presence marks a folder as a handlfd output (safe to replace with --force).
HANDLFD_FILES = frozenset(
    {
        "hand_trajectory.csv",
        "object_trajectory.csv",
        "coordinate_frame.csv",
        "labels.json",
        "meta.json",
        "truth.npz",
        "demonstration.npz",
        "processing.json",
        "segments.json",
        "execution.json",
        "program.json",
        "report.html",
        "run.json",
        "templates.json",
        "index.json",
        "segmentation.json",
        "simulation.json",
        "simulation.md",
        "joint_trajectory.csv",
        "robot_state.npz",
        "video.mp4",
        "segmentation.md",
        "model.json",
        "tpgmm.npz",
    }
)


def _looks_like_ours(path: Path) -> bool:
    names = {p.name for p in path.iterdir()}
    if names & HANDLFD_FILES:
        return True
    if (path / "meta" / "info.json").is_file() and names <= {"meta", "data", "videos"}:
        return True  # a LeRobot dataset (handlfd export lerobot)
    # A folder of handlfd outputs (e.g. template sets): every entry is ours.
    subdirs = [p for p in path.iterdir() if p.is_dir()]
    return (
        bool(subdirs) and len(subdirs) == len(names) and all(_looks_like_ours(p) for p in subdirs)
    )


@contextmanager
def staged_output(target: str | Path, *, force: bool = False) -> Iterator[Path]:
    """Yield a fresh staging folder; on success it becomes ``target``.

    Raises
    ------
    OutputExistsError
        ``target`` exists, is not empty, and ``force`` is False (or it does
        not look like a handlfd output).
    """
    target = Path(target)
    if target.exists():
        if not target.is_dir():
            raise OutputExistsError(f"{target} exists and is a file; choose another --out folder.")
        if any(target.iterdir()):
            if not force:
                raise OutputExistsError(
                    f"{target} exists and is not empty; choose another --out folder or pass "
                    "--force to replace it."
                )
            if not _looks_like_ours(target):
                raise OutputExistsError(
                    f"{target} holds files that handlfd did not write; refusing to replace it "
                    "even with --force: choose another --out folder."
                )
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(
        tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".partial", dir=target.parent)
    )
    staging.chmod(default_mode(directory=True))
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    old = None
    if target.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent))
        old.rmdir()
        target.rename(old)
    staging.rename(target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
