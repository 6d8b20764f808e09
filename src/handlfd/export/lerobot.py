"""Episodes written as a LeRobotDataset (codebase version v3.0) folder.

The layout (what ``lerobot.datasets.LeRobotDataset(repo_id, root=...)`` reads)::

    meta/info.json                          fps, features (dtype, shape, names), paths
    meta/stats.json                         per feature: min, max, mean, std, count, q01..q99
    meta/tasks.parquet                      task (the index) -> task_index
    meta/subtasks.parquet                   skill (the index) -> subtask_index
    meta/episodes/chunk-000/file-000.parquet  per episode: length, tasks, where its rows and
                                            video are, its own stats
    data/chunk-000/file-000.parquet         per frame: the vectors, timestamp, frame_index,
                                            episode_index, index, task_index, subtask_index
    videos/observation.images.front/chunk-000/file-000.mp4  every episode's video, in turn

The skill of every frame is its subtask (``subtask_index``; LeRobot gives it as
``item["subtask"]``). pyarrow writes the parquet files (the ``dataset`` extra), imageio's
FFmpeg the video (H.264, yuv420p, the ``sim`` extra: the runs' videos, or frames rendered
again from what a run without one measured).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from handlfd.errors import HandlfdError
from handlfd.export.episodes import FPS, Episode

FloatArray = NDArray[np.float64]

CODEBASE_VERSION = "v3.0"
#: The simulation's camera, as a LeRobot feature.
CAMERA_KEY = "observation.images.front"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
INDEX_COLUMNS = ("frame_index", "episode_index", "index", "task_index", "subtask_index")


def require_pyarrow() -> tuple[Any, Any]:
    """pyarrow and pyarrow.parquet; one sentence naming the ``dataset`` extra without."""
    from handlfd.extras import require

    require("pyarrow", "dataset", "Exporting a LeRobot dataset")
    import pyarrow as pa
    import pyarrow.parquet as pq

    return pa, pq


def check_episodes(episodes: list[Episode]) -> None:
    """One sentence when the episodes cannot share a dataset's features."""
    first = episodes[0]
    for ep in episodes[1:]:
        if ep.object_ids != first.object_ids:
            raise HandlfdError(
                f"{ep.run} has cubes {list(ep.object_ids)}, {first.run} {list(first.object_ids)}: "
                "one dataset holds runs of one set of cubes."
            )
    with_video = [ep.video is not None for ep in episodes]
    if any(with_video) and not all(with_video):
        missing = episodes[with_video.index(False)].run
        raise HandlfdError(
            f"{missing} has no video.mp4 and ran another arm than the bundled one (which "
            "handlfd cannot render again): simulate it with --video."
        )


def write_dataset(
    episodes: list[Episode], root: Path, *, robot_type: str | None = None
) -> dict[str, Any]:
    """``episodes`` as a LeRobotDataset v3.0 in folder ``root`` (created, empty); its
    ``info.json`` returned."""
    pa, pq = require_pyarrow()
    check_episodes(episodes)
    tasks = list(dict.fromkeys(ep.task for ep in episodes))
    skills = list(dict.fromkeys(s for ep in episodes for s in ep.skills))
    columns = _frames(episodes, tasks, skills)
    features = _features(episodes[0], columns)
    video = None
    if episodes[0].video is not None:
        video = _write_video(
            episodes, root / VIDEO_PATH.format(video_key=CAMERA_KEY, chunk_index=0, file_index=0)
        )
        features[CAMERA_KEY] = video["feature"]
    data = root / DATA_PATH.format(chunk_index=0, file_index=0)
    data.parent.mkdir(parents=True)
    pq.write_table(_table(pa, columns, features), data)
    _write_index(pa, pq, root / "meta/tasks.parquet", "task", tasks)
    _write_index(pa, pq, root / "meta/subtasks.parquet", "subtask", skills)
    episode_stats = [_stats(_rows(columns, e), video, e) for e in range(len(episodes))]
    stats = _stats(columns, video, None)
    (root / "meta/stats.json").write_text(json.dumps(stats, indent=2) + "\n")
    _write_episodes(pa, pq, root / EPISODES_PATH, episodes, tasks, episode_stats, video)
    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot_type,
        "total_episodes": len(episodes),
        "total_frames": int(columns["index"].size),
        "total_tasks": len(tasks),
        "chunks_size": 1000,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "fps": FPS,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH if video is not None else None,
        "features": features,
    }
    (root / "meta/info.json").write_text(json.dumps(info, indent=4) + "\n")
    return info


