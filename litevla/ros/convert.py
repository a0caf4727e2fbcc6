"""Between ROS messages and the arrays and commands the rest of LiteVLA uses."""

from __future__ import annotations

import io
from typing import Any

import numpy as np

CHANNEL_ORDERS = {"rgb8": (0, 1, 2), "bgr8": (2, 1, 0), "rgba8": (0, 1, 2), "bgra8": (2, 1, 0)}
"""The raw encodings accepted, and where R, G and B sit in each pixel."""
COMPRESSED_FORMATS = ("JPEG", "PNG")
"""What a ``CompressedImage`` may hold; Pillow is not asked to guess among its other formats."""
MAX_FRAME_PIXELS = 3840 * 2160
"""Default cap on a decoded frame's width x height (4K UHD): a camera of a small robot sends
far less, and a header that claims more is refused before anything is decoded."""


class FrameError(ValueError):
    """A camera message that cannot become an RGB frame; it is skipped, never guessed at."""


def _check_size(what: str, width: int, height: int, max_pixels: int) -> None:
    if width <= 0 or height <= 0:
        raise FrameError(f"{what} is {width}x{height} px: empty")
    if width * height > max_pixels:
        raise FrameError(f"{what} is {width}x{height} px, more than max_frame_pixels={max_pixels}")


def image_to_rgb(msg: Any, max_pixels: int = MAX_FRAME_PIXELS) -> np.ndarray:
    """HxWx3 uint8 RGB from ``sensor_msgs/Image`` (rgb8, bgr8, rgba8, bgra8).

    Rows may be padded (``step`` beyond width x channels); the data must hold exactly
    ``height`` rows of ``step`` bytes, as REP 118 / sensor_msgs define it.
    """
    order = CHANNEL_ORDERS.get(msg.encoding)
    if order is None:
        supported = ", ".join(CHANNEL_ORDERS)
        raise FrameError(f"unsupported image encoding {msg.encoding!r}; use one of {supported}")
    what = f"image {msg.encoding}"
    _check_size(what, msg.width, msg.height, max_pixels)
    channels = 4 if msg.encoding.endswith("a8") else 3
    data = np.frombuffer(msg.data, dtype=np.uint8)
    if msg.step < msg.width * channels or data.size != msg.height * msg.step:
        raise FrameError(
            f"{what} {msg.width}x{msg.height}: {data.size} bytes with step {msg.step}; "
            f"expected {msg.height} rows of step >= {msg.width * channels} bytes"
        )
    rows = data.reshape(msg.height, msg.step)[:, : msg.width * channels]
    return np.ascontiguousarray(rows.reshape(msg.height, msg.width, channels)[:, :, order])


def compressed_to_rgb(msg: Any, max_pixels: int = MAX_FRAME_PIXELS) -> np.ndarray:
    """HxWx3 uint8 RGB from ``sensor_msgs/CompressedImage`` (JPEG or PNG).

    The size in the header is checked before any pixel is decoded, so a few bytes that claim
    30000x30000 px (a decompression bomb) cost nothing.
    """
    from PIL import Image

    what = f"compressed image ({msg.format!r})"
    try:
        with Image.open(io.BytesIO(bytes(msg.data)), formats=COMPRESSED_FORMATS) as image:
            _check_size(f"{what} {image.format}", *image.size, max_pixels)
            return np.asarray(image.convert("RGB"))
    except FrameError:
        raise
    except Exception as error:  # Pillow raises OSError, SyntaxError, ValueError, bomb errors...
        raise FrameError(f"{what} does not decode: {type(error).__name__}: {error}") from error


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


def string_from_cdr(raw: bytes) -> str:
    """The text of a serialized ``std_msgs/String`` (CDR: a 4-byte encapsulation header, then
    a length that counts the closing NUL, then the bytes), decoded here so that bytes that
    are not UTF-8 give a ValueError naming them instead of failing inside rclpy."""
    if len(raw) < 8 or raw[0] != 0 or raw[1] not in (0, 1):
        raise ValueError(f"not a CDR-serialized std_msgs/String ({len(raw)} bytes)")
    size = int.from_bytes(raw[4:8], "little" if raw[1] == 1 else "big")
    data = raw[8 : 8 + size]
    if size == 0 or len(data) != size or data[-1] != 0:
        raise ValueError(f"a std_msgs/String whose length field ({size}) does not match its data")
    try:
        return data[:-1].decode("utf-8")
    except UnicodeDecodeError as error:
        bad = data[error.start : error.end]
        raise ValueError(
            f"the text is not UTF-8 (bytes {bad!r} at offset {error.start})"
        ) from error
