"""Algorithm 1 step 1: record one teleoperation episode to disk, crash-safely and incrementally.

What survives what:

- A crashed or killed process: every frame is encoded to a temporary name and ``os.replace``'d
  into place before its line is appended (and flushed) to ``frames.jsonl``, so every listed
  frame is whole and at most one unlisted PNG or temp file is left behind; ``meta.json`` keeps
  ``complete=false`` and prepare reads the logs.
- Power loss or a kernel crash *during* recording: not safe. Frames and log lines are in the
  page cache until the kernel writes them back (seconds), so the last frames may be lost or
  listed but empty; prepare reports such a frame as truncated and skips it. An fsync per
  frame would bound this loss but costs a disk flush every frame.
- Power loss *after* ``close`` returned: safe. ``close`` fsyncs every frame, both logs, both
  parquet indexes and their directories before it marks ``meta.json`` complete (itself
  fsynced), so an episode that says ``complete=true`` has all its data on disk.
- A full disk (or another write error): :class:`RecordingError` names the episode and what
  could not be written; the episode stays ``complete=false`` and readable with the frames
  listed before the failure, and the recorder refuses further writes.
"""

from __future__ import annotations

import errno
import json
import math
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Self

import numpy as np
import pandas as pd
from PIL import Image

FORMAT_VERSION = 1
PNG_COMPRESS_LEVEL = 1
"""zlib level 1: PNGs ~1.5x larger than level 6 but several times faster to write."""
SOURCES = ("sim", "ros", "rosbag", "lerobot")
REQUIRED_META = ("source", "instruction")
STAGING_PREFIX = ".staging-"
"""An import records into ``episodes/.staging-episode_NNNNNN``; prepare only reads ``episode_*``."""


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


class RecordingError(OSError):
    """A write of an episode failed (a full disk, an I/O error); the message names the episode."""


def fsync_dir(path: Path) -> None:
    """Flush a directory's entries (renames, new files) to disk."""
    descriptor = os.open(path, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def fsync_file(path: Path) -> None:
    with path.open("rb") as file:
        os.fsync(file.fileno())


@contextmanager
def staged_episode_dir(root: Path) -> Iterator[tuple[Path, Path]]:
    """``(staging, final)`` for recording the next episode of dataset ``root`` in one piece.

    Record into ``staging``; when the block ends normally it is renamed to ``final``
    (``episode_NNNNNN``), and when it raises it is removed, so an import that fails or is
    killed leaves no partial episode for prepare (a killed one leaves the staging folder,
    which the next import of that number replaces).
    """
    final = next_episode_dir(root)
    staging = final.with_name(STAGING_PREFIX + final.name)
    shutil.rmtree(staging, ignore_errors=True)
    try:
        yield staging, final
    except OSError as error:  # a full disk: say so, and that nothing is left half-written
        shutil.rmtree(staging, ignore_errors=True)
        cause = "the disk is full" if error.errno == errno.ENOSPC else str(error)
        raise RecordingError(
            error.errno,
            f"importing {final} failed: {cause}; the partial episode was removed, so nothing "
            "was written: free space and import again",
        ) from error
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    os.replace(staging, final)
    fsync_dir(final.parent)


def write_json_atomic(path: Path, payload: dict[str, Any]) -> None:
    """Write JSON to a temp file and rename it over ``path``: readers see old or new, never half.

    The file and the rename are fsynced, so after a power loss ``path`` is old or new too.
    """
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w") as file:
        json.dump(payload, file, indent=2, sort_keys=True)
        file.write("\n")
        file.flush()
        os.fsync(file.fileno())
    os.replace(tmp, path)
    fsync_dir(path.parent)


def write_parquet_atomic(table: pd.DataFrame, path: Path) -> None:
    """``table`` to ``path`` through a temp file, fsynced before and after the rename."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        table.to_parquet(tmp, index=False)
        fsync_file(tmp)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)
    fsync_dir(path.parent)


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
        self.failed = False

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
        row = {"index": index, "file": file, "stamp_ns": stamp_ns}
        try:
            Image.fromarray(image).save(tmp, format="PNG", compress_level=PNG_COMPRESS_LEVEL)
            os.replace(tmp, final)
            self._append(self._frames_log, row)
        except OSError as error:
            tmp.unlink(missing_ok=True)
            final.unlink(missing_ok=True)  # not listed yet: an unlisted PNG would only confuse
            raise self._failed(f"frame {index} ({file})", error) from error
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
        try:
            self._append(self._commands_log, row)
        except OSError as error:
            raise self._failed(f"command {len(self.commands)}", error) from error
        self.commands.append(row)

    def close(self, **final_meta: Any) -> None:
        """Make frames, logs and indexes durable, then mark ``meta.json`` complete."""
        self._check_open()
        try:
            self._close_logs()
            for row in self.frames:
                fsync_file(self.episode_dir / row["file"])
            fsync_dir(self.episode_dir / "frames")
            frames = pd.DataFrame(self.frames, columns=["index", "file", "stamp_ns"])
            commands = pd.DataFrame(self.commands, columns=["stamp_ns", "linear", "angular"])
            write_parquet_atomic(
                frames.astype({"index": "int64", "stamp_ns": "int64"}),
                self.episode_dir / "index.parquet",
            )
            write_parquet_atomic(
                commands.astype({"stamp_ns": "int64", "linear": "float64", "angular": "float64"}),
                self.episode_dir / "commands.parquet",
            )
        except OSError as error:
            raise self._failed("the indexes at close", error) from error
        stamps = [row["stamp_ns"] for row in self.frames]
        self.meta = {
            **self.meta,
            **final_meta,
            "complete": True,
            "num_frames": len(self.frames),
            "num_commands": len(self.commands),
            "duration_s": (max(stamps) - min(stamps)) / 1e9 if stamps else 0.0,
        }
        try:
            write_json_atomic(self.episode_dir / "meta.json", self.meta)
        except OSError as error:
            raise self._failed("meta.json at close", error) from error

    @staticmethod
    def _append(log: IO[str], row: dict[str, Any]) -> None:
        log.write(json.dumps(row) + "\n")
        log.flush()

    def _failed(self, what: str, error: OSError) -> RecordingError:
        """Stop recording after a failed write; the error to raise names episode and cause."""
        self.failed = True
        self._close_logs(quietly=True)
        cause = "the disk is full" if error.errno == errno.ENOSPC else str(error)
        return RecordingError(
            error.errno,
            f"recording {self.episode_dir} failed writing {what}: {cause}. The episode keeps "
            f"{len(self.frames)} frames and {len(self.commands)} commands, complete=false "
            "(prepare reads it from its logs); free space and record a new episode",
        )

    def _close_logs(self, quietly: bool = False) -> None:
        """Flush, fsync and close both logs; ``quietly`` after a failure ignores further errors
        (a full disk cannot take the buffered rest, and the first error is the one to report)."""
        self.closed = True
        for log in (self._frames_log, self._commands_log):
            if log.closed:
                continue
            try:
                log.flush()
                os.fsync(log.fileno())
            except OSError:
                if not quietly:
                    raise
            finally:
                try:
                    log.close()
                except OSError:
                    if not quietly:
                        raise

    def _check_open(self) -> None:
        if self.failed:
            raise RecordingError(
                errno.EIO, f"recording {self.episode_dir} failed earlier; start a new episode"
            )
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
            self._close_logs(quietly=True)  # the exception in flight is the one to report
