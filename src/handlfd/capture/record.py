"""Record a demonstration from a video file: hand keypoints and marker poses per frame.

Per frame: the ArUco markers (:mod:`handlfd.capture.markers`) and the hand
(:mod:`handlfd.capture.hands`, VIDEO mode, 3D by the PnP fit of its metric landmarks).
Written: the recording folder of ``recording-format.md`` (zero blocks where a marker is
not seen, NaN keypoints where the hand is not), the raw video beside it and
``meta.json`` (camera, markers, what was seen).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError

FloatArray = NDArray[np.float64]
#: ``on_sample(t [s], keypoints (21, 3) [m] in the camera frame (NaN: no hand), marker
#: poses c_T_o (4, 4) by id)``: called with every frame as soon as it is tracked (the live
#: segmentation of :mod:`handlfd.capture.live` is fed so).
OnSample = Callable[[float, FloatArray, dict[int, FloatArray]], None]


@dataclass
class Camera:
    """Pinhole intrinsics (OpenCV): matrix (3, 3), distortion (5,), image size."""

    matrix: FloatArray
    dist: FloatArray
    width: int
    height: int
    source: str

    @classmethod
    def load(cls, path: str | Path) -> Camera:
        """From ``calibration.json`` (``camera_matrix``, ``dist_coeffs``, ``width``, ``height``)."""
        path = Path(path)
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            K = np.asarray(doc["camera_matrix"], dtype=np.float64)
            dist = np.asarray(doc.get("dist_coeffs", [0, 0, 0, 0, 0]), dtype=np.float64).ravel()
            width, height = int(doc["width"]), int(doc["height"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise HandlfdError(
                f"{path}: not a camera calibration ({exc}); write one with handlfd calibrate."
            ) from None
        if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise HandlfdError(f"{path}: camera_matrix must be 3 x 3 with positive focal lengths.")
        return cls(K, dist, width, height, str(path))

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float) -> Camera:
        f = 0.5 * width / np.tan(np.radians(hfov_deg) / 2)
        K = np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])
        return cls(
            K, np.zeros(5), width, height, f"assumed: {hfov_deg:g} deg horizontal field of view"
        )


def record_video(
    video: str | Path,
    out: Path,
    *,
    camera: Camera | None = None,
    hfov_deg: float = 60.0,
    dictionary: str = "DICT_4X4_50",
    marker_size_m: float = 0.05,
    progress: Callable[[int, int], None] | None = None,
    on_sample: OnSample | None = None,
) -> dict[str, Any]:
    """Write the recording of ``video`` into folder ``out`` (created by the caller); its meta.
    ``progress(i, n)`` after frame ``i`` of ``n``; ``on_sample``: every frame once tracked."""
    import cv2

    video = Path(video)
    if not video.is_file():
        raise HandlfdError(f"{video} does not exist; pass a video file.")
    cap = cv2.VideoCapture(str(video))
    if not cap.isOpened():
        raise HandlfdError(f"{video} is not a video OpenCV can read (try an .mp4 or .avi).")
    fps = float(cap.get(cv2.CAP_PROP_FPS)) or 30.0
    n_frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    size = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))

    def frames() -> Iterator[tuple[float, NDArray[np.uint8]]]:
        i = 0
        try:
            while True:
                ok, frame = cap.read()
                if not ok:
                    return
                yield i / fps, frame
                i += 1
                if progress is not None:
                    progress(i, n_frames)
        finally:
            cap.release()

    meta = record_frames(
        frames(),
        out,
        size=size,
        camera=camera,
        hfov_deg=hfov_deg,
        dictionary=dictionary,
        marker_size_m=marker_size_m,
        source={"source": "handlfd record --video", "video": video.name, "fps": fps},
        on_sample=on_sample,
    )
    shutil.copyfile(video, out / f"video{video.suffix.lower()}")
    return meta


def record_camera(
    index: int,
    out: Path,
    *,
    camera: Camera | None = None,
    hfov_deg: float = 60.0,
    dictionary: str = "DICT_4X4_50",
    marker_size_m: float = 0.05,
    preview: bool | None = None,
    seconds: float | None = None,
    on_sample: OnSample | None = None,
) -> dict[str, Any]:
    """Record from camera ``index`` until Ctrl-C (or q in the preview, or ``seconds`` of
    recording); everything so far is written. The preview (when a display exists) shows
    what is and is not seen: watch the markers and the hand while demonstrating (thesis
    3.3). ``on_sample``: every frame once tracked."""
    import os

    import cv2

    cap = cv2.VideoCapture(index)
    if not cap.isOpened():
        raise HandlfdError(f"camera {index} cannot be opened; check the cable or --camera.")
    size = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    show = bool(os.environ.get("DISPLAY")) if preview is None else preview

    def frames() -> Iterator[tuple[float, NDArray[np.uint8]]]:
        import time

        t0 = time.monotonic()
        try:
            while True:
                ok, frame = cap.read()
                t = time.monotonic() - t0
                if not ok or (seconds is not None and t > seconds):
                    return
                yield t, frame
        finally:
            cap.release()
            if show:
                cv2.destroyAllWindows()

    def on_frame(frame: NDArray[np.uint8], markers: dict[int, Any], hand: Any) -> bool:
        if not show:
            return True
        cv2.imshow("handlfd record (q or Ctrl-C ends)", draw_overlay(frame, markers, hand, camera_))
        return (cv2.waitKey(1) & 0xFF) != ord("q")

    camera_ = camera or Camera.from_fov(size[0], size[1], hfov_deg)
    return record_frames(
        frames(),
        out,
        size=size,
        camera=camera_,
        dictionary=dictionary,
        marker_size_m=marker_size_m,
        source={"source": "handlfd record --camera", "camera_index": index},
        on_frame=on_frame,
        video_fps=float(cap.get(cv2.CAP_PROP_FPS)) or 30.0,
        on_sample=on_sample,
    )


def depth_keypoints(
    pixels: FloatArray, depth_m: FloatArray, K: FloatArray, *, fallback: FloatArray
) -> FloatArray:
    """Keypoints (21, 3) back-projected at the median valid depth around each landmark
    (5 x 5 pixels); ``fallback`` where there is none."""
    h, w = depth_m.shape
    out = fallback.copy()
    for i, (u, v) in enumerate(pixels):
        x, y = int(round(u)), int(round(v))
        if not (0 <= x < w and 0 <= y < h):
            continue
        patch = depth_m[max(0, y - 2) : y + 3, max(0, x - 2) : x + 3]
        valid = patch[(patch > 0.05) & np.isfinite(patch)]
        if valid.size:
            z = float(np.median(valid))
            out[i] = [(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z]
    return out


def record_realsense(
    path: str | Path,
    out: Path,
    *,
    dictionary: str = "DICT_4X4_50",
    marker_size_m: float = 0.05,
    progress: Callable[[int, int], None] | None = None,
    on_sample: OnSample | None = None,
) -> dict[str, Any]:
    """Record from a RealSense recording (``.db3`` / ``.bag``, played back as fast as it
    decodes) or, with ``path`` "device", from the connected camera until Ctrl-C: colour for
    markers and hand, depth aligned to colour for the keypoints; the camera from the colour
    stream's intrinsics; the colour frames also as ``video.mp4``."""
    try:
        import pyrealsense2 as rs
    except ImportError as exc:
        raise HandlfdError(
            f"RealSense needs pyrealsense2 ({exc}): pip install pyrealsense2 and, on Debian, "
            "apt-get install libusb-1.0-0."
        ) from None
    live = str(path) == "device"
    path = Path(path)
    if not live and not path.is_file():
        raise HandlfdError(
            f"{path} does not exist; pass a RealSense recording (.db3 or .bag) or 'device'."
        )
    pipe, profile = _start_realsense(rs, path, live)
    try:
        color = profile.get_stream(rs.stream.color).as_video_stream_profile()
        profile.get_stream(rs.stream.depth)
    except RuntimeError:
        pipe.stop()
        raise HandlfdError(f"{path} needs a colour and a depth stream.") from None
    intr = color.get_intrinsics()
    K = np.array([[intr.fx, 0.0, intr.ppx], [0.0, intr.fy, intr.ppy], [0.0, 0.0, 1.0]])
    camera = Camera(K, np.asarray(intr.coeffs, float), intr.width, intr.height, "RealSense")
    align = rs.align(rs.stream.color)
    count = [0]

    def on_frame(frame: Any, markers: Any, hand: Any) -> bool:
        count[0] += 1
        if progress is not None:
            progress(count[0], 0)
        return True

    return record_frames(
        _realsense_frames(rs, pipe, align),
        out,
        size=(intr.width, intr.height),
        camera=camera,
        dictionary=dictionary,
        marker_size_m=marker_size_m,
        source={"source": "handlfd record --realsense", "file": "device" if live else path.name},
        video_fps=float(color.fps()),
        on_frame=on_frame,
        on_sample=on_sample,
    )


