"""Shared fixtures: small synthesized recordings and the real data in ../shared/data."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from handlfd.synth import Synthesized, synthesize

REPO = Path(__file__).resolve().parents[1]


def free_port() -> int:
    """A TCP port on localhost nobody listens on now (for servers the tests start)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def shared_data_dir() -> Path | None:
    """``../shared/data`` beside the repository (CI has it), or $HANDLFD_SHARED_DATA."""
    env = os.environ.get("HANDLFD_SHARED_DATA")
    candidates = [Path(env)] if env else []
    candidates.append(REPO.parent / "shared" / "data")
    for c in candidates:
        if c.is_dir():
            return c
    return None


@pytest.fixture(scope="session")
def shared_data() -> Path:
    path = shared_data_dir()
    if path is None:
        pytest.skip("../shared/data is not beside the repository (set HANDLFD_SHARED_DATA)")
    return path


_CACHE: dict[tuple, Synthesized] = {}


def synth_cached(
    sequence: str, seed: int, noise: str = "realistic", rate: float = 15.0
) -> Synthesized:
    key = (sequence, seed, noise, rate)
    if key not in _CACHE:
        _CACHE[key] = synthesize(sequence, seed=seed, noise=noise, hand_rate_hz=rate)  # type: ignore[arg-type]
    return _CACHE[key]


@pytest.fixture(scope="session")
def scenario1_realistic() -> Synthesized:
    return synth_cached("scenario1", 11)


@pytest.fixture()
def written_recording(tmp_path: Path, scenario1_realistic: Synthesized) -> Path:
    """A realistic scenario-1 recording folder on disk (fresh copy per test)."""
    return scenario1_realistic.write(tmp_path / "rec")


@pytest.fixture(scope="session")
def pushes_video(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Synthesized]:
    """The rendered video of two pushes (tests/capture/scenes.py: PUSHES, 8.5 s at 10
    frames/s) and the synthesized demonstration it shows; rendered once per session."""
    for module in ("cv2", "mediapipe", "imageio_ffmpeg"):
        pytest.importorskip(module, reason="rendering and tracking need the capture extra")
    from tests.capture.scenes import PHOTO, render_demonstration

    if not PHOTO.is_file():
        pytest.skip("needs ../shared/data (hand photo)")
    video = tmp_path_factory.mktemp("pushes") / "pushes.mp4"
    return video, render_demonstration(video)
