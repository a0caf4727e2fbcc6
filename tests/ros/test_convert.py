"""Camera messages become RGB frames, or a FrameError that names the problem; never a crash."""

import io

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist, TwistStamped
from PIL import Image as PILImage
from sensor_msgs.msg import CompressedImage, Image

from litevla.ros.convert import (
    CHANNEL_ORDERS,
    FrameError,
    compressed_to_rgb,
    image_to_rgb,
    rgb_to_image,
    stamp_ns,
    string_from_cdr,
    velocity_message,
    velocity_of,
)

RGB = np.random.default_rng(0).integers(0, 256, (6, 5, 3), dtype=np.uint8)


def raw(encoding, pixels, pad=0):
    """An Image of ``pixels`` (HxWxC in the encoding's channel order), rows padded by ``pad``."""
    height, width, channels = pixels.shape
    rows = np.zeros((height, width * channels + pad), dtype=np.uint8)
    rows[:, : width * channels] = pixels.reshape(height, -1)
    msg = Image(height=height, width=width, encoding=encoding, step=width * channels + pad)
    msg.data = rows.tobytes()
    return msg


def in_encoding(encoding, rgb=RGB):
    pixels = rgb[:, :, list(CHANNEL_ORDERS[encoding])]
    if encoding.endswith("a8"):
        pixels = np.dstack([pixels, np.full(rgb.shape[:2], 255, np.uint8)])
    return pixels


def compressed(data, fmt="jpeg"):
    msg = CompressedImage(format=fmt)
    msg.data = data
    return msg


def encoded(rgb, fmt, **options):
    buffer = io.BytesIO()
    PILImage.fromarray(rgb).save(buffer, format=fmt, **options)
    return buffer.getvalue()


@pytest.mark.parametrize("encoding", sorted(CHANNEL_ORDERS))
@pytest.mark.parametrize("pad", [0, 3])
def test_every_accepted_encoding_gives_the_same_rgb_frame_padded_or_not(encoding, pad):
    frame = image_to_rgb(raw(encoding, in_encoding(encoding), pad))
    assert frame.dtype == np.uint8 and frame.flags.c_contiguous
    np.testing.assert_array_equal(frame, RGB)


def test_an_unsupported_encoding_is_rejected_by_name():
    with pytest.raises(FrameError, match=r"'mono16'.*rgb8"):
        image_to_rgb(raw("mono16", RGB))


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        (lambda m: setattr(m, "data", bytes(m.data)[:-1]), "bytes with step"),
        (lambda m: setattr(m, "data", bytes(m.data) + b"\0" * 15), "bytes with step"),
        (lambda m: setattr(m, "step", m.width * 3 - 1), "step >= 15"),
        (lambda m: setattr(m, "width", 0), "empty"),
        (lambda m: setattr(m, "height", 0), "empty"),
    ],
    ids=["short", "long", "step_below_width", "zero_width", "zero_height"],
)
def test_a_raw_image_whose_size_does_not_add_up_is_rejected(change, problem):
    msg = raw("rgb8", RGB)
    change(msg)
    with pytest.raises(FrameError, match=problem):
        image_to_rgb(msg)


def test_a_raw_header_claiming_more_pixels_than_the_cap_is_rejected_before_decoding():
    msg = Image(height=30000, width=30000, encoding="rgb8", step=90000)
    msg.data = b"\0" * 100
    with pytest.raises(FrameError, match="30000x30000 px, more than max_frame_pixels=8294400"):
        image_to_rgb(msg)
    with pytest.raises(FrameError, match="more than max_frame_pixels=29"):
        image_to_rgb(raw("rgb8", RGB), max_pixels=29)
    assert image_to_rgb(raw("rgb8", RGB), max_pixels=30).shape == (6, 5, 3)


def test_png_decodes_exactly_and_jpeg_closely():
    np.testing.assert_array_equal(compressed_to_rgb(compressed(encoded(RGB, "PNG"), "png")), RGB)
    smooth = np.repeat(np.linspace(0, 255, 64, dtype=np.uint8)[None, :, None], 64, 0)
    smooth = np.repeat(smooth, 3, 2)
    frame = compressed_to_rgb(compressed(encoded(smooth, "JPEG", quality=95)))
    assert frame.shape == (64, 64, 3) and np.abs(frame.astype(int) - smooth).max() < 12


