from __future__ import annotations

import errno
import io
import json
import os
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from litevla.cli import main
from litevla.data.bag import import_bag
from litevla.data.prepare import DatasetError, PrepareConfig, prepare_dataset
from litevla.data.recorder import STAGING_PREFIX, RecordingError

TYPES = get_typestore(Stores.LATEST)
T = TYPES.types
START_NS = 1_700_000_000_000_000_000
PERIOD_NS = 100_000_000
HEIGHT, WIDTH = 12, 16


def header(stamp_ns: int) -> object:
    stamp = T["builtin_interfaces/msg/Time"](
        sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000
    )
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id="camera")


def pixels(tick: int) -> np.ndarray:
    image = np.zeros((HEIGHT, WIDTH, 3), dtype=np.uint8)
    image[:, tick % WIDTH] = (255, 0, 0)  # a red column that moves right, so order shows
    return image


def image_msg(tick: int, stamp_ns: int, encoding: str) -> object:
    rgb = pixels(tick)
    if encoding == "png":
        buffer = io.BytesIO()
        Image.fromarray(rgb).save(buffer, format="PNG")
        data = np.frombuffer(buffer.getvalue(), dtype=np.uint8)
        return T["sensor_msgs/msg/CompressedImage"](header(stamp_ns), "png", data)
    channels = {"rgb8": rgb, "bgr8": rgb[..., ::-1], "mono8": rgb[..., :1]}[encoding]
    step = WIDTH * channels.shape[2] + 4  # padded rows, as some drivers send
    rows = np.zeros((HEIGHT, step), dtype=np.uint8)
    rows[:, : WIDTH * channels.shape[2]] = channels.reshape(HEIGHT, -1)
    return T["sensor_msgs/msg/Image"](
        header(stamp_ns), HEIGHT, WIDTH, encoding, 0, step, rows.reshape(-1)
    )


def twist_msg(stamped: bool, stamp_ns: int, linear: float, angular: float) -> object:
    vector = T["geometry_msgs/msg/Vector3"]
    twist = T["geometry_msgs/msg/Twist"](vector(linear, 0.0, 0.0), vector(0.0, 0.0, angular))
    return T["geometry_msgs/msg/TwistStamped"](header(stamp_ns), twist) if stamped else twist


def write_bag(
    path: Path,
    storage: StoragePlugin,
    image_type: str,
    encoding: str,
    cmd_type: str,
    extra_image_topic: bool = False,
    bad_tick: int | None = None,
    corrupt: Callable[[object], object] = lambda msg: msg,
    bad_payload: Callable[[bytes], bytes] = lambda raw: raw,
) -> None:
    """10 frames and commands at 10 Hz; header stamps lag the bag time by 20 ms.

    Frame ``bad_tick`` goes through ``corrupt`` (the message) and ``bad_payload`` (its CDR).
    """
    with Writer(path, version=9, storage_plugin=storage) as writer:
        images = writer.add_connection("/camera/image", image_type, typestore=TYPES)
        commands = writer.add_connection("/cmd_vel", cmd_type, typestore=TYPES)
        if extra_image_topic:
            writer.add_connection("/camera2/image", image_type, typestore=TYPES)
        for tick in range(10):
            bag_ns = START_NS + tick * PERIOD_NS
            linear, angular = (0.2, 0.0) if tick < 5 else (0.0, -0.5)
            command = twist_msg(cmd_type.endswith("Stamped"), bag_ns - 20_000_000, linear, angular)
            writer.write(commands, bag_ns, TYPES.serialize_cdr(command, cmd_type))
            frame = image_msg(tick, bag_ns + 10_000_000 - 20_000_000, encoding)
            if tick == bad_tick:
                frame = corrupt(frame)
            raw = TYPES.serialize_cdr(frame, image_type)
            if tick == bad_tick:
                raw = bad_payload(raw)
            writer.write(images, bag_ns + 10_000_000, raw)