def _frames(episodes: list[Episode], tasks: list[str], skills: list[str]) -> dict[str, Any]:
    """Every frame's columns, episode after episode."""
    lengths = [ep.length for ep in episodes]
    frame_index = np.concatenate([np.arange(n) for n in lengths])
    columns: dict[str, Any] = {
        key: np.concatenate([ep.vectors[key] for ep in episodes]).astype(np.float32)
        for key in episodes[0].vectors
    }
    columns["timestamp"] = (frame_index / FPS).astype(np.float32)
    columns["frame_index"] = frame_index.astype(np.int64)
    columns["episode_index"] = np.repeat(np.arange(len(episodes)), lengths).astype(np.int64)
    columns["index"] = np.arange(sum(lengths), dtype=np.int64)
    columns["task_index"] = np.repeat([tasks.index(ep.task) for ep in episodes], lengths).astype(
        np.int64
    )
    of = {s: i for i, s in enumerate(skills)}
    columns["subtask_index"] = np.array(
        [of[s] for ep in episodes for s in ep.skills], dtype=np.int64
    )
    return columns


def _features(first: Episode, columns: dict[str, Any]) -> dict[str, Any]:
    features: dict[str, Any] = {
        key: {"dtype": "float32", "shape": [columns[key].shape[1]], "names": first.names[key]}
        for key in first.vectors
    }
    features["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
    for key in INDEX_COLUMNS:
        features[key] = {"dtype": "int64", "shape": [1], "names": None}
    return features


def _table(pa: Any, columns: dict[str, Any], features: dict[str, Any]) -> Any:
    """The frames as an Arrow table: vectors as fixed-size lists, the rest as scalars (the
    types LeRobot's ``datasets`` features read)."""
    arrays, names = [], []
    for key, ft in features.items():
        if ft["dtype"] == "video":
            continue
        x = columns[key]
        if x.ndim == 2:
            arrays.append(pa.FixedSizeListArray.from_arrays(pa.array(x.ravel()), x.shape[1]))
        else:
            arrays.append(pa.array(x))
        names.append(key)
    table = pa.Table.from_arrays(arrays, names=names)
    return table.replace_schema_metadata(
        {
            "huggingface": json.dumps(
                {
                    "info": {
                        "features": {
                            key: _hf_feature(ft)
                            for key, ft in features.items()
                            if ft["dtype"] != "video"
                        }
                    }
                }
            )
        }
    )


def _hf_feature(ft: dict[str, Any]) -> dict[str, Any]:
    """A feature as the ``datasets`` library describes it in a parquet file's metadata."""
    value = {"dtype": ft["dtype"], "_type": "Value"}
    if ft["shape"] == [1]:
        return value
    return {"feature": value, "length": ft["shape"][0], "_type": "List"}


def _write_index(pa: Any, pq: Any, path: Path, name: str, values: list[str]) -> None:
    """``values`` -> ``<name>_index`` in pandas' layout (the values are the frame's index,
    as LeRobot writes and reads ``meta/tasks.parquet``)."""
    pandas = {
        "index_columns": ["__index_level_0__"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "str",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": f"{name}_index",
                "field_name": f"{name}_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": None,
                "field_name": "__index_level_0__",
                "pandas_type": "object",
                "numpy_type": "str",
                "metadata": None,
            },
        ],
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }
    table = pa.table(
        {
            f"{name}_index": pa.array(range(len(values)), pa.int64()),
            "__index_level_0__": pa.array(values, pa.large_string()),
        }
    ).replace_schema_metadata({"pandas": json.dumps(pandas)})
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)


def _rows(columns: dict[str, Any], episode: int) -> dict[str, Any]:
    keep = columns["episode_index"] == episode
    return {key: x[keep] for key, x in columns.items()}


def _vector_stats(x: NDArray[Any]) -> dict[str, Any]:
    x = np.asarray(x).reshape(len(x), -1)
    out: dict[str, Any] = {
        "min": x.min(axis=0).tolist(),  # the column's own type (integers stay integers)
        "max": x.max(axis=0).tolist(),
        "mean": x.mean(axis=0, dtype=np.float64).tolist(),
        "std": x.std(axis=0, dtype=np.float64).tolist(),
        "count": [len(x)],
    }
    for q in QUANTILES:
        out[f"q{round(100 * q):02d}"] = np.quantile(x, q, axis=0).tolist()
    return out


def _stats(columns: dict[str, Any], video: dict | None, episode: int | None) -> dict[str, Any]:
    """Every feature's statistics over ``columns`` (and the video's, of one ``episode`` or
    of all)."""
    stats = {key: _vector_stats(x) for key, x in columns.items()}
    if video is not None:
        counts = video["histograms"]
        hist = counts.sum(axis=0) if episode is None else counts[episode]
        stats[CAMERA_KEY] = _image_stats(
            hist, video["frames"][episode] if episode is not None else int(np.sum(video["frames"]))
        )
    return stats


