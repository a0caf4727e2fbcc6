from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from litevla.data.bag import import_bag
from litevla.data.prepare import DatasetError, PrepareConfig, prepare_dataset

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
) -> None:
    """10 frames and commands at 10 Hz; header stamps lag the bag time by 20 ms."""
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
            writer.write(images, bag_ns + 10_000_000, TYPES.serialize_cdr(frame, image_type))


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
    episode = import_bag(bag, root, instruction="follow the hallway")
    assert episode == root / "episodes" / "episode_000000"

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

    report = prepare_dataset(root, PrepareConfig(image_size=(HEIGHT, WIDTH)))
    assert report.problems == ()
    assert report.sync.matched == 10
    samples = pd.read_parquet(root / "samples.parquet")
    assert samples["verb"].tolist() == ["forward"] * 5 + ["turn_right"] * 5
    assert samples["instruction"].unique().tolist() == ["follow the hallway"]
    assert import_bag(bag, root).name == "episode_000001"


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
    episode = import_bag(bag, tmp_path / "ds", image_topic="/camera/image")
    assert json.loads((episode / "meta.json").read_text())["num_frames"] == 10