@pytest.mark.parametrize(
    ("storage", "image_type", "encoding", "cmd_type"),
    [
        (StoragePlugin.SQLITE3, "sensor_msgs/msg/Image", "rgb8", "geometry_msgs/msg/Twist"),
        (StoragePlugin.MCAP, "sensor_msgs/msg/Image", "bgr8", "geometry_msgs/msg/TwistStamped"),
        (StoragePlugin.MCAP, "sensor_msgs/msg/CompressedImage", "png", "geometry_msgs/msg/Twist"),
        (StoragePlugin.SQLITE3, "sensor_msgs/msg/Image", "mono8", "geometry_msgs/msg/Twist"),
    ],
)
def test_import_and_prepare(
    tmp_path: Path, storage: StoragePlugin, image_type: str, encoding: str, cmd_type: str
) -> None:
    bag = tmp_path / "bag"
    write_bag(bag, storage, image_type, encoding, cmd_type)
    root = tmp_path / "ds"
    imported = import_bag(bag, root, instruction="follow the hallway")
    episode = imported.episode_dir
    assert episode == root / "episodes" / "episode_000000"
    assert (imported.frames, imported.commands, imported.skipped) == (10, 10, ())

    meta = json.loads((episode / "meta.json").read_text())
    assert meta["complete"] is True and meta["source"] == "rosbag"
    assert (meta["image_topic"], meta["cmd_topic"]) == ("/camera/image", "/cmd_vel")
    stamped = cmd_type.endswith("Stamped")
    assert meta["header_stamps"] == {"frames": 10, "commands": 10 if stamped else 0}

    frames = pd.read_parquet(episode / "index.parquet")
    assert frames["stamp_ns"].tolist() == [START_NS - 10_000_000 + i * PERIOD_NS for i in range(10)]
    commands = pd.read_parquet(episode / "commands.parquet")
    command_lag = 20_000_000 if stamped else 0
    assert commands["stamp_ns"].tolist() == [
        START_NS - command_lag + i * PERIOD_NS for i in range(10)
    ]
    assert commands["angular"].tolist() == [0.0] * 5 + [-0.5] * 5
    with Image.open(episode / "frames/000003.png") as image:
        decoded = np.asarray(image)
    expected = pixels(3)
    if encoding == "mono8":
        expected = np.repeat(expected[..., :1], 3, axis=2)
    assert np.array_equal(decoded, expected)

    report = prepare_dataset(root, PrepareConfig(frame_shape=(HEIGHT, WIDTH)))
    assert report.problems == ()
    assert report.sync.matched == 10
    samples = pd.read_parquet(root / "samples.parquet")
    assert samples["verb"].tolist() == ["forward"] * 5 + ["turn_right"] * 5
    assert samples["instruction"].unique().tolist() == ["follow the hallway"]
    again = import_bag(bag, root)
    assert again.already_imported and again.episode_dir == episode
    assert sorted(path.name for path in (root / "episodes").iterdir()) == ["episode_000000"]


