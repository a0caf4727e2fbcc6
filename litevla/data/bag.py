"""Import a rosbag2 teleoperation recording (sqlite3 or MCAP) as one dataset episode.

Reads with the pure-Python ``rosbags`` package, so no ROS install is needed. Stamps come from
the message header where there is one and it is set (non-zero), else from the bag's receive
time; plain ``Twist`` has no header, so commands then use the receive time.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from litevla.data.prepare import DatasetError
from litevla.data.recorder import EpisodeRecorder, next_episode_dir

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
COMMAND_TYPES = ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")
CHANNELS = {"rgb8": 3, "bgr8": 3, "mono8": 1}
"""Raw ``sensor_msgs/Image`` encodings the importer understands, with their channel counts."""


def pick_topic(
    topics: dict[str, str], wanted: str | None, types: tuple[str, ...], role: str, bag: Path
) -> str:
    """The topic to read for ``role``: ``wanted`` if given, else the only one of ``types``."""
    listing = ", ".join(f"{name} ({msgtype})" for name, msgtype in sorted(topics.items()))
    if wanted is not None:
        if wanted not in topics:
            raise DatasetError(f"{bag} has no topic {wanted!r}; its topics are: {listing}")
        if topics[wanted] not in types:
            raise DatasetError(
                f"{bag}: topic {wanted!r} is {topics[wanted]}, expected one of {types}"
            )
        return wanted
    candidates = sorted(name for name, msgtype in topics.items() if msgtype in types)
    if len(candidates) != 1:
        found = "none" if not candidates else f"several ({', '.join(candidates)})"
        raise DatasetError(
            f"{bag}: found {found} {role} topics of type {' or '.join(types)}; pass "
            f"{role}_topic= with one of: {listing}"
        )
    return candidates[0]


def decode_image(msg: Any, msgtype: str) -> np.ndarray:
    """HxWx3 uint8 RGB pixels of an ``Image`` or ``CompressedImage`` message."""
    if msgtype == "sensor_msgs/msg/CompressedImage":
        with Image.open(io.BytesIO(bytes(msg.data))) as image:
            return np.asarray(image.convert("RGB"))
    channels = CHANNELS.get(msg.encoding)
    if channels is None:
        raise DatasetError(
            f"image encoding {msg.encoding!r} is not supported; record {', '.join(CHANNELS)}"
            " or a jpeg/png CompressedImage"
        )
    rows = np.asarray(msg.data, dtype=np.uint8).reshape(msg.height, msg.step)
    pixels = rows[:, : msg.width * channels].reshape(msg.height, msg.width, channels)
    if msg.encoding == "bgr8":
        return np.ascontiguousarray(pixels[..., ::-1])
    if msg.encoding == "mono8":
        return np.repeat(pixels, 3, axis=2)
    return np.ascontiguousarray(pixels)


def header_stamp_ns(msg: Any) -> int | None:
    """The header stamp in nanoseconds, or None without a header or with an unset (zero) one."""
    header = getattr(msg, "header", None)
    if header is None:
        return None
    stamp = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
    return stamp or None


def import_bag(
    bag: Path,
    out: Path,
    *,
    image_topic: str | None = None,
    cmd_topic: str | None = None,
    instruction: str = "",
) -> Path:
    """Record ``bag`` as the next episode of dataset ``out``; returns the episode directory.

    Topics are found by message type when not given. ``instruction`` is the task text the
    operator followed (a bag does not carry one).
    """
    bag = Path(bag)
    # Bags without embedded definitions (older rosbag2) decode with the standard types.
    with AnyReader([bag], default_typestore=get_typestore(Stores.LATEST)) as reader:
        topics = {name: str(info.msgtype) for name, info in reader.topics.items()}
        image_topic = pick_topic(topics, image_topic, IMAGE_TYPES, "image", bag)
        cmd_topic = pick_topic(topics, cmd_topic, COMMAND_TYPES, "cmd", bag)
        meta = {
            "source": "rosbag",
            "instruction": instruction,
            "bag": str(bag.resolve()),
            "image_topic": image_topic,
            "image_type": topics[image_topic],
            "cmd_topic": cmd_topic,
            "cmd_type": topics[cmd_topic],
        }
        header_stamps = {"frames": 0, "commands": 0}
        connections = [c for c in reader.connections if c.topic in (image_topic, cmd_topic)]
        episode_dir = next_episode_dir(out)
        with EpisodeRecorder(episode_dir, meta) as recorder:
            for connection, bag_time_ns, raw in reader.messages(connections=connections):
                msg = reader.deserialize(raw, connection.msgtype)
                header_ns = header_stamp_ns(msg)
                stamp_ns = bag_time_ns if header_ns is None else header_ns
                kind = "frames" if connection.topic == image_topic else "commands"
                header_stamps[kind] += header_ns is not None
                if kind == "frames":
                    recorder.add_frame(decode_image(msg, connection.msgtype), stamp_ns)
                else:
                    twist = getattr(msg, "twist", msg)
                    recorder.add_command(twist.linear.x, twist.angular.z, stamp_ns)
            recorder.close(header_stamps=header_stamps)
    return episode_dir
