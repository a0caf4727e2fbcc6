"""LeRobotDataset v3.0 export and import: the project's episodes in Hugging Face's format.

Written with pyarrow in the layout lerobot's ``LeRobotDataset`` (0.4) writes, every table in
one file (chunk 000, file 000)::

    OUT/
      meta/info.json        codebase_version "v3.0", fps, features, data_path, video_path,
                            totals, splits {"train": "0:K", "val": "K:N"} (episode ranges)
      meta/stats.json       per feature: min, max, mean, std, count, q01 q10 q50 q90 q99
                            (images: per channel in [0, 1], shape (3, 1, 1))
      meta/tasks.parquet    task strings (the index) -> task_index
      meta/episodes/chunk-000/file-000.parquet
                            episode_index, tasks, length, dataset_from_index/to_index, data/
                            and videos/ file indices, from/to_timestamp, stats/<feature>/<stat>
      data/chunk-000/file-000.parquet
                            one row per frame: observation.images.front (PNG bytes, unless
                            --video), action, stamp_ns, command_stamp_ns, timestamp,
                            frame_index, episode_index, index, task_index
      videos/observation.images.front/chunk-000/file-000.mp4   with --video: AV1, yuv420p

A frame is one labelled sample of a prepared dataset (``samples.parquet``), so the export has
prepare's frames, split and images (the training size). ``action`` is the teleop command in
effect, named as LeRobot's LeKiwi base names it, in its units: ``x.vel`` m/s forward and
``theta.vel`` deg/s counter-clockwise. ``timestamp`` is ``frame_index / fps``, as LeRobot
expects; the recorded stamps of the frame and its command travel in ``stamp_ns`` and
``command_stamp_ns``, so that an import restores them exactly.
Train episodes come first, then validation ones, and ``splits`` says where each side lies.

The import takes a LeRobot dataset of a differential-drive base (an action with ``x.vel`` and
``theta.vel``, no sideways ``y.vel``) with one camera, as images or video, and writes one
episode per LeRobot episode, each frame with its command (at ``command_stamp_ns``, else at the
frame's ``timestamp``, as are frames without ``stamp_ns``); a dataset
with both a train and a val split keeps it (``meta.json`` ``split``). Video needs PyAV
(``pip install av``), which the project imports only here and only for video.
"""

from __future__ import annotations

import io
import json
import math
import os
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from PIL import Image

from litevla.data.prepare import DatasetError
from litevla.data.recorder import EpisodeRecorder, fsync_dir, staged_episode_dir

CODEBASE_VERSION = "v3.0"
CAMERA = "observation.images.front"
ACTION_NAMES = ("x.vel", "theta.vel")
"""LeKiwi's base velocity names: m/s along +x and deg/s about +z (counter-clockwise)."""
SIDEWAYS = "y.vel"
STAMP = "stamp_ns"
COMMAND_STAMP = "command_stamp_ns"
"""Extra columns: the recorded stamps (int ns) of the frame and of its command; they are not
observations, so LeRobot policies skip them."""
STAMPS = (STAMP, COMMAND_STAMP)
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
TASKS_PATH = "meta/tasks.parquet"
QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
SPLIT_NAMES = {"train": "train", "val": "val", "validation": "val"}
"""LeRobot split names and the project side each maps to; others (e.g. "test") are ignored."""
VIDEO_CODEC = "libsvtav1"
VIDEO_OPTIONS = {"g": "2", "crf": "30"}
"""LeRobot's encoder defaults: a keyframe every 2 frames keeps seeking to a frame cheap."""


@dataclass(frozen=True)
class LeRobotExport:
    """What ``export_lerobot`` wrote."""

    out: Path
    episodes: int
    frames: int
    splits: dict[str, str]
    fps: int
    video: bool

    def summary(self) -> str:
        images = "mp4 video" if self.video else "PNG images"
        return (
            f"wrote LeRobotDataset {CODEBASE_VERSION} {self.out}: {self.episodes} episodes, "
            f"{self.frames} frames at {self.fps} fps, {images}, splits {self.splits}"
        )