def _start_realsense(rs: Any, path: Path, live: bool) -> tuple[Any, Any]:
    """The started pipeline of the connected camera (``live``) or of the recording ``path``
    (played back as fast as it decodes), and its profile."""
    pipe = rs.pipeline()
    cfg = rs.config()
    try:
        if live:  # the connected camera: colour and depth at 640 x 480, 30 Hz
            cfg.enable_stream(rs.stream.color, 640, 480, rs.format.bgr8, 30)
            cfg.enable_stream(rs.stream.depth, 640, 480, rs.format.z16, 30)
        else:
            cfg.enable_device_from_file(str(path), repeat_playback=False)
        profile = pipe.start(cfg)
    except RuntimeError as exc:
        what = "no RealSense camera could be started" if live else f"{path} cannot be played"
        raise HandlfdError(f"{what} ({exc}).") from None
    if not live:
        profile.get_device().as_playback().set_real_time(False)
    return pipe, profile


def _realsense_frames(
    rs: Any, pipe: Any, align: Any
) -> Iterator[tuple[float, NDArray[np.uint8], FloatArray]]:
    """(t [s] from the first colour frame, BGR colour, depth [m] aligned to it) of the
    pipeline until it gives no frame for 2 s; the pipeline is stopped at the end."""
    t0 = None
    try:
        while True:
            ok, fs = pipe.try_wait_for_frames(2000)
            if not ok:
                return
            fs = align.process(fs)
            d, c = fs.get_depth_frame(), fs.get_color_frame()
            if not d or not c:
                continue
            t0 = c.get_timestamp() if t0 is None else t0
            img = np.asanyarray(c.get_data())
            if c.get_profile().format() == rs.format.rgb8:
                img = img[..., ::-1]
            depth = np.asanyarray(d.get_data()).astype(np.float64) * d.get_units()
            yield (c.get_timestamp() - t0) / 1000.0, np.ascontiguousarray(img), depth
    finally:
        pipe.stop()


