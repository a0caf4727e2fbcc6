"""LeRobotDataset v3.0 export and import: layout, values, the split and a round trip."""

from __future__ import annotations

import io
import json
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from PIL import Image

from litevla.cli import main
from litevla.data.lerobot import CAMERA, export_lerobot, import_lerobot
from litevla.data.prepare import DatasetError, PrepareConfig, prepare_dataset
from litevla.data.recorder import EpisodeRecorder

SIZE = (48, 64)
CONFIG = PrepareConfig(frame_shape=SIZE)
INSTRUCTIONS = ("reach the red cube", "drive to the door")
EPISODES = 6


def record_unseen_dataset(root: Path) -> int:
    """Episodes of random length, images and commands (stops, turns, reversing, commands at
    the limits); returns the number of frames recorded."""
    rng = np.random.default_rng(7)
    choices = [(0.3, 0.0), (-0.05, 0.0), (0.0, 1.0), (0.0, -1.0), (0.0, 0.0), (0.12, 0.02)]
    frames = 0
    for number in range(EPISODES):
        meta = {"source": "ros", "instruction": INSTRUCTIONS[number % 2], "seed": number}
        with EpisodeRecorder(root / "episodes" / f"episode_{number:06d}", meta) as recorder:
            stamp = 5_000_000_000 + number * 10**11
            for _ in range(int(rng.integers(6, 14))):
                linear, angular = choices[int(rng.integers(len(choices)))]
                linear += float(rng.normal(0, 0.004)) if abs(linear) < 0.3 and linear else 0.0
                recorder.add_command(linear, angular, stamp)
                image = rng.integers(0, 256, (*SIZE, 3), dtype=np.uint8)
                recorder.add_frame(image, stamp + int(rng.integers(1, 9)) * 1_000_000)
                stamp += 100_000_000 + int(rng.integers(-3, 4)) * 1_000_000
                frames += 1
    return frames


@pytest.fixture
def prepared(tmp_path: Path) -> tuple[Path, int]:
    root = tmp_path / "unseen"
    frames = record_unseen_dataset(root)
    prepare_dataset(root, CONFIG)
    return root, frames