@dataclass(frozen=True)
class LeRobotImport:
    """What ``import_lerobot`` wrote."""

    episode_dirs: tuple[Path, ...]
    frames: int
    split_kept: bool

    def summary(self) -> str:
        split = "kept the source's train/val split" if self.split_kept else "no split kept"
        return (
            f"imported {len(self.episode_dirs)} episodes, {self.frames} frames ({split}); "
            "run litevla data prepare next"
        )


def _av() -> Any:
    try:
        import av
    except ImportError:
        raise DatasetError("LeRobot video needs PyAV: pip install av (or litevla[video])") from None
    return av


def _feature_stats(values: np.ndarray) -> dict[str, list[Any]]:
    """LeRobot's statistics of an (N, D) array, per column."""
    as_float = values.astype(np.float64)
    stats: dict[str, list[Any]] = {
        "min": values.min(axis=0).tolist(),
        "max": values.max(axis=0).tolist(),
        "mean": as_float.mean(axis=0).tolist(),
        "std": as_float.std(axis=0).tolist(),
        "count": [len(values)],
    }
    for name, q in QUANTILES.items():
        stats[name] = np.quantile(as_float, q, axis=0).tolist()
    return stats


def _image_stats(histograms: np.ndarray, frames: int) -> dict[str, list[Any]]:
    """Per-channel statistics in [0, 1] from (3, 256) counts of uint8 pixel values."""
    levels = np.arange(256) / 255.0
    totals = histograms.sum(axis=1)
    mean = histograms @ levels / totals
    std = np.sqrt(np.maximum(histograms @ levels**2 / totals - mean**2, 0.0))
    cumulative = np.cumsum(histograms, axis=1) / totals[:, None]
    present = histograms > 0

    def per_channel(values: np.ndarray) -> list[Any]:
        return [[[float(value)]] for value in values]

    stats = {
        "min": per_channel(levels[present.argmax(axis=1)]),
        "max": per_channel(levels[255 - present[:, ::-1].argmax(axis=1)]),
        "mean": per_channel(mean),
        "std": per_channel(std),
        "count": [frames],
    }
    for name, q in QUANTILES.items():
        stats[name] = per_channel(levels[(cumulative >= q - 1e-12).argmax(axis=1)])
    return stats


def _read_prepared(dataset: Path) -> pd.DataFrame:
    if not (dataset / "samples.parquet").exists():
        raise DatasetError(
            f"{dataset} has no samples.parquet; run litevla data prepare {dataset} first"
        )
    samples = pd.read_parquet(dataset / "samples.parquet")
    if samples.empty:
        raise DatasetError(f"{dataset}/samples.parquet has no samples to export")
    return samples


def _fps(samples: pd.DataFrame) -> int:
    """The frame rate: the median frame period over all episodes, rounded to whole Hz."""
    periods = np.concatenate(
        [np.diff(np.sort(group.to_numpy())) for _, group in samples.groupby("episode")["stamp_ns"]]
    )
    periods = periods[periods > 0]
    if len(periods) == 0:
        raise DatasetError("every episode has a single frame; LeRobot needs a frame rate")
    return max(1, round(1e9 / float(np.median(periods))))


def _write_parquet(table: pa.Table, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)


def _hf_features(video: bool) -> dict[str, Any]:
    """The ``datasets`` feature types of the data table, stored in its schema metadata."""

    def value(dtype: str) -> dict[str, str]:
        return {"dtype": dtype, "_type": "Value"}

    features: dict[str, Any] = {} if video else {CAMERA: {"_type": "Image"}}
    features |= {
        "action": {"feature": value("float32"), "length": 2, "_type": "List"},
        **{name: value("int64") for name in STAMPS},
        "timestamp": value("float32"),
        **{name: value("int64") for name in ("frame_index", "episode_index", "index")},
        "task_index": value("int64"),
    }
    return features