def draw_overlay(
    frame: NDArray[np.uint8], markers: dict[int, Any], hand: Any, camera: Camera
) -> NDArray[np.uint8]:
    """The frame with marker outlines and axes, the hand skeleton and what is not seen."""
    import cv2

    img = frame.copy()
    for mid, (T, px) in markers.items():
        cv2.polylines(img, [px.astype(np.int32).reshape(-1, 1, 2)], True, (0, 200, 0), 2)
        rvec, _ = cv2.Rodrigues(T[:3, :3])
        cv2.drawFrameAxes(img, camera.matrix, camera.dist, rvec, T[:3, 3], 0.03, 2)
        cv2.putText(img, str(mid), tuple(int(v) for v in px[0]), 0, 0.6, (0, 200, 0), 2)
    if hand is not None:
        for a, b in HAND_BONES:
            pa, pb = hand.pixels[a].astype(int), hand.pixels[b].astype(int)
            cv2.line(img, tuple(pa), tuple(pb), (255, 160, 0), 2)
    missing = [str(m) for m in range(8) if m not in markers]
    text = f"hand {'seen' if hand is not None else 'NOT SEEN'} | markers seen: "
    text += " ".join(str(m) for m in sorted(markers)) or "none"
    cv2.putText(img, text, (10, 24), 0, 0.6, (0, 0, 255) if hand is None else (0, 160, 0), 2)
    if "0" in missing:
        cv2.putText(img, "reference marker 0 NOT SEEN", (10, 50), 0, 0.6, (0, 0, 255), 2)
    return img


