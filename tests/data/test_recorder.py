from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

import litevla
from litevla.data.prepare import PrepareConfig, prepare_dataset
from litevla.data.recorder import EpisodeRecorder, RecordingError, next_episode_dir

META = {"source": "sim", "instruction": "reach the cube"}

RECORD_FOREVER = """
import sys
from pathlib import Path
import numpy as np
from litevla.data.recorder import EpisodeRecorder

recorder = EpisodeRecorder(Path(sys.argv[1]), {"source": "sim", "instruction": "reach"})
rng = np.random.default_rng(0)
image = rng.integers(0, 256, (96, 128, 3), dtype=np.uint8)
stamp = 1_000_000_000
while True:
    recorder.add_command(0.2, 0.0, stamp)
    recorder.add_frame(image, stamp + 1_000_000)
    stamp += 100_000_000
"""


def test_round_trip(tmp_path: Path) -> None:
    episode = tmp_path / "episodes" / "episode_000000"
    image = np.arange(32 * 32 * 3, dtype=np.uint8).reshape(32, 32, 3)
    with EpisodeRecorder(episode, META) as recorder:
        recorder.add_frame(image, 10)
        recorder.add_command(0.1, -0.2, 12)
        assert json.loads((episode / "meta.json").read_text())["complete"] is False
    meta = json.loads((episode / "meta.json").read_text())
    assert meta["complete"] is True and meta["num_frames"] == 1 and meta["num_commands"] == 1
    assert np.array_equal(np.asarray(Image.open(episode / "frames/000000.png")), image)
    frames = pd.read_parquet(episode / "index.parquet")
    assert frames.to_dict("records") == [{"index": 0, "file": "frames/000000.png", "stamp_ns": 10}]
    commands = pd.read_parquet(episode / "commands.parquet")
    assert commands.to_dict("records") == [{"stamp_ns": 12, "linear": 0.1, "angular": -0.2}]
    assert next_episode_dir(tmp_path).name == "episode_000001"


def test_exception_leaves_episode_incomplete(tmp_path: Path) -> None:
    episode = tmp_path / "episode"
    with pytest.raises(KeyboardInterrupt), EpisodeRecorder(episode, META) as recorder:
        recorder.add_command(0.1, 0.0, 1)
        raise KeyboardInterrupt
    assert json.loads((episode / "meta.json").read_text())["complete"] is False
    assert not (episode / "index.parquet").exists()


@pytest.mark.parametrize(
    ("image", "error"),
    [
        (np.zeros((8, 8, 3), dtype=np.float32), TypeError),
        (np.zeros((8, 8), dtype=np.uint8), ValueError),
        (np.zeros((8, 8, 4), dtype=np.uint8), ValueError),
        ([[0]], TypeError),
    ],
)
def test_add_frame_validates(tmp_path: Path, image: object, error: type[Exception]) -> None:
    recorder = EpisodeRecorder(tmp_path / "episode", META)
    with pytest.raises(error, match="frame must be"):
        recorder.add_frame(image, 0)  # type: ignore[arg-type]


def test_add_command_rejects_non_finite_and_bad_stamps(tmp_path: Path) -> None:
    recorder = EpisodeRecorder(tmp_path / "episode", META)
    with pytest.raises(ValueError, match="linear must be finite"):
        recorder.add_command(float("nan"), 0.0, 0)
    with pytest.raises(ValueError, match="angular must be finite"):
        recorder.add_command(0.0, float("inf"), 0)
    with pytest.raises(TypeError, match="int of nanoseconds"):
        recorder.add_command(0.0, 0.0, 1.5)  # type: ignore[arg-type]
    assert (tmp_path / "episode" / "commands.jsonl").read_text() == ""


def test_refuses_meta_without_source_and_existing_episode(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="source"):
        EpisodeRecorder(tmp_path / "a", {"instruction": "x"})
    EpisodeRecorder(tmp_path / "b", META)
    with pytest.raises(FileExistsError, match="already holds an episode"):
        EpisodeRecorder(tmp_path / "b", META)