def export_lerobot(dataset: Path, out: Path, *, video: bool = False) -> LeRobotExport:
    """Write the prepared ``dataset`` as a LeRobotDataset v3.0 at ``out`` (a new folder).

    The folder is written under ``OUT.partial`` and renamed when complete.
    """
    dataset, out = Path(dataset), Path(out)
    if out.exists() and any(out.iterdir()):
        raise DatasetError(f"{out} exists and is not empty; export into a new folder")
    samples = _read_prepared(dataset)
    fps = _fps(samples)
    order = (
        samples.assign(side=samples["split"].map({"train": 0, "val": 1}))
        .sort_values(["side", "episode", "stamp_ns"], kind="stable")
        .reset_index(drop=True)
    )
    episodes = list(dict.fromkeys(order["episode"]))
    tasks = list(dict.fromkeys(order["instruction"]))
    task_index = {task: index for index, task in enumerate(tasks)}
    first_image = dataset / order.loc[0, "image"]
    with Image.open(first_image) as image:
        width, height = image.size
    if video and (height % 2 or width % 2):
        raise DatasetError(
            f"{first_image} is {width}x{height}; yuv420p video needs an even width and height: "
            "prepare with an even --set frame_shape, or export without --video"
        )
    partial = out.with_name(out.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    data_path = partial / DATA_PATH.format(chunk_index=0, file_index=0)
    data_path.parent.mkdir(parents=True)
    schema = _data_schema(video)
    rows: dict[str, list[Any]] = {key: [] for key in schema.names if key != CAMERA}
    episode_rows: list[dict[str, Any]] = []
    histograms = np.zeros((3, 256), dtype=np.int64)
    encoder = _VideoWriter(partial, fps, height, width) if video else None
    try:
        with pq.ParquetWriter(data_path, schema) as writer:
            for episode_index, name in enumerate(episodes):
                frames = order[order["episode"] == name]
                start = len(rows["index"])
                images: list[dict[str, Any]] = []
                episode_histograms = np.zeros((3, 256), dtype=np.int64)
                for frame_index, sample in enumerate(frames.itertuples(index=False)):
                    path = dataset / sample.image
                    data = path.read_bytes()
                    with Image.open(io.BytesIO(data)) as image:
                        pixels = np.asarray(image.convert("RGB"))
                    if pixels.shape != (height, width, 3):
                        raise DatasetError(
                            f"{path} is {pixels.shape[1]}x{pixels.shape[0]}, but {first_image} "
                            f"is {width}x{height}; a LeRobot camera has one size: prepare with "
                            "one --set frame_shape"
                        )
                    for channel in range(3):
                        episode_histograms[channel] += np.bincount(
                            pixels[..., channel].ravel(), minlength=256
                        )
                    if encoder is not None:
                        encoder.add(pixels)
                    else:
                        images.append(
                            {"bytes": data, "path": f"frame-{start + frame_index:06d}.png"}
                        )
                    rows["action"].append([float(sample.linear), math.degrees(sample.angular)])
                    rows[STAMP].append(int(sample.stamp_ns))
                    rows[COMMAND_STAMP].append(int(sample.command_stamp_ns))
                    rows["timestamp"].append(frame_index / fps)
                    rows["frame_index"].append(frame_index)
                    rows["episode_index"].append(episode_index)
                    rows["index"].append(start + frame_index)
                    rows["task_index"].append(task_index[sample.instruction])
                end = len(rows["index"])
                columns = {key: values[start:end] for key, values in rows.items()}
                writer.write_table(
                    pa.table({**({} if video else {CAMERA: images}), **columns}, schema=schema)
                )
                histograms += episode_histograms
                episode_rows.append(
                    _episode_row(episode_index, name, frames, columns, start, fps, video)
                    | _flat_stats(_stats_of(columns, episode_histograms, end - start))
                )
        if encoder is not None:
            encoder.close()
        _write_meta_tables(partial, episode_rows, tasks)
        stats = _stats_of(rows, histograms, len(rows["index"]))
        train = int((order.drop_duplicates("episode")["split"] == "train").sum())
        splits = {
            part: f"{lo}:{hi}"
            for part, lo, hi in (("train", 0, train), ("val", train, len(episodes)))
            if hi > lo
        }
        info = _info(
            fps, len(episodes), len(rows["index"]), len(tasks), splits, video, height, width
        )
        (partial / "meta" / "info.json").write_text(json.dumps(info, indent=4) + "\n")
        (partial / "meta" / "stats.json").write_text(json.dumps(stats, indent=4) + "\n")
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    if out.exists():
        out.rmdir()
    os.replace(partial, out)
    fsync_dir(out.parent)
    return LeRobotExport(out, len(episodes), len(rows["index"]), splits, fps, video)


def _episode_row(
    episode_index: int,
    name: str,
    frames: pd.DataFrame,
    columns: dict[str, list[Any]],
    start: int,
    fps: int,
    video: bool,
) -> dict[str, Any]:
    """One row of ``meta/episodes``; ``litevla/episode`` names the source episode."""
    end = start + len(columns["index"])
    row: dict[str, Any] = {
        "episode_index": episode_index,
        "tasks": [str(frames["instruction"].iloc[0])],
        "length": end - start,
        "data/chunk_index": 0,
        "data/file_index": 0,
        "dataset_from_index": start,
        "dataset_to_index": end,
    }
    if video:
        row |= {
            f"videos/{CAMERA}/chunk_index": 0,
            f"videos/{CAMERA}/file_index": 0,
            f"videos/{CAMERA}/from_timestamp": start / fps,
            f"videos/{CAMERA}/to_timestamp": end / fps,
        }
    return row | {
        "meta/episodes/chunk_index": 0,
        "meta/episodes/file_index": 0,
        "litevla/episode": name,
    }


def _flat_stats(stats: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """``stats/<feature>/<stat>`` columns, as ``meta/episodes`` holds an episode's stats."""
    return {
        f"stats/{feature}/{stat}": value
        for feature, values in stats.items()
        for stat, value in values.items()
    }


def _stats_of(rows: dict[str, list[Any]], histograms: np.ndarray, frames: int) -> dict[str, Any]:
    stats = {CAMERA: _image_stats(histograms, frames)}
    for key in (
        "action",
        *STAMPS,
        "timestamp",
        "frame_index",
        "episode_index",
        "index",
        "task_index",
    ):
        values = np.asarray(rows[key], dtype=np.float32 if key in ("action", "timestamp") else None)
        stats[key] = _feature_stats(values.reshape(len(values), -1))
    return stats


def _data_schema(video: bool) -> pa.Schema:
    """The frames table: its arrow types and, as ``datasets`` stores them, its features."""
    types = {
        CAMERA: pa.struct([("bytes", pa.binary()), ("path", pa.string())]),
        "action": pa.list_(pa.float32(), 2),
        **dict.fromkeys(STAMPS, pa.int64()),
        "timestamp": pa.float32(),
        "frame_index": pa.int64(),
        "episode_index": pa.int64(),
        "index": pa.int64(),
        "task_index": pa.int64(),
    }
    features = _hf_features(video)
    metadata = {"huggingface": json.dumps({"info": {"features": features}})}
    return pa.schema([(key, types[key]) for key in features], metadata=metadata)


def _write_meta_tables(root: Path, episode_rows: list[dict[str, Any]], tasks: list[str]) -> None:
    _write_parquet(pa.Table.from_pylist(episode_rows), root / EPISODES_PATH)
    # The task string is the pandas index, as lerobot's load_tasks reads it.
    table = pa.Table.from_pandas(pd.DataFrame({"task_index": range(len(tasks))}, index=tasks))
    _write_parquet(table, root / TASKS_PATH)


def _info(
    fps: int,
    episodes: int,
    frames: int,
    tasks: int,
    splits: dict[str, str],
    video: bool,
    height: int,
    width: int,
) -> dict[str, Any]:
    camera: dict[str, Any] = {
        "dtype": "video" if video else "image",
        "shape": [height, width, 3],
        "names": ["height", "width", "channels"],
    }
    if video:
        camera["info"] = {
            "video.height": height,
            "video.width": width,
            "video.codec": "av1",
            "video.pix_fmt": "yuv420p",
            "video.is_depth_map": False,
            "video.fps": fps,
            "video.channels": 3,
            "has_audio": False,
        }

    def scalar(dtype: str) -> dict[str, Any]:
        return {"dtype": dtype, "shape": [1], "names": None}

    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": "turtlebot4",
        "total_episodes": episodes,
        "total_frames": frames,
        "total_tasks": tasks,
        "chunks_size": 1000,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "fps": fps,
        "splits": splits,
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH if video else None,
        "features": {
            CAMERA: camera,
            "action": {"dtype": "float32", "shape": [2], "names": list(ACTION_NAMES)},
            **{name: scalar("int64") for name in STAMPS},
            "timestamp": scalar("float32"),
            "frame_index": scalar("int64"),
            "episode_index": scalar("int64"),
            "index": scalar("int64"),
            "task_index": scalar("int64"),
        },
    }


class _VideoWriter:
    """Every exported frame, in order, into the camera's one mp4 (pts = frame number).

    SVT-AV1 run as root switches the thread that starts the encoder to SCHED_FIFO at priority
    99, which every thread and child process started from it afterwards inherits: a busy one
    then owns a core. The writer puts the calling thread's scheduling back after every call
    into the encoder.
    """

    def __init__(self, root: Path, fps: int, height: int, width: int) -> None:
        self.scheduling = os.sched_getscheduler(0), os.sched_getparam(0)
        av = _av()
        path = root / VIDEO_PATH.format(video_key=CAMERA, chunk_index=0, file_index=0)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.container = av.open(str(path), mode="w")
        self.stream = self.container.add_stream(VIDEO_CODEC, rate=fps, options=VIDEO_OPTIONS)
        self.stream.width, self.stream.height, self.stream.pix_fmt = width, height, "yuv420p"
        self.frame_type = av.VideoFrame
        self.count = 0

    def add(self, pixels: np.ndarray) -> None:
        frame = self.frame_type.from_ndarray(pixels, format="rgb24")
        frame.pts = self.count
        self.count += 1
        self.container.mux(self.stream.encode(frame))
        self._restore_scheduling()

    def close(self) -> None:
        self.container.mux(self.stream.encode())
        self.container.close()
        self._restore_scheduling()

    def _restore_scheduling(self) -> None:
        policy, param = self.scheduling
        if (os.sched_getscheduler(0), os.sched_getparam(0)) != (policy, param):
            os.sched_setscheduler(0, policy, param)


def _video_frames(path: Path) -> Iterator[tuple[float, np.ndarray]]:
    """(seconds, HxWx3 RGB) of every frame of ``path``, in order."""
    av = _av()
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        for frame in container.decode(stream):
            yield float(frame.pts * stream.time_base), frame.to_ndarray(format="rgb24")


def _float32_decimal(value: float) -> float:
    """The shortest decimal that a float32 holds: 0.3 comes back as 0.3, not 0.30000001."""
    return float(np.format_float_positional(np.float32(value), unique=True))


def _read_tables(root: Path, pattern: str) -> pa.Table:
    paths = sorted(root.glob(pattern))
    if not paths:
        raise DatasetError(f"{root} has no {pattern}; is it a LeRobotDataset v3.0?")
    return pa.concat_tables([pq.read_table(path) for path in paths], promote_options="default")


def _pick_camera(features: dict[str, Any], camera: str | None, root: Path) -> str:
    cameras = sorted(key for key, ft in features.items() if ft["dtype"] in ("image", "video"))
    if camera is not None:
        if camera not in cameras:
            raise DatasetError(f"{root} has no camera {camera!r}; its cameras: {cameras}")
        return camera
    if len(cameras) != 1:
        raise DatasetError(
            f"{root} has {len(cameras)} cameras {cameras}; pass camera= (--camera) with one"
        )
    return cameras[0]


def _action_columns(features: dict[str, Any], root: Path) -> tuple[int, int, int | None]:
    """Indices of x.vel, theta.vel and (if present) y.vel in the action vector."""
    action = features.get("action")
    names: Any = (action or {}).get("names") or []
    if isinstance(names, dict):  # older datasets group the names: {"motors": [...]}
        names = [name for group in names.values() for name in group]
    names = list(names)
    missing = [name for name in ACTION_NAMES if name not in names]
    if action is None or missing:
        raise DatasetError(
            f"{root}: the action {names or '(none)'} lacks {missing or list(ACTION_NAMES)}; "
            "import-lerobot takes a mobile base whose action has x.vel (m/s) and theta.vel "
            "(deg/s), as LeKiwi records them"
        )
    sideways = names.index(SIDEWAYS) if SIDEWAYS in names else None
    return names.index(ACTION_NAMES[0]), names.index(ACTION_NAMES[1]), sideways


def _episode_sides(splits: dict[str, str]) -> dict[int, str]:
    """Episode index -> "train"|"val", only when the dataset names both sides."""
    sides: dict[int, str] = {}
    for name, span in splits.items():
        side = SPLIT_NAMES.get(name)
        if side is None:
            continue
        lo, hi = (int(part) for part in span.split(":"))
        sides |= dict.fromkeys(range(lo, hi), side)
    return sides if set(sides.values()) == {"train", "val"} else {}


def _load_image(cell: dict[str, Any], root: Path, where: str) -> np.ndarray:
    data = cell.get("bytes")
    source: Any = io.BytesIO(data) if data else root / str(cell.get("path"))
    try:
        with Image.open(source) as image:
            return np.asarray(image.convert("RGB"))
    except (OSError, SyntaxError, ValueError) as error:
        raise DatasetError(f"{where}: the image does not decode ({error})") from None


class _VideoCursor:
    """Frames of a camera's video files, read forward once: episodes ask in file order."""

    def __init__(self, root: Path, info: dict[str, Any], camera: str) -> None:
        self.root, self.template, self.camera = root, info["video_path"], camera
        self.half_frame_s = 0.5 / int(info["fps"])
        self.path: Path | None = None
        self.frames: Iterator[tuple[float, np.ndarray]] = iter(())
        self.current: tuple[float, np.ndarray] | None = None

    def frame_at(self, episode: Any, timestamp_s: float, where: str) -> np.ndarray:
        chunk = int(episode.chunk_index)
        file = int(episode.file_index)
        path = self.root / self.template.format(
            video_key=self.camera, chunk_index=chunk, file_index=file
        )
        if path != self.path:
            self.path, self.frames, self.current = path, _video_frames(path), None
        wanted_s = float(episode.from_timestamp) + timestamp_s
        while self.current is None or self.current[0] < wanted_s - self.half_frame_s:
            self.current = next(self.frames, None)
            if self.current is None:
                raise DatasetError(f"{where}: {path} ends before {wanted_s:.3f} s")
        if abs(self.current[0] - wanted_s) > self.half_frame_s:
            raise DatasetError(f"{where}: {path} has no frame at {wanted_s:.3f} s")
        return self.current[1]


def import_lerobot(source: Path, out: Path, *, camera: str | None = None) -> LeRobotImport:
    """Write each episode of the LeRobotDataset v3.0 at ``source`` as an episode of ``out``.

    ``camera`` picks the camera feature when there are several (e.g.
    ``observation.images.front``). Raises DatasetError, before writing anything, for a
    dataset that is not v3.0, has no single camera, or whose action is not a differential
    drive's; a frame that does not decode stops the import with its episode and frame named,
    keeping the episodes before it and no partial one.
    """
    source, out = Path(source), Path(out)
    try:
        info = json.loads((source / "meta" / "info.json").read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise DatasetError(f"{source}/meta/info.json is unreadable ({error})") from None
    if info.get("codebase_version") != CODEBASE_VERSION:
        raise DatasetError(
            f"{source} is LeRobotDataset {info.get('codebase_version')}, not {CODEBASE_VERSION}; "
            "convert it with lerobot's convert_dataset_v21_to_v30 first"
        )
    features = info["features"]
    camera = _pick_camera(features, camera, source)
    linear_at, angular_at, sideways_at = _action_columns(features, source)
    tasks = pd.read_parquet(source / TASKS_PATH)
    task_names = (
        {
            int(index): str(task)
            for index, task in zip(tasks["task_index"], tasks["task"], strict=True)
        }
        if "task" in tasks.columns
        else {int(index): str(task) for task, index in tasks["task_index"].items()}
    )
    is_video = features[camera]["dtype"] == "video"
    episodes = _read_tables(source, "meta/episodes/*/*.parquet").to_pandas()
    if is_video:
        prefix = f"videos/{camera}/"
        episodes = episodes.rename(
            columns={
                f"{prefix}{key}": key for key in ("chunk_index", "file_index", "from_timestamp")
            }
        ).sort_values(["chunk_index", "file_index", "from_timestamp"], kind="stable")
    else:
        episodes = episodes.sort_values("episode_index", kind="stable")
    data = _read_tables(source, "data/*/*.parquet")
    has_stamps = all(name in data.column_names for name in STAMPS)
    columns = ["episode_index", "frame_index", "timestamp", "action", "task_index"]
    columns += (list(STAMPS) if has_stamps else []) + ([] if is_video else [camera])
    frames = data.select(columns).to_pandas()
    frames = frames.sort_values(["episode_index", "frame_index"], kind="stable")
    actions = np.stack(frames["action"].to_numpy()) if len(frames) else np.zeros((0, 2))
    if sideways_at is not None and np.abs(actions[:, sideways_at]).max(initial=0.0) > 1e-6:
        raise DatasetError(
            f"{source}: y.vel (sideways motion) is non-zero; the action language describes a "
            "differential drive, forward and turning only"
        )
    sides = _episode_sides(info.get("splits") or {})
    video = _VideoCursor(source, info, camera) if is_video else None
    written: list[Path] = []
    for episode in episodes.itertuples(index=False):
        index = int(episode.episode_index)
        rows = frames[frames["episode_index"] == index]
        task_indices = set(rows["task_index"].astype(int))
        if len(task_indices) > 1:
            raise DatasetError(
                f"{source}: episode {index} has {len(task_indices)} tasks; an episode of this "
                "project follows one instruction"
            )
        meta: dict[str, Any] = {
            "source": "lerobot",
            "instruction": task_names[task_indices.pop()] if task_indices else "",
            "lerobot_dataset": str(source.resolve()),
            "lerobot_episode": index,
        }
        if index in sides:
            meta["split"] = sides[index]
        with staged_episode_dir(out) as (staging, final), EpisodeRecorder(staging, meta) as rec:
            commands: dict[int, tuple[float, float]] = {}
            for row in rows.itertuples(index=False):
                where = f"{source} episode {index} frame {row.frame_index}"
                stamp_ns = (
                    int(row.stamp_ns)
                    if has_stamps
                    else round(_float32_decimal(row.timestamp) * 1e9)
                )
                if video is not None:
                    pixels = video.frame_at(episode, float(row.timestamp), where)
                else:
                    pixels = _load_image(row[-1], source, where)
                rec.add_frame(pixels, stamp_ns)
                linear = _float32_decimal(row.action[linear_at])
                angular = _float32_decimal(math.radians(float(row.action[angular_at])))
                commands[int(row.command_stamp_ns) if has_stamps else stamp_ns] = linear, angular
            for stamp_ns, (linear, angular) in sorted(commands.items()):
                rec.add_command(linear, angular, stamp_ns)
        written.append(final)
    return LeRobotImport(tuple(written), len(frames), bool(sides))