#: The MediaPipe hand skeleton (pairs of keypoint ids).
HAND_BONES = (
    (0, 1),
    (1, 2),
    (2, 3),
    (3, 4),
    (0, 5),
    (5, 6),
    (6, 7),
    (7, 8),
    (5, 9),
    (9, 10),
    (10, 11),
    (11, 12),
    (9, 13),
    (13, 14),
    (14, 15),
    (15, 16),
    (13, 17),
    (0, 17),
    (17, 18),
    (18, 19),
    (19, 20),
)


def record_frames(
    frames: Iterable[tuple[Any, ...]],
    out: Path,
    *,
    size: tuple[int, int],
    camera: Camera | None = None,
    hfov_deg: float = 60.0,
    dictionary: str = "DICT_4X4_50",
    marker_size_m: float = 0.05,
    source: dict[str, Any] | None = None,
    on_frame: Callable[[NDArray[np.uint8], dict[int, Any], Any], bool] | None = None,
    video_fps: float | None = None,
    on_sample: OnSample | None = None,
) -> dict[str, Any]:
    """The recording of ``(t [s], BGR frame[, depth [m] aligned to it])`` into ``out``; Ctrl-C
    (KeyboardInterrupt) or ``on_frame`` returning False ends it with everything so far
    written. With depth, keypoints are the image landmarks back-projected at their depth.
    ``video_fps``: also write the frames as ``out/video.mp4`` (live sources keep their raw
    video this way; a video file is copied instead). ``on_sample`` gets every frame's
    keypoints and marker poses as soon as they are tracked."""
    from handlfd.capture.markers import MarkerDetector
    from handlfd.recording import Recording, write_recording

    width, height = size
    camera = camera or Camera.from_fov(width, height, hfov_deg)
    if (camera.width, camera.height) != (width, height):
        raise HandlfdError(
            f"the calibration is for {camera.width} x {camera.height} images, the video is "
            f"{width} x {height}: calibrate this camera at this resolution."
        )
    detector = MarkerDetector(camera.matrix, camera.dist, marker_size_m, dictionary)
    writer = _video_writer(out, video_fps, (width, height))
    seen = _track_frames(frames, detector, camera, on_frame, writer, on_sample)
    if not seen.times:
        raise HandlfdError("no frames were recorded (the source gave none).")
    t = np.asarray(seen.times)
    kps = np.stack(seen.keypoints)
    frame_t, frame_p, frame_q = _marker_blocks(t, seen.poses)
    hand_seen = np.all(np.isfinite(kps), axis=(1, 2))
    meta = {
        **(source or {}),
        "frames": len(seen.times),
        "interrupted": seen.interrupted,
        "camera": {
            "matrix": camera.matrix.round(6).tolist(),
            "dist_coeffs": camera.dist.round(8).tolist(),
            "width": width,
            "height": height,
            "from": camera.source,
        },
        "markers": {"dictionary": dictionary, "size_m": marker_size_m},
        "seen": {
            "hand": float(hand_seen.mean()),
            **{str(m): float(np.isfinite(frame_t[:, m]).mean()) for m in range(8)},
        },
        "hand_3d": (
            "aligned depth at the image landmarks (PnP fit where depth is missing)"
            if seen.used_depth
            else "MediaPipe world landmarks fitted to the image landmarks (PnP)"
        ),
    }
    rec = Recording(
        hand_t=t,
        keypoint_t=np.repeat(t[:, None], 21, axis=1),  # a block keeps its time; NaN = unseen
        keypoints=kps,
        marker_t=frame_t.copy(),
        marker_p=frame_p.copy(),
        frame_t=frame_t,
        frame_p=frame_p,
        frame_q=frame_q,
        meta=meta,
    )
    write_recording(rec, out)
    return meta


