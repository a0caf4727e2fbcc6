"""Synthetic episodes for the data-pipeline tests: tiny frames, known stamps and commands."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

from litevla.data.recorder import EpisodeRecorder

PERIOD_NS = 100_000_000
"""Frames and commands at 10 Hz."""

RecordEpisode = Callable[..., Path]


@pytest.fixture
def record_episode(tmp_path: Path) -> RecordEpisode:
    """Record ``episodes/episode_NNNNNN`` under ``tmp_path / "ds"`` and return its directory.

    ``commands`` are (linear, angular) pairs, one per 10 Hz tick; a frame follows each command
    by ``frame_offset_ns``. The dataset root is the directory two levels up.
    """

    def record(
        number: int,
        commands: Sequence[tuple[float, float]] = ((0.2, 0.0),) * 10,
        *,
        size: tuple[int, int] = (48, 64),
        frame_offset_ns: int = 5_000_000,
        close: bool = True,
    ) -> Path:
        episode_dir = tmp_path / "ds" / "episodes" / f"episode_{number:06d}"
        rng = np.random.default_rng(number)
        recorder = EpisodeRecorder(
            episode_dir, {"source": "sim", "instruction": "reach the cube", "seed": number}
        )
        for tick, (linear, angular) in enumerate(commands):
            stamp = 1_000_000_000 + tick * PERIOD_NS
            recorder.add_command(linear, angular, stamp)
            image = rng.integers(0, 256, (*size, 3), dtype=np.uint8)
            recorder.add_frame(image, stamp + frame_offset_ns)
        if close:
            recorder.close(arena="default")
        return episode_dir

    return record