def test_sigkill_mid_episode_loses_at_most_one_frame(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    episode = root / "episodes" / "episode_000000"
    env = {**os.environ, "PYTHONPATH": str(Path(litevla.__file__).parents[1])}
    process = subprocess.Popen([sys.executable, "-c", RECORD_FOREVER, str(episode)], env=env)
    frames_log = episode / "frames.jsonl"
    try:
        deadline = time.monotonic() + 60
        while not (frames_log.exists() and frames_log.read_text().count("\n") >= 20):
            assert process.poll() is None, "recorder subprocess exited early"
            assert time.monotonic() < deadline, "recorder subprocess wrote no frames"
            time.sleep(0.01)
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    assert process.returncode == -signal.SIGKILL

    lines = frames_log.read_text().splitlines()
    complete_lines = [json.loads(line) for line in lines if line.endswith("}")]
    assert len(complete_lines) >= 20
    for row in complete_lines:
        with Image.open(episode / row["file"]) as image:
            image.load()
            assert image.size == (128, 96)
    listed = {row["file"] for row in complete_lines}
    on_disk = {f"frames/{path.name}" for path in (episode / "frames").iterdir()}
    assert len(on_disk - listed) <= 1

    report = prepare_dataset(root)
    assert report.sync.matched >= 20
    assert any(
        p.file == "episodes/episode_000000/meta.json" and "complete=false" in p.message
        for p in report.problems
    )
    samples = pd.read_parquet(root / "samples.parquet")
    assert set(samples["source_image"]) <= {f"episodes/episode_000000/{f}" for f in listed}


def disk_full(*args: object, **kwargs: object) -> None:
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def record_three_frames(root: Path) -> EpisodeRecorder:
    recorder = EpisodeRecorder(
        root / "episodes" / "episode_000000", {"source": "ros", "instruction": "go"}
    )
    for tick in range(3):
        recorder.add_command(0.2, 0.0, 1_000_000_000 + tick * 100_000_000)
        recorder.add_frame(
            np.full((8, 8, 3), tick, dtype=np.uint8), 1_000_000_000 + tick * 100_000_000
        )
    return recorder


def test_a_full_disk_mid_frame_names_the_episode_and_leaves_it_readable(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    recorder = record_three_frames(tmp_path / "ds")
    monkeypatch.setattr(Image.Image, "save", disk_full)
    with (
        pytest.raises(RecordingError, match=r"episode_000000 failed writing frame 3.*disk is full"),
        recorder,
    ):
        recorder.add_frame(np.zeros((8, 8, 3), dtype=np.uint8), 1_300_000_000)
    assert recorder.failed
    with pytest.raises(RecordingError, match="failed earlier"):
        recorder.add_command(0.2, 0.0, 1_400_000_000)
    monkeypatch.undo()
    episode = tmp_path / "ds" / "episodes" / "episode_000000"
    assert json.loads((episode / "meta.json").read_text())["complete"] is False
    assert sorted(path.name for path in (episode / "frames").iterdir()) == [
        "000000.png",
        "000001.png",
        "000002.png",
    ]
    report = prepare_dataset(tmp_path / "ds", PrepareConfig(frame_shape=(8, 8)))
    assert report.sync.matched == 3
    assert [problem.message.split(":")[0] for problem in report.problems] == ["complete=false"]


def test_a_full_disk_at_close_names_the_episode_and_leaves_it_incomplete_but_readable(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    recorder = record_three_frames(tmp_path / "ds")
    monkeypatch.setattr(pd.DataFrame, "to_parquet", disk_full)
    with pytest.raises(RecordingError, match=r"episode_000000 failed writing the indexes"):
        recorder.close()
    monkeypatch.undo()
    episode = tmp_path / "ds" / "episodes" / "episode_000000"
    assert json.loads((episode / "meta.json").read_text())["complete"] is False
    assert not list(episode.glob(".*.tmp")) and not (episode / "index.parquet").exists()
    assert prepare_dataset(tmp_path / "ds", PrepareConfig(frame_shape=(8, 8))).sync.matched == 3


def test_close_fsyncs_every_frame_log_and_index_before_marking_the_episode_complete(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    recorder = record_three_frames(tmp_path / "ds")
    synced: list[str] = []
    real_fsync = os.fsync

    def fsync(descriptor: int) -> None:
        target = Path(os.readlink(f"/proc/self/fd/{descriptor}"))
        complete = json.loads((recorder.episode_dir / "meta.json").read_text())["complete"]
        synced.append(f"{target.relative_to(recorder.episode_dir.parent)}:{complete}")
        real_fsync(descriptor)

    monkeypatch.setattr(os, "fsync", fsync)
    recorder.close()
    name = recorder.episode_dir.name
    before_complete = {entry.rsplit(":", 1)[0] for entry in synced if entry.endswith(":False")}
    expected = {f"{name}/frames/00000{i}.png" for i in range(3)} | {
        f"{name}/frames.jsonl",
        f"{name}/commands.jsonl",
        f"{name}/frames",
        f"{name}/.index.parquet.tmp",
        f"{name}/.commands.parquet.tmp",
        f"{name}/.meta.json.tmp",
    }
    assert expected <= before_complete
    assert synced[-1] == f"{name}:True"  # the rename of meta.json, last