def test_topic_errors_name_the_available_topics(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    write_bag(
        bag,
        StoragePlugin.SQLITE3,
        "sensor_msgs/msg/Image",
        "rgb8",
        "geometry_msgs/msg/Twist",
        extra_image_topic=True,
    )
    with pytest.raises(DatasetError, match=r"several \(/camera/image, /camera2/image\)"):
        import_bag(bag, tmp_path / "ds")
    with pytest.raises(DatasetError, match=r"no topic '/nope'.*/cmd_vel \(geometry_msgs"):
        import_bag(bag, tmp_path / "ds", image_topic="/nope")
    with pytest.raises(DatasetError, match="expected one of"):
        import_bag(bag, tmp_path / "ds", image_topic="/cmd_vel")
    episode = import_bag(bag, tmp_path / "ds", image_topic="/camera/image").episode_dir
    assert json.loads((episode / "meta.json").read_text())["num_frames"] == 10


BAD_TICK = 4
BAD_STAMP_NS = START_NS - 10_000_000 + BAD_TICK * PERIOD_NS
"""The header stamp of frame ``BAD_TICK``, which the report must name."""


def truncate_png(msg: object) -> object:
    return replace(msg, data=msg.data[: len(msg.data) // 2])


def write_truncated_frame_bag(path: Path) -> None:
    write_bag(
        path,
        StoragePlugin.MCAP,
        "sensor_msgs/msg/CompressedImage",
        "png",
        "geometry_msgs/msg/Twist",
        bad_tick=BAD_TICK,
        corrupt=truncate_png,
    )


def test_a_truncated_frame_is_reported_by_topic_and_stamp_skipped_and_counted(
    tmp_path: Path,
) -> None:
    bag, root = tmp_path / "bag", tmp_path / "ds"
    write_truncated_frame_bag(bag)
    imported = import_bag(bag, root)
    assert imported.frames == 9 and imported.commands == 10
    [bad] = imported.skipped
    assert (bad.topic, bad.stamp_ns) == ("/camera/image", BAD_STAMP_NS)
    assert "truncated" in bad.reason
    assert f"/camera/image at stamp {BAD_STAMP_NS} ns" in imported.summary()
    meta = json.loads((imported.episode_dir / "meta.json").read_text())
    assert meta["complete"] is True and meta["skipped_messages"]["count"] == 1
    frames = pd.read_parquet(imported.episode_dir / "index.parquet")
    assert BAD_STAMP_NS not in frames["stamp_ns"].tolist() and len(frames) == 9

    report = prepare_dataset(root, PrepareConfig(frame_shape=(HEIGHT, WIDTH)))
    assert report.sync.matched == 9
    [problem] = report.problems
    assert "1 bad message(s) skipped by import-bag" in str(problem)
    assert str(BAD_STAMP_NS) in str(problem)

    again = import_bag(bag, root)
    assert again.already_imported and again.episode_dir == imported.episode_dir
    assert [path.name for path in (root / "episodes").iterdir()] == ["episode_000000"]


def test_a_strict_import_of_a_bag_with_a_truncated_frame_fails_and_writes_no_episode(
    tmp_path: Path,
) -> None:
    bag, root = tmp_path / "bag", tmp_path / "ds"
    write_truncated_frame_bag(bag)
    with pytest.raises(DatasetError, match=rf"/camera/image at stamp {BAD_STAMP_NS} ns.*truncated"):
        import_bag(bag, root, strict=True)
    assert list((root / "episodes").iterdir()) == []
    with pytest.raises(DatasetError, match="no episode_"):
        prepare_dataset(root)
    assert import_bag(bag, root).episode_dir.name == "episode_000000"  # not marked imported


@pytest.mark.parametrize(
    ("corrupt", "bad_payload", "reason"),
    [
        (lambda msg: replace(msg, step=WIDTH * 3 - 1), lambda raw: raw, "a row needs at least"),
        (lambda msg: replace(msg, data=msg.data[:-7]), lambda raw: raw, "expected height * step"),
        (lambda msg: msg, lambda raw: raw[:40], "does not deserialize"),
    ],
    ids=["step-below-width", "data-shorter-than-height-times-step", "torn-cdr"],
)
def test_a_raw_image_that_does_not_add_up_is_skipped_with_its_reason(
    tmp_path: Path, corrupt: Callable, bad_payload: Callable, reason: str
) -> None:
    bag = tmp_path / "bag"
    write_bag(
        bag,
        StoragePlugin.SQLITE3,
        "sensor_msgs/msg/Image",
        "rgb8",
        "geometry_msgs/msg/Twist",
        bad_tick=BAD_TICK,
        corrupt=corrupt,
        bad_payload=bad_payload,
    )
    imported = import_bag(bag, tmp_path / "ds")
    [bad] = imported.skipped
    assert bad.topic == "/camera/image" and reason in bad.reason
    # A payload that does not deserialize has no header: the bag's receive time names it.
    assert bad.stamp_ns in (BAD_STAMP_NS, BAD_STAMP_NS + 20_000_000)
    assert imported.frames == 9


def test_a_killed_import_leaves_only_a_staging_folder_that_the_next_import_replaces(
    tmp_path: Path,
) -> None:
    bag, root = tmp_path / "bag", tmp_path / "ds"
    write_bag(
        bag, StoragePlugin.SQLITE3, "sensor_msgs/msg/Image", "rgb8", "geometry_msgs/msg/Twist"
    )
    stale = root / "episodes" / f"{STAGING_PREFIX}episode_000000"
    (stale / "frames").mkdir(parents=True)
    (stale / "meta.json").write_text('{"complete": false}')
    imported = import_bag(bag, root)
    assert [path.name for path in (root / "episodes").iterdir()] == ["episode_000000"]
    assert imported.frames == 10


def test_the_import_bag_command_reports_skipped_frames_and_fails_under_strict(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag, root = tmp_path / "bag", tmp_path / "ds"
    write_truncated_frame_bag(bag)
    with pytest.raises(DatasetError, match="no episode written"):
        main(["data", "import-bag", str(bag), "--out", str(root), "--strict"])
    main(["data", "import-bag", str(bag), "--out", str(root), "--instruction", "go to the door"])
    output = capsys.readouterr().out
    assert "skipped bad messages: 1" in output and str(BAD_STAMP_NS) in output
    meta = json.loads((root / "episodes" / "episode_000000" / "meta.json").read_text())
    assert meta["instruction"] == "go to the door"


def test_a_full_disk_during_an_import_names_the_episode_and_leaves_no_partial_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bag, root = tmp_path / "bag", tmp_path / "ds"
    write_bag(
        bag, StoragePlugin.SQLITE3, "sensor_msgs/msg/Image", "rgb8", "geometry_msgs/msg/Twist"
    )

    def disk_full(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Image.Image, "save", disk_full)
    with pytest.raises(
        RecordingError, match=r"importing .*episode_000000 failed: the disk is full"
    ):
        import_bag(bag, root)
    assert list((root / "episodes").iterdir()) == []