def test_an_unseen_recording_exports_to_the_v3_layout_with_its_frames_episodes_and_actions(
    prepared: tuple[Path, int], tmp_path: Path
) -> None:
    root, recorded = prepared
    samples = pd.read_parquet(root / "samples.parquet")
    manifest = json.loads((root / "manifest.json").read_text())
    assert len(samples) == recorded  # every frame has a command within the tolerance
    out = tmp_path / "lerobot"
    export = export_lerobot(root, out)
    assert (export.episodes, export.frames, export.fps) == (EPISODES, recorded, 10)
    for name in ("info.json", "stats.json", "tasks.parquet", "episodes/chunk-000/file-000.parquet"):
        assert (out / "meta" / name).is_file()

    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 10
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (
        EPISODES,
        recorded,
        2,
    )
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["features"]["action"] == {
        "dtype": "float32",
        "shape": [2],
        "names": ["x.vel", "theta.vel"],
    }
    assert info["features"][CAMERA]["shape"] == [*SIZE, 3]
    train = len(manifest["split"]["train"])
    assert info["splits"] == {"train": f"0:{train}", "val": f"{train}:{EPISODES}"}

    data = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")
    assert data.schema.field("action").type == pa.list_(pa.float32(), 2)
    frames = data.to_pandas()
    assert frames["index"].tolist() == list(range(recorded))
    episodes = pq.read_table(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    episodes = episodes.to_pandas()
    assert episodes["length"].sum() == recorded
    order = manifest["split"]["train"] + manifest["split"]["val"]
    assert episodes["litevla/episode"].tolist() == order
    tasks = pd.read_parquet(out / "meta" / "tasks.parquet")
    task_of = {int(index): task for task, index in tasks["task_index"].items()}
    for episode in episodes.to_dict("records"):
        rows = frames.iloc[episode["dataset_from_index"] : episode["dataset_to_index"]]
        source = samples[samples["episode"] == episode["litevla/episode"]]
        source = source.sort_values("stamp_ns")
        assert (rows["episode_index"] == episode["episode_index"]).all()
        assert rows["frame_index"].tolist() == list(range(len(source)))
        assert np.allclose(rows["timestamp"], rows["frame_index"] / 10)
        assert rows[STAMP_COLUMN].tolist() == source["stamp_ns"].tolist()
        expected = np.stack([source["linear"], np.degrees(source["angular"])], axis=1)
        assert np.array_equal(np.stack(rows["action"]), expected.astype(np.float32))
        assert {task_of[i] for i in rows["task_index"]} == set(source["instruction"])
        assert list(episode["tasks"]) == [source["instruction"].iloc[0]]
        first = rows[CAMERA].iloc[0]["bytes"]
        with (
            Image.open(io.BytesIO(first)) as image,
            Image.open(root / source["image"].iloc[0]) as png,
        ):
            assert np.array_equal(np.asarray(image), np.asarray(png))

    stats = json.loads((out / "meta" / "stats.json").read_text())
    actions = np.stack(frames["action"]).astype(np.float64)
    assert np.allclose(stats["action"]["mean"], actions.mean(axis=0))
    assert stats["action"]["count"] == [recorded]
    assert np.array(stats[CAMERA]["mean"]).shape == (3, 1, 1)


STAMP_COLUMN = "stamp_ns"


def comparable(samples: pd.DataFrame) -> pd.DataFrame:
    """Samples by stamp, without the columns that name files and episodes."""
    return (
        samples.drop(columns=["episode", "image", "source_image"])
        .sort_values("stamp_ns")
        .reset_index(drop=True)
    )


def test_an_export_imports_back_to_the_same_samples_and_split(
    prepared: tuple[Path, int], tmp_path: Path
) -> None:
    root, recorded = prepared
    export_lerobot(root, tmp_path / "lerobot")
    back = tmp_path / "back"
    imported = import_lerobot(tmp_path / "lerobot", back)
    assert (len(imported.episode_dirs), imported.frames, imported.split_kept) == (
        EPISODES,
        recorded,
        True,
    )
    report = prepare_dataset(back, CONFIG)
    assert report.problems == ()
    before = pd.read_parquet(root / "samples.parquet")
    after = pd.read_parquet(back / "samples.parquet")
    assert len(after) == len(before) == recorded
    left, right = comparable(before), comparable(after)
    for column in ("linear", "angular"):
        assert np.allclose(left[column], right[column], rtol=1e-6, atol=1e-7)
        left, right = left.drop(columns=column), right.drop(columns=column)
    # Stamps, labels (verb, speed, duration), split and instruction are identical.
    pd.testing.assert_frame_equal(
        left.drop(columns="frame_index"), right.drop(columns="frame_index")
    )
    for old, new in zip(
        before.sort_values("stamp_ns")["image"], after.sort_values("stamp_ns")["image"], strict=True
    ):
        with Image.open(root / old) as a, Image.open(back / new) as b:
            assert np.array_equal(np.asarray(a), np.asarray(b))
    manifest = json.loads((back / "manifest.json").read_text())
    assert len(manifest["split"]["fixed_by_source"]) == EPISODES


def test_a_video_export_has_one_frame_per_row_and_imports_back_to_the_same_labels(
    prepared: tuple[Path, int], tmp_path: Path
) -> None:
    av = pytest.importorskip("av")
    root, recorded = prepared
    out = tmp_path / "lerobot"
    scheduling = os.sched_getscheduler(0), os.sched_getparam(0)
    export_lerobot(root, out, video=True)
    # SVT-AV1 run as root makes its caller SCHED_FIFO 99; the export must undo that
    assert (os.sched_getscheduler(0), os.sched_getparam(0)) == scheduling
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["features"][CAMERA]["dtype"] == "video"
    video = out / info["video_path"].format(video_key=CAMERA, chunk_index=0, file_index=0)
    with av.open(str(video)) as container:
        stamps = [float(frame.time) for frame in container.decode(video=0)]
    assert np.allclose(stamps, np.arange(recorded) / 10)
    assert CAMERA not in pq.read_schema(out / "data" / "chunk-000" / "file-000.parquet").names

    back = tmp_path / "back"
    import_lerobot(out, back)
    prepare_dataset(back, CONFIG)
    before = pd.read_parquet(root / "samples.parquet").sort_values("stamp_ns")
    after = pd.read_parquet(back / "samples.parquet").sort_values("stamp_ns")
    assert after["action"].tolist() == before["action"].tolist()
    with (
        Image.open(root / before["image"].iloc[3]) as a,
        Image.open(back / after["image"].iloc[3]) as b,
    ):
        error = np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float)).mean()
    assert error < 60  # lossy AV1 of random noise: close in level, not identical