def _video_writer(out: Path, video_fps: float | None, size: tuple[int, int]) -> Any:
    """The writer of ``out/video.mp4`` at ``video_fps`` (None without a rate)."""
    if video_fps is None:
        return None
    import cv2

    return cv2.VideoWriter(str(out / "video.mp4"), cv2.VideoWriter.fourcc(*"mp4v"), video_fps, size)


@dataclass
class _Tracked:
    """What :func:`_track_frames` saw, frame by frame: times [s], keypoints (21, 3) [m] in
    the camera frame (NaN: no hand), marker poses c_T_o by id; whether Ctrl-C ended it and
    whether depth placed the keypoints."""

    times: list[float] = field(default_factory=list)
    keypoints: list[FloatArray] = field(default_factory=list)
    poses: list[dict[int, FloatArray]] = field(default_factory=list)
    interrupted: bool = False
    used_depth: bool = False


def _track_frames(
    frames: Iterable[tuple[Any, ...]],
    detector: Any,
    camera: Camera,
    on_frame: Callable[[NDArray[np.uint8], dict[int, Any], Any], bool] | None,
    writer: Any,
    on_sample: OnSample | None = None,
) -> _Tracked:
    """Markers and hand of every frame until the frames end, ``on_frame`` says stop or
    Ctrl-C; each frame also into ``writer`` (released at the end) when there is one, and
    its samples to ``on_sample``."""
    from handlfd.capture.hands import HandTracker, camera_keypoints

    seen = _Tracked()
    with HandTracker(video=True) as tracker:
        try:
            for t, frame, *rest in frames:
                if writer is not None:
                    writer.write(frame)
                depth = rest[0] if rest else None
                markers = detector.detect(frame)
                hand = tracker.detect(frame, t)
                kp = np.full((21, 3), np.nan)
                if hand is not None:
                    kp, _ = camera_keypoints(hand, camera.matrix, camera.dist)
                    if depth is not None:
                        kp = depth_keypoints(hand.pixels, depth, camera.matrix, fallback=kp)
                        seen.used_depth = True
                seen.times.append(float(t))
                seen.keypoints.append(kp)
                seen.poses.append({m: T for m, (T, _) in markers.items()})
                if on_sample is not None:
                    on_sample(float(t), kp, seen.poses[-1])
                if on_frame is not None and not on_frame(frame, markers, hand):
                    break
        except KeyboardInterrupt:
            seen.interrupted = True
        finally:
            if writer is not None:
                writer.release()
    return seen


def _marker_blocks(
    t: FloatArray, poses: list[dict[int, FloatArray]]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per frame and marker 0..7: time [s], position [m] and quaternion (x, y, z, w) of the
    poses seen; NaN where a marker was not."""
    from handlfd.geometry import quat_from_matrix

    n = len(t)
    frame_p = np.full((n, 8, 3), np.nan)
    frame_q = np.full((n, 8, 4), np.nan)
    for k, seen in enumerate(poses):
        for m, T in seen.items():
            frame_p[k, m] = T[:3, 3]
            frame_q[k, m] = quat_from_matrix(T[:3, :3])
    frame_t = np.where(np.isfinite(frame_p[..., 0]), t[:, None], np.nan)
    return frame_t, frame_p, frame_q
