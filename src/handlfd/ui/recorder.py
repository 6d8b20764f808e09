"""Recording from the web application: a camera for some seconds, or a video file."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from handlfd.errors import HandlfdError


def record_into(
    source: str, out: Path, seconds: float, progress: Callable[[float, str], None]
) -> dict[str, object]:
    """Record ``source`` (a camera index, or a video file) into the new folder ``out``."""
    from handlfd.capture.record import record_camera, record_video
    from handlfd.outputs import staged_output

    source = source.strip()
    if not source:
        raise HandlfdError("type a camera index (0, 1, ...) or the path of a video file.")
    out.parent.mkdir(parents=True, exist_ok=True)
    with staged_output(out) as stage:
        if source.isdigit():
            if not seconds > 0:
                raise HandlfdError("the recording needs a duration of more than 0 seconds.")
            progress(0.05, f"recording camera {source} for {seconds:.0f} s: demonstrate now")
            meta = record_camera(int(source), stage, preview=False, seconds=seconds)
        else:
            path = Path(source).expanduser()

            def step(i: int, n: int) -> None:
                progress(i / n if n else 0.5, f"finding the hand and markers: frame {i}")

            meta = record_video(path, stage, progress=step)
    return meta