def test_export_refuses_an_unprepared_dataset_and_a_non_empty_folder(
    prepared: tuple[Path, int], tmp_path: Path
) -> None:
    root, _ = prepared
    (tmp_path / "raw" / "episodes").mkdir(parents=True)
    with pytest.raises(DatasetError, match="run litevla data prepare"):
        export_lerobot(tmp_path / "raw", tmp_path / "out")
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "file").write_text("x")
    with pytest.raises(DatasetError, match="not empty"):
        export_lerobot(root, tmp_path / "taken")


def edit_info(root: Path, change: Callable[[dict], object]) -> None:
    path = root / "meta" / "info.json"
    info = json.loads(path.read_text())
    change(info)
    path.write_text(json.dumps(info))


def test_import_refuses_what_is_not_a_single_camera_differential_drive_v3_dataset(
    prepared: tuple[Path, int], tmp_path: Path
) -> None:
    root, _ = prepared
    out = tmp_path / "lerobot"
    export_lerobot(root, out)
    edit_info(out, lambda info: info.update(codebase_version="v2.1"))
    with pytest.raises(DatasetError, match=r"v2\.1, not v3\.0"):
        import_lerobot(out, tmp_path / "a")
    edit_info(out, lambda info: info.update(codebase_version="v3.0"))
    edit_info(out, lambda info: info["features"]["action"].update(names=["shoulder", "elbow"]))
    with pytest.raises(DatasetError, match="lacks"):
        import_lerobot(out, tmp_path / "b")
    grouped = {"names": {"motors": ["x.vel", "theta.vel"]}}  # as older datasets write them
    edit_info(out, lambda info: info["features"]["action"].update(grouped))
    assert len(import_lerobot(out, tmp_path / "grouped").episode_dirs) == EPISODES
    edit_info(
        out,
        lambda info: info["features"].update(
            {"observation.images.wrist": info["features"][CAMERA]}
        ),
    )
    with pytest.raises(DatasetError, match="2 cameras"):
        import_lerobot(out, tmp_path / "c")
    assert not (tmp_path / "a").exists() and not (tmp_path / "c").exists()
    imported = import_lerobot(out, tmp_path / "d", camera=CAMERA)
    assert len(imported.episode_dirs) == EPISODES


def test_a_lerobot_dataset_written_without_stamps_imports_at_its_frame_rate(
    prepared: tuple[Path, int], tmp_path: Path
) -> None:
    root, recorded = prepared
    out = tmp_path / "lerobot"
    export_lerobot(root, out)
    path = out / "data" / "chunk-000" / "file-000.parquet"
    table = pq.read_table(path)
    pq.write_table(table.drop_columns([STAMP_COLUMN, "command_stamp_ns"]), path)
    back = tmp_path / "back"
    imported = import_lerobot(out, back)
    frames = pd.read_parquet(imported.episode_dirs[0] / "index.parquet")
    assert np.diff(frames["stamp_ns"]).tolist() == [100_000_000] * (len(frames) - 1)
    assert prepare_dataset(back, CONFIG).sync.matched == recorded


def test_the_data_commands_export_and_import_lerobot(
    prepared: tuple[Path, int], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root, recorded = prepared
    out, back = tmp_path / "lerobot", tmp_path / "back"
    main(["data", "export-lerobot", str(root), "--out", str(out)])
    assert f"{EPISODES} episodes, {recorded} frames at 10 fps" in capsys.readouterr().out
    main(["data", "import-lerobot", str(out), "--out", str(back), "--camera", CAMERA])
    assert f"imported {EPISODES} episodes, {recorded} frames" in capsys.readouterr().out
    assert len(list((back / "episodes").glob("episode_*"))) == EPISODES


def test_a_video_export_refuses_an_odd_frame_shape_before_writing(tmp_path: Path) -> None:
    pytest.importorskip("av")
    root = tmp_path / "odd"
    for number in range(2):
        meta = {"source": "sim", "instruction": "go"}
        with EpisodeRecorder(root / "episodes" / f"episode_{number:06d}", meta) as recorder:
            for tick in range(3):
                recorder.add_command(0.1, 0.0, tick * 100_000_000)
                recorder.add_frame(np.zeros((45, 61, 3), dtype=np.uint8), tick * 100_000_000)
    prepare_dataset(root, PrepareConfig(frame_shape=(45, 61)))
    with pytest.raises(DatasetError, match="even width and height"):
        export_lerobot(root, tmp_path / "out", video=True)
    assert not (tmp_path / "out").exists() and not (tmp_path / "out.partial").exists()
