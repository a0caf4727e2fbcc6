"""Import a rosbag2 teleoperation recording (sqlite3 or MCAP) as one dataset episode.

Reads with the pure-Python ``rosbags`` package, so no ROS install is needed. Stamps come from
the message header where there is one and it is set (non-zero), else from the bag's receive
time; plain ``Twist`` has no header, so commands then use the receive time.

A message that does not decode (a truncated CompressedImage, a raw Image whose ``step`` and
size disagree, a torn CDR payload, a non-finite Twist) is a :class:`BadMessage` naming its
topic and stamp: skipped and counted in the episode's ``meta.json`` (``skipped_messages``),
or, with ``strict``, the whole import fails. The episode is written under a hidden staging
name and renamed to ``episode_NNNNNN`` only when complete, so neither a failure nor a killed
process leaves a partial episode for prepare to find. A bag is identified by its topics,
first and last stamps and message count; importing it again returns the episode it already
became instead of writing a second copy.
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, UnidentifiedImageError
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from litevla.data.prepare import DatasetError
from litevla.data.recorder import EpisodeRecorder, staged_episode_dir

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
COMMAND_TYPES = ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")
CHANNELS = {"rgb8": 3, "bgr8": 3, "mono8": 1}
"""Raw ``sensor_msgs/Image`` encodings the importer understands, with their channel counts."""
SHOWN = 5
"""Bad messages listed by name in ``meta.json`` and in errors; the rest are counted."""


class BadMessageError(ValueError):
    """One message's payload cannot become a frame or command."""


@dataclass(frozen=True)
class BadMessage:
    """A message that was skipped (or failed a strict import): where it is and why."""

    topic: str
    stamp_ns: int
    reason: str

    def __str__(self) -> str:
        return f"{self.topic} at stamp {self.stamp_ns} ns: {self.reason}"


@dataclass(frozen=True)
class BagImport:
    """What ``import_bag`` wrote (or found already written)."""

    episode_dir: Path
    frames: int
    commands: int
    skipped: tuple[BadMessage, ...]
    already_imported: bool = False

    def summary(self) -> str:
        if self.already_imported:
            return (
                f"{self.episode_dir}: this bag was imported before ({self.frames} frames, "
                f"{self.commands} commands); nothing written. Delete the episode to import again"
            )
        lines = [f"{self.episode_dir}: {self.frames} frames, {self.commands} commands"]
        lines.append(f"  skipped bad messages: {len(self.skipped)}")
        lines += [f"    {message}" for message in self.skipped]
        return "\n".join(lines)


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
    """HxWx3 uint8 RGB pixels of an ``Image`` or ``CompressedImage`` message.

    Raises BadMessageError for a payload that does not decode, DatasetError for an encoding
    the importer does not support (every message of the topic would fail alike).
    """
    if msgtype == "sensor_msgs/msg/CompressedImage":
        data = bytes(msg.data)
        name = f"{msg.format or 'compressed'} image ({len(data)} bytes)"
        try:
            with Image.open(io.BytesIO(data)) as image:
                return np.asarray(image.convert("RGB"))
        except UnidentifiedImageError:  # also what a PNG cut inside its header gives
            raise BadMessageError(f"{name} does not decode: truncated or not an image") from None
        except (OSError, SyntaxError, ValueError) as error:
            kind = "truncated" if "truncated" in str(error) else f"corrupt ({error})"
            raise BadMessageError(f"{name} is {kind}") from None
    channels = CHANNELS.get(msg.encoding)
    if channels is None:
        raise DatasetError(
            f"image encoding {msg.encoding!r} is not supported; record {', '.join(CHANNELS)}"
            " or a jpeg/png CompressedImage"
        )
    if msg.height < 1 or msg.width < 1 or msg.step < msg.width * channels:
        raise BadMessageError(
            f"{msg.encoding} image {msg.width}x{msg.height} with step {msg.step}: a row needs "
            f"at least {msg.width * channels} bytes"
        )
    if len(msg.data) != msg.height * msg.step:
        raise BadMessageError(
            f"{msg.encoding} image has {len(msg.data)} data bytes, expected height * step = "
            f"{msg.height} * {msg.step} = {msg.height * msg.step}"
        )
    rows = np.asarray(msg.data, dtype=np.uint8).reshape(msg.height, msg.step)
    pixels = rows[:, : msg.width * channels].reshape(msg.height, msg.width, channels)
    if msg.encoding == "bgr8":
        return np.ascontiguousarray(pixels[..., ::-1])
    if msg.encoding == "mono8":
        return np.repeat(pixels, 3, axis=2)
    return np.ascontiguousarray(pixels)


def decode_command(msg: Any) -> tuple[float, float]:
    """(linear.x m/s, angular.z rad/s) of a ``Twist`` or ``TwistStamped``."""
    twist = getattr(msg, "twist", msg)
    linear, angular = float(twist.linear.x), float(twist.angular.z)
    if not (math.isfinite(linear) and math.isfinite(angular)):
        raise BadMessageError(f"non-finite command linear.x={linear}, angular.z={angular}")
    return linear, angular