def _image_stats(hist: NDArray[np.int64], frames: int) -> dict[str, Any]:
    """Per-channel statistics (3, 1, 1) of pixel values scaled to [0, 1], from each
    channel's histogram of its 256 values (LeRobot's layout for images)."""
    v = np.arange(256) / 255.0
    out: dict[str, list] = {k: [] for k in ("min", "max", "mean", "std")}
    quantiles: dict[str, list] = {f"q{round(100 * q):02d}": [] for q in QUANTILES}
    for h in hist:
        n = h.sum()
        seen = np.flatnonzero(h)
        mean = float(h @ v / n)
        out["min"].append([[float(v[seen[0]])]])
        out["max"].append([[float(v[seen[-1]])]])
        out["mean"].append([[mean]])
        out["std"].append([[float(np.sqrt(h @ (v - mean) ** 2 / n))]])
        cdf = np.cumsum(h) / n
        for q in QUANTILES:
            quantiles[f"q{round(100 * q):02d}"].append([[float(v[np.searchsorted(cdf, q)])]])
    return {**out, "count": [frames], **quantiles}


def _write_video(episodes: list[Episode], path: Path) -> dict[str, Any]:
    """Every episode's camera frames, one episode after the other, as one H.264 (yuv420p)
    MP4 at FPS; each episode's frame count checked against its frames, and each channel's
    histogram."""
    from handlfd.simulation.video import video_writer

    path.parent.mkdir(parents=True)
    histograms, frames, size = [], [], None
    with video_writer(path, FPS) as writer:
        for ep in episodes:
            hist = np.zeros((3, 256), dtype=np.int64)
            n = 0
            for frame in ep.video():
                size = frame.shape
                writer.append_data(frame)
                for c in range(3):
                    hist[c] += np.bincount(frame[..., c].ravel(), minlength=256)
                n += 1
            if n != ep.length:
                raise HandlfdError(
                    f"{ep.run / 'video.mp4'} has {n} frames, its run {ep.length} at {FPS} "
                    "fps: simulate the run again with --video."
                )
            histograms.append(hist)
            frames.append(n)
    assert size is not None
    feature = {
        "dtype": "video",
        "shape": [size[0], size[1], 3],
        "names": ["height", "width", "channels"],
        "info": {
            "video.height": size[0],
            "video.width": size[1],
            "video.codec": "h264",
            "video.pix_fmt": "yuv420p",
            "video.is_depth_map": False,
            "video.fps": FPS,
            "video.channels": 3,
            "has_audio": False,
        },
    }
    return {"feature": feature, "histograms": np.array(histograms), "frames": frames}


def _write_episodes(
    pa: Any,
    pq: Any,
    path: Path,
    episodes: list[Episode],
    tasks: list[str],
    stats: list[dict[str, Any]],
    video: dict | None,
) -> None:
    """meta/episodes: per episode its length, task, rows, video span and statistics."""
    lengths = np.array([ep.length for ep in episodes], dtype=np.int64)
    ends = np.cumsum(lengths)
    n = len(episodes)
    rows: dict[str, Any] = {
        "episode_index": pa.array(range(n), pa.int64()),
        "tasks": pa.array([[ep.task] for ep in episodes], pa.list_(pa.string())),
        "length": pa.array(lengths),
        "data/chunk_index": pa.array([0] * n, pa.int64()),
        "data/file_index": pa.array([0] * n, pa.int64()),
        "dataset_from_index": pa.array(ends - lengths),
        "dataset_to_index": pa.array(ends),
    }
    if video is not None:
        rows[f"videos/{CAMERA_KEY}/chunk_index"] = pa.array([0] * n, pa.int64())
        rows[f"videos/{CAMERA_KEY}/file_index"] = pa.array([0] * n, pa.int64())
        rows[f"videos/{CAMERA_KEY}/from_timestamp"] = pa.array((ends - lengths) / FPS)
        rows[f"videos/{CAMERA_KEY}/to_timestamp"] = pa.array(ends / FPS)
    rows["meta/episodes/chunk_index"] = pa.array([0] * n, pa.int64())
    rows["meta/episodes/file_index"] = pa.array([0] * n, pa.int64())
    for key in stats[0]:
        for stat in stats[0][key]:
            rows[f"stats/{key}/{stat}"] = pa.array([s[key][stat] for s in stats])
    path.parent.mkdir(parents=True)
    pq.write_table(pa.table(rows), path)