def test_a_grey_or_rgba_png_becomes_rgb():
    grey = compressed(encoded(RGB[:, :, 0], "PNG"), "png")
    np.testing.assert_array_equal(compressed_to_rgb(grey), np.dstack([RGB[:, :, 0]] * 3))
    rgba = np.dstack([RGB, np.full(RGB.shape[:2], 255, np.uint8)])
    np.testing.assert_array_equal(compressed_to_rgb(compressed(encoded(rgba, "PNG"))), RGB)


def claiming(data, width, height):
    """``data`` (a JPEG or PNG) with its header patched to claim ``width`` x ``height``."""
    data = bytearray(data)
    if data.startswith(b"\x89PNG"):  # IHDR: width, height at bytes 16-23, then a CRC
        import zlib

        data[16:24] = width.to_bytes(4, "big") + height.to_bytes(4, "big")
        data[29:33] = zlib.crc32(bytes(data[12:29])).to_bytes(4, "big")
    else:  # baseline JPEG: SOF0 marker, length, precision, height, width
        sof = data.index(b"\xff\xc0")
        data[sof + 5 : sof + 9] = height.to_bytes(2, "big") + width.to_bytes(2, "big")
    return bytes(data)


@pytest.mark.parametrize("fmt", ["JPEG", "PNG"])
def test_a_decompression_bomb_is_a_frame_error_and_nothing_is_decoded(fmt):
    bomb = compressed(claiming(encoded(RGB, fmt), 30000, 30000))
    assert len(bomb.data) < 1000
    with pytest.raises(FrameError, match="DecompressionBombError"):  # Pillow refuses first
        compressed_to_rgb(bomb)
    big = compressed(claiming(encoded(RGB, fmt), 4000, 3000))  # under Pillow's threshold
    with pytest.raises(FrameError, match="4000x3000 px, more than max_frame_pixels=8294400"):
        compressed_to_rgb(big)


@pytest.mark.parametrize(
    "data",
    [
        b"",
        b"not an image at all",
        encoded(RGB, "JPEG")[:40],
        encoded(RGB, "PNG")[:60],
        encoded(RGB, "GIF"),
        encoded(RGB, "BMP"),
    ],
    ids=["empty", "garbage", "truncated_jpeg", "truncated_png", "gif", "bmp"],
)
def test_undecodable_or_unaccepted_compressed_data_is_a_frame_error(data):
    with pytest.raises(FrameError, match="does not decode"):
        compressed_to_rgb(compressed(data))


def test_rgb_to_image_round_trips():
    msg = rgb_to_image(RGB, Image())
    assert (msg.encoding, msg.step, msg.height, msg.width) == ("rgb8", 15, 6, 5)
    np.testing.assert_array_equal(image_to_rgb(msg), RGB)


def test_velocities_and_stamps():
    stamp = Time(sec=12, nanosec=345)
    assert stamp_ns(stamp) == 12_000_000_345
    plain = velocity_message(0.2, -0.5, stamped=False)
    assert isinstance(plain, Twist) and velocity_of(plain) == (0.2, -0.5)
    stamped = velocity_message(0.1, 0.3, stamped=True, stamp=stamp)
    assert isinstance(stamped, TwistStamped) and velocity_of(stamped) == (0.1, 0.3)
    assert stamp_ns(stamped.header.stamp) == 12_000_000_345


def test_a_serialized_string_is_decoded_and_bytes_that_are_not_utf8_are_named():
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    raw = serialize_message(String(data="drive to the blue cylinder"))
    assert string_from_cdr(raw) == "drive to the blue cylinder"
    assert string_from_cdr(serialize_message(String(data=""))) == ""
    broken = raw[:8] + b"\xffblue" + raw[13:]
    with pytest.raises(ValueError, match=r"not UTF-8 \(bytes b'\\xff' at offset 0\)"):
        string_from_cdr(broken)
    with pytest.raises(ValueError, match="length field"):
        string_from_cdr(raw[:-3])
    with pytest.raises(ValueError, match="not a CDR-serialized"):
        string_from_cdr(b"\x07")
