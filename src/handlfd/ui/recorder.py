"""Recording from the web application: a camera for some seconds, or a video file, each
skill segmented as soon as it is final (the Segments panel grows while recording)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from handlfd.errors import HandlfdError

#: ``on_segments(segments, now)``: the segments that just became final and the recording
#: time [s] so far (see :class:`handlfd.capture.live.LiveSegmentation`).
OnSegments = Callable[[list[Any], float], None]


def record_into(
    source: str,
    out: Path,
    seconds: float,
    progress: Callable[[float, str], None],
    on_segments: OnSegments | None = None,
) -> dict[str, Any]:
    """Record ``source`` (a camera index, or a video file) into the new folder ``out``.

    With ``on_segments`` the recording is segmented while it is made: each segment goes to
    it once final, and all of them into ``out/segments.json``. The meta gets
    ``live_segmentation``: None when that worked, else the sentence why it stopped (the
    recording is kept all the same).
    """
    from handlfd.capture.live import LiveSegmentation
    from handlfd.capture.record import record_camera, record_video
    from handlfd.outputs import staged_output

    source = source.strip()
    if not source:
        raise HandlfdError("type a camera index (0, 1, ...) or the path of a video file.")
    camera = source.isdigit()
    if camera and not seconds > 0:
        raise HandlfdError("the recording needs a duration of more than 0 seconds.")
    live = None
    if on_segments is not None:
        from handlfd import workflow

        live = LiveSegmentation(workflow.online_segmenter(), on_segments, threaded=camera)
    on_sample = None if live is None else live.add
    out.parent.mkdir(parents=True, exist_ok=True)
    with staged_output(out) as stage:
        if camera:
            progress(0.05, f"recording camera {source} for {seconds:.0f} s: demonstrate now")
            meta = record_camera(
                int(source), stage, preview=False, seconds=seconds, on_sample=on_sample
            )
        else:
            path = Path(source).expanduser()

            def step(i: int, n: int) -> None:
                progress(i / n if n else 0.5, f"finding the hand and markers: frame {i}")

            meta = record_video(path, stage, progress=step, on_sample=on_sample)
        if live is not None:
            progress(1.0, "segmenting the end of the recording")
            live.write(stage, recording=out.name)
            meta["live_segmentation"] = live.failure
    return meta