def header_stamp_ns(msg: Any) -> int | None:
    """The header stamp in nanoseconds, or None without a header or with an unset (zero) one."""
    header = getattr(msg, "header", None)
    if header is None:
        return None
    stamp = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
    return stamp or None


def find_imported(out: Path, bag_key: dict[str, Any]) -> Path | None:
    """The complete episode of ``out`` imported from the bag with ``bag_key``, if any."""
    for meta_path in sorted((Path(out) / "episodes").glob("episode_*/meta.json")):
        try:
            meta = json.loads(meta_path.read_text())
        except (OSError, json.JSONDecodeError):
            continue  # prepare reports unreadable episodes; they are no import of this bag
        if meta.get("bag_key") == bag_key and meta.get("complete") is True:
            return meta_path.parent
    return None


def _deserialize(reader: AnyReader, raw: bytes, msgtype: str) -> Any:
    try:
        return reader.deserialize(raw, msgtype)
    except Exception as error:  # the CDR decoder raises struct, index and value errors alike
        raise BadMessageError(
            f"{len(raw)}-byte payload does not deserialize as {msgtype} "
            f"({type(error).__name__}: {error})"
        ) from None


def import_bag(
    bag: Path,
    out: Path,
    *,
    image_topic: str | None = None,
    cmd_topic: str | None = None,
    instruction: str = "",
    strict: bool = False,
) -> BagImport:
    """Record ``bag`` as the next episode of dataset ``out`` (see the module docstring).

    Topics are found by message type when not given. ``instruction`` is the task text the
    operator followed (a bag does not carry one). ``strict`` raises DatasetError listing the
    bad messages and writes no episode.
    """
    bag, out = Path(bag), Path(out)
    # Bags without embedded definitions (older rosbag2) decode with the standard types.
    with AnyReader([bag], default_typestore=get_typestore(Stores.LATEST)) as reader:
        topics = {name: str(info.msgtype) for name, info in reader.topics.items()}
        image_topic = pick_topic(topics, image_topic, IMAGE_TYPES, "image", bag)
        cmd_topic = pick_topic(topics, cmd_topic, COMMAND_TYPES, "cmd", bag)
        bag_key = {
            "image_topic": image_topic,
            "cmd_topic": cmd_topic,
            "start_ns": int(reader.start_time),
            "end_ns": int(reader.end_time),
            "messages": int(reader.message_count),
        }
        existing = find_imported(out, bag_key)
        if existing is not None:
            meta = json.loads((existing / "meta.json").read_text())
            return BagImport(existing, meta["num_frames"], meta["num_commands"], (), True)
        meta = {
            "source": "rosbag",
            "instruction": instruction,
            "bag": str(bag.resolve()),
            "bag_key": bag_key,
            "image_type": topics[image_topic],
            "cmd_type": topics[cmd_topic],
            "image_topic": image_topic,
            "cmd_topic": cmd_topic,
        }
        with staged_episode_dir(out) as (staging, final):
            bad = _record(reader, staging, meta, image_topic, cmd_topic, strict)
    written = json.loads((final / "meta.json").read_text())
    return BagImport(final, written["num_frames"], written["num_commands"], tuple(bad))


def _record(
    reader: AnyReader,
    episode_dir: Path,
    meta: dict[str, Any],
    image_topic: str,
    cmd_topic: str,
    strict: bool,
) -> list[BadMessage]:
    """Write the staging episode; the bad messages it skipped."""
    header_stamps = {"frames": 0, "commands": 0}
    bad: list[BadMessage] = []
    connections = [c for c in reader.connections if c.topic in (image_topic, cmd_topic)]
    with EpisodeRecorder(episode_dir, meta) as recorder:
        for connection, bag_time_ns, raw in reader.messages(connections=connections):
            kind = "frames" if connection.topic == image_topic else "commands"
            stamp_ns = bag_time_ns
            try:
                msg = _deserialize(reader, raw, connection.msgtype)
                header_ns = header_stamp_ns(msg)
                stamp_ns = bag_time_ns if header_ns is None else header_ns
                if kind == "frames":
                    pixels = decode_image(msg, connection.msgtype)
                else:
                    linear, angular = decode_command(msg)
            except BadMessageError as error:
                bad.append(BadMessage(connection.topic, int(stamp_ns), str(error)))
                continue
            header_stamps[kind] += header_ns is not None
            if kind == "frames":
                recorder.add_frame(pixels, stamp_ns)
            else:
                recorder.add_command(linear, angular, stamp_ns)
        if strict and bad:
            listing = "\n".join(f"  {message}" for message in bad)
            raise DatasetError(
                f"{len(bad)} bad message(s) in {meta['bag']}, no episode written:\n{listing}\n"
                "re-record the bag, or import without --strict to skip them"
            )
        skipped = {
            "count": len(bad),
            "examples": [str(message) for message in bad[:SHOWN]],
        }
        recorder.close(header_stamps=header_stamps, skipped_messages=skipped)
    return bad
