from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from litevla.data.prepare import DatasetError, PrepareConfig, prepare_dataset
from litevla.data.recorder import EpisodeRecorder

NATIVE = PrepareConfig(frame_shape=(48, 64))
"""The fixture's frame size, so nothing is resized."""


def problems_by_file(report: object) -> dict[str, list[str]]:
    found: dict[str, list[str]] = {}
    for problem in report.problems:  # type: ignore[attr-defined]
        found.setdefault(problem.file, []).append(problem.message)
    return found


def test_clean_dataset_writes_samples_labels_and_manifest(record_episode) -> None:
    for number in range(7):
        root = record_episode(number).parents[1]
    report = prepare_dataset(root, NATIVE)
    assert report.problems == ()
    assert (report.episodes, report.sync.frames, report.sync.matched, report.sync.unmatched) == (
        7,
        70,
        70,
        0,
    )
    assert report.split_episodes == {"train": 6, "val": 1}
    assert report.split_samples == {"train": 60, "val": 10}
    assert "70 samples from 70 frames in 7/7 episodes" in report.summary()

    samples = pd.read_parquet(root / "samples.parquet")
    assert len(samples) == 70
    assert (samples.groupby("episode")["split"].nunique() == 1).all()
    assert set(samples["action"]) == {"forward_0.2_0.5s"}  # every run cut to the 0.5 s chunk
    first = samples.iloc[0]
    assert first["image"] == "episodes/episode_000000/frames/000000.png"
    assert first["instruction"] == "reach the cube"
    assert first["action"] == "forward_0.2_0.5s"  # 10 commands at 10 Hz, a 1 s run

    label = json.loads((root / "episodes/episode_000000/labels/000000.json").read_text())
    assert label == {
        "image": "episodes/episode_000000/frames/000000.png",
        "timestamp": 1.005,
        "stamp_ns": 1_005_000_000,
        "linear": 0.2,
        "angular": 0.0,
        "action": "forward_0.2_0.5s",
        "command_stamp_ns": 1_000_000_000,
    }

    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest["split"]["seed"] == 0 and manifest["split"]["val_fraction"] == 0.15
    assert sorted(manifest["split"]["train"] + manifest["split"]["val"]) == sorted(
        samples["episode"].unique()
    )
    assert manifest["preprocess"]["frame_shape"] == [48, 64]
    assert "image processor" in manifest["preprocess"]["normalised_by"]
    assert "mean" not in manifest["config"] and "std" not in manifest["config"]
    digest = hashlib.sha256((root / "samples.parquet").read_bytes()).hexdigest()
    assert manifest["samples_sha256"] == digest

    prepare_dataset(root, NATIVE)
    assert json.loads((root / "manifest.json").read_text())["samples_sha256"] == digest


def test_other_sizes_get_resized_copies(record_episode) -> None:
    root = record_episode(0, size=(48, 64)).parents[1]
    report = prepare_dataset(root, PrepareConfig(frame_shape=(24, 32)))
    assert report.resized == 10
    samples = pd.read_parquet(root / "samples.parquet")
    assert samples.loc[0, "image"] == "episodes/episode_000000/frames_24x32/000000.png"
    assert samples.loc[0, "source_image"] == "episodes/episode_000000/frames/000000.png"
    with Image.open(root / samples.loc[0, "image"]) as image:
        assert image.size == (32, 24)


def test_bad_input_is_reported_by_file_and_strict_raises(record_episode, tmp_path: Path) -> None:
    root = record_episode(0).parents[1]  # clean
    corrupt = record_episode(1)
    (corrupt / "frames/000003.png").write_bytes(b"not a png at all")
    truncated = record_episode(2)
    png = truncated / "frames/000004.png"
    png.write_bytes(png.read_bytes()[:200])
    crashed = record_episode(3, close=False)
    with (crashed / "frames.jsonl").open("a") as log:
        log.write('{"index": 10, "file": "frames/0000')  # torn last line
    record_episode(4, [(0.2, 0.0)] * 5 + [(1.5, 0.0)] * 5)
    empty = root / "episodes/episode_000005"
    EpisodeRecorder(empty, {"source": "sim", "instruction": "x"}).close()

    with pytest.raises(DatasetError) as raised:
        prepare_dataset(root, NATIVE, strict=True)
    message = str(raised.value)
    for name in ("000003.png", "000004.png", "frames.jsonl", "episode_000005", "meta.json"):
        assert name in message
    assert "without --strict" in message
    assert not (root / "samples.parquet").exists()

    report = prepare_dataset(root, NATIVE)
    found = problems_by_file(report)
    assert "is not an image" in found["episodes/episode_000001/frames/000003.png"][0]
    assert "is truncated (200 bytes)" in found["episodes/episode_000002/frames/000004.png"][0]
    assert "1 malformed line(s)" in found["episodes/episode_000003/frames.jsonl"][0]
    assert "line 11: not JSON" in found["episodes/episode_000003/frames.jsonl"][0]
    assert "complete=false" in found["episodes/episode_000003/meta.json"][0]
    assert (
        "5 command(s) beyond the safety limits"
        in found["episodes/episode_000004/commands.jsonl"][0]
    )
    assert "empty episode" in found["episodes/episode_000005"][0]
    assert report.episodes == 6 and report.usable_episodes == 5
    assert report.sync.matched == 10 + 9 + 9 + 10 + 5
    assert report.sync.invalid == 5
    samples = pd.read_parquet(root / "samples.parquet")
    assert "episodes/episode_000001/frames/000003.png" not in set(samples["image"])
    manifest = json.loads((root / "manifest.json").read_text())
    assert len(manifest["problems"]) == len(report.problems)
    assert manifest["episodes"]["episode_000003"]["complete"] is False


