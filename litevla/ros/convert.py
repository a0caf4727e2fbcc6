"""Between ROS messages and the arrays and commands the rest of LiteVLA uses."""

from __future__ import annotations

import io
from typing import Any

import numpy as np

CHANNEL_ORDERS = {"rgb8": (0, 1, 2), "bgr8": (2, 1, 0), "rgba8": (0, 1, 2), "bgra8": (2, 1, 0)}


class FrameError(ValueError):
    """A camera message that cannot become an RGB frame; it is skipped, never guessed at."""


def image_to_rgb(msg: Any) -> np.ndarray:
    """HxWx3 uint8 RGB from ``sensor_msgs/Image`` (rgb8, bgr8, rgba8, bgra8)."""
    order = CHANNEL_ORDERS.get(msg.encoding)
    if order is None:
        supported = ", ".join(CHANNEL_ORDERS)
        raise FrameError(f"unsupported image encoding {msg.encoding!r}; use one of {supported}")
    channels = 4 if msg.encoding.endswith("a8") else 3
    expected = msg.height * msg.step
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if msg.step < msg.width * channels or data.size != expected:
        raise FrameError(
            f"image {msg.width}x{msg.height} {msg.encoding}: {data.size} bytes, step {msg.step}"
        )
    rows = data.reshape(msg.height, msg.step)[:, : msg.width * channels]
    return np.ascontiguousarray(rows.reshape(msg.height, msg.width, channels)[:, :, order])


def compressed_to_rgb(msg: Any) -> np.ndarray:
    """HxWx3 uint8 RGB from ``sensor_msgs/CompressedImage`` (JPEG or PNG)."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(bytes(msg.data))) as image:
            return np.asarray(image.convert("RGB"))
    except (UnidentifiedImageError, OSError) as error:
        raise FrameError(f"compressed image ({msg.format!r}) does not decode: {error}") from error


def rgb_to_image(frame: np.ndarray, msg: Any) -> Any:
    """Fill a ``sensor_msgs/Image`` with an RGB frame (rgb8) and return it."""
    msg.height, msg.width = frame.shape[:2]
    msg.encoding = "rgb8"
    msg.is_bigendian = 0
    msg.step = msg.width * 3
    msg.data = np.ascontiguousarray(frame, dtype=np.uint8).tobytes()
    return msg


def stamp_ns(stamp: Any) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def velocity_message(linear: float, angular: float, stamped: bool, stamp: Any = None) -> Any:
    """``geometry_msgs/Twist``, or ``TwistStamped`` stamped ``stamp``, with v and omega."""
    from geometry_msgs.msg import Twist, TwistStamped

    twist = Twist()
    twist.linear.x, twist.angular.z = float(linear), float(angular)
    if not stamped:
        return twist
    msg = TwistStamped()
    msg.header.stamp = stamp
    msg.twist = twist
    return msg


def velocity_of(msg: Any) -> tuple[float, float]:
    """(linear.x, angular.z) of a ``Twist`` or ``TwistStamped``."""
    twist = msg.twist if hasattr(msg, "twist") else msg
    return float(twist.linear.x), float(twist.angular.z)
