"""Algorithm 1 step 1: record one teleoperation episode to disk, crash-safely and incrementally.

Every frame is encoded to a temporary name and ``os.replace``'d into place before its line is
appended (and flushed) to ``frames.jsonl``, so a process killed at any instant leaves every
listed frame whole and at most one unlisted PNG or temp file behind. Lines reach the kernel on
each flush, which survives a crashed process; ``close`` also fsyncs, for power loss.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Self

import numpy as np
import pandas as pd
from PIL import Image

FORMAT_VERSION = 1
PNG_COMPRESS_LEVEL = 1
"""zlib level 1: PNGs ~1.5x larger than level 6 but several times faster to write."""
SOURCES = ("sim", "ros", "rosbag")
REQUIRED_META = ("source", "instruction")


def frame_file(index: int) -> str:
    """Path of frame ``index`` relative to its episode directory."""
    return f"frames/{index:06d}.png"


def next_episode_dir(root: Path) -> Path:
    """``root/episodes/episode_NNNNNN`` numbered one past the highest existing episode."""
    numbers = [
        int(path.name.removeprefix("episode_"))
        for path in (Path(root) / "episodes").glob("episode_*")
        if path.name.removeprefix("episode_").isdigit()
    ]
    return Path(root) / "episodes" / f"episode_{max(numbers, default=-1) + 1:06d}"


def write_json_atomic(path: Path, payload: dict[str, Any]) -> None:
    """Write JSON to a temp file and rename it over ``path``: readers see old or new, never half."""
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w") as file:
        json.dump(payload, file, indent=2, sort_keys=True)
        file.write("\n")
        file.flush()
        os.fsync(file.fileno())
    os.replace(tmp, path)


def _check_stamp(stamp_ns: int) -> int:
    if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, int | np.integer):
        raise TypeError(f"stamp_ns must be an int of nanoseconds, got {type(stamp_ns).__name__}")
    if stamp_ns < 0:
        raise ValueError(f"stamp_ns must be >= 0, got {stamp_ns}")
    return int(stamp_ns)


class EpisodeRecorder:
    """Writes ``meta.json``, ``frames/``, ``frames.jsonl`` and ``commands.jsonl`` of one episode.

    Use as a context manager; leaving the block by an exception keeps ``complete=false`` in
    ``meta.json`` so that prepare reports the episode as incomplete instead of trusting it.
    """

    def __init__(self, episode_dir: Path, meta: dict[str, Any]) -> None:
        missing = [key for key in REQUIRED_META if key not in meta]
        if missing:
            raise ValueError(f"episode meta lacks {missing}; pass e.g. source='sim', instruction=")
        if meta["source"] not in SOURCES:
            raise ValueError(f"meta source {meta['source']!r} is not one of {SOURCES}")
        self.episode_dir = Path(episode_dir)
        if (self.episode_dir / "meta.json").exists():
            raise FileExistsError(
                f"{self.episode_dir} already holds an episode; record into a new directory"
            )
        (self.episode_dir / "frames").mkdir(parents=True, exist_ok=True)
        self.meta = {**meta, "format_version": FORMAT_VERSION, "complete": False}
        write_json_atomic(self.episode_dir / "meta.json", self.meta)
        self.frames: list[dict[str, Any]] = []
        self.commands: list[dict[str, Any]] = []
        self._frames_log: IO[str] = (self.episode_dir / "frames.jsonl").open("a")
        self._commands_log: IO[str] = (self.episode_dir / "commands.jsonl").open("a")
        self.closed = False

    def add_frame(self, image: np.ndarray, stamp_ns: int) -> None:
        """Store an HxWx3 uint8 RGB frame taken at ``stamp_ns`` (int nanoseconds)."""
        if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
            kind = image.dtype if isinstance(image, np.ndarray) else type(image).__name__
            raise TypeError(f"frame must be a uint8 numpy array, got {kind}; convert with .astype")
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"frame must be HxWx3 RGB, got shape {image.shape}")
        stamp_ns = _check_stamp(stamp_ns)
        self._check_open()
        index = len(self.frames)
        file = frame_file(index)
        final = self.episode_dir / file
        tmp = final.with_name(f".{final.name}.tmp")
        Image.fromarray(image).save(tmp, format="PNG", compress_level=PNG_COMPRESS_LEVEL)
        os.replace(tmp, final)
        row = {"index": index, "file": file, "stamp_ns": stamp_ns}
        self._frames_log.write(json.dumps(row) + "\n")
        self._frames_log.flush()
        self.frames.append(row)

    def add_command(self, linear: float, angular: float, stamp_ns: int) -> None:
        """Log a teleop command: ``linear`` m/s along +x, ``angular`` rad/s about +z (REP 103).

        Call it at the teleop rate (e.g. 10 Hz), not only on change: labelling treats a command
        as in effect for at most ``PrepareConfig.command_timeout_ms``, like a cmd_vel watchdog.
        """
        for name, value in (("linear", linear), ("angular", angular)):
            if not math.isfinite(value):
                raise ValueError(f"command {name} must be finite, got {value!r}")
        stamp_ns = _check_stamp(stamp_ns)
        self._check_open()
        row = {"stamp_ns": stamp_ns, "linear": float(linear), "angular": float(angular)}
        self._commands_log.write(json.dumps(row) + "\n")
        self._commands_log.flush()
        self.commands.append(row)

    def close(self, **final_meta: Any) -> None:
        """Write ``index.parquet`` and ``commands.parquet``, then mark ``meta.json`` complete."""
        self._check_open()
        self._close_logs()
        frames = pd.DataFrame(self.frames, columns=["index", "file", "stamp_ns"])
        commands = pd.DataFrame(self.commands, columns=["stamp_ns", "linear", "angular"])
        frames.astype({"index": "int64", "stamp_ns": "int64"}).to_parquet(
            self.episode_dir / "index.parquet", index=False
        )
        commands.astype(
            {"stamp_ns": "int64", "linear": "float64", "angular": "float64"}
        ).to_parquet(self.episode_dir / "commands.parquet", index=False)
        stamps = [row["stamp_ns"] for row in self.frames]
        self.meta = {
            **self.meta,
            **final_meta,
            "complete": True,
            "num_frames": len(self.frames),
            "num_commands": len(self.commands),
            "duration_s": (max(stamps) - min(stamps)) / 1e9 if stamps else 0.0,
        }
        write_json_atomic(self.episode_dir / "meta.json", self.meta)

    def _close_logs(self) -> None:
        for log in (self._frames_log, self._commands_log):
            log.flush()
            os.fsync(log.fileno())
            log.close()
        self.closed = True

    def _check_open(self) -> None:
        if self.closed:
            raise RuntimeError(f"recorder for {self.episode_dir} is closed; start a new episode")

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if self.closed:
            return
        if exc_type is None:
            self.close()
        else:
            self._close_logs()