def test_duplicate_and_backward_stamps_are_reported(tmp_path: Path) -> None:
    episode = tmp_path / "episodes" / "episode_000000"
    image = np.zeros((8, 8, 3), dtype=np.uint8)
    with EpisodeRecorder(episode, {"source": "ros", "instruction": "x"}) as recorder:
        for stamp_ms in (0, 100, 100, 300, 200, 500):
            recorder.add_frame(image, stamp_ms * 1_000_000)
            recorder.add_command(0.0, 0.5, stamp_ms * 1_000_000)
    report = prepare_dataset(tmp_path, PrepareConfig(frame_shape=(8, 8)))
    frames_problems = problems_by_file(report)["episodes/episode_000000/frames.jsonl"]
    assert any("1 frame stamp(s) go backwards (at 0-based rows 4)" in p for p in frames_problems)
    assert any("1 duplicate frame stamp(s) (at 0-based rows 2)" in p for p in frames_problems)
    assert any(
        "command stamp(s) go backwards" in p
        for p in problems_by_file(report)["episodes/episode_000000/commands.jsonl"]
    )
    assert report.sync.duplicate_frame_stamps == 1
    assert report.sync.matched == 6
    stamps = pd.read_parquet(tmp_path / "samples.parquet")["stamp_ns"]
    assert stamps.is_monotonic_increasing


def test_unlisted_frame_and_missing_index_are_reported(record_episode) -> None:
    episode = record_episode(0)
    root = episode.parents[1]
    (episode / "index.parquet").unlink()
    Image.new("RGB", (64, 48)).save(episode / "frames/000099.png")
    report = prepare_dataset(root, NATIVE)
    found = problems_by_file(report)
    assert "rebuilt from the jsonl logs" in found["episodes/episode_000000/index.parquet"][0]
    assert "frames/000099.png" in found["episodes/episode_000000/frames"][0]
    assert report.sync.matched == 10


def test_no_episodes_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="no episode_"):
        prepare_dataset(tmp_path)


@pytest.mark.parametrize(
    "bad",
    [
        {"tolerance_ms": 0.0},
        {"command_timeout_ms": -1.0},
        {"frame_shape": (224,)},
        {"lookahead_s": -0.5},
        {"lookahead_s": float("nan")},
    ],
)
def test_config_rejects_nonsense(bad: dict[str, object]) -> None:
    with pytest.raises(ValueError, match="PrepareConfig"):
        PrepareConfig(**bad)  # type: ignore[arg-type]


def test_a_teleop_command_just_beyond_the_limit_is_reported_not_rounded_into_it(
    record_episode,
) -> None:
    # 0.32 m/s rounds to 0.3, the limit: the frames it commands stay unlabelled and reported.
    root = record_episode(0, [(0.2, 0.0)] * 6 + [(0.32, 0.0)] * 4).parents[1]
    report = prepare_dataset(root, NATIVE)
    [problem] = problems_by_file(report)["episodes/episode_000000/commands.jsonl"]
    assert "4 command(s) beyond the safety limits" in problem and "linear=0.32" in problem
    assert (report.sync.matched, report.sync.invalid) == (6, 4)
    samples = pd.read_parquet(root / "samples.parquet")
    assert set(samples["action"]) == {"forward_0.2_0.5s"}
    with pytest.raises(DatasetError, match="beyond the safety limits"):
        prepare_dataset(root, NATIVE, strict=True)
