"""``litevla-capture`` as a process: unstamped frames, silent topics, bad frames, a full disk."""

import json
import subprocess
import time

import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image

from litevla.ros.convert import rgb_to_image


def test_zero_stamps_fall_back_to_arrival_and_a_silent_topic_is_named_with_its_qos(ros, tmp_path):
    dataset = tmp_path / "dataset"
    frames = ros.node.create_publisher(Image, "/camera/image_raw", qos_profile_sensor_data)
    process = ros.start("capture", "capture_node", dataset=str(dataset), silence_warning_s=2.0)
    listed = dataset / "episodes" / "episode_000000" / "frames.jsonl"
    ros.wait_until_matched(frames)
    began_ns = time.time_ns()
    for i in range(30):
        msg = rgb_to_image(np.full((8, 8, 3), i, np.uint8), Image())  # header.stamp left 0
        if i == 10:
            msg.height = 30000  # a malformed frame among them: skipped, capture goes on
        frames.publish(msg)
        time.sleep(0.1)
    time.sleep(1.0)  # less than silence_warning_s after the last frame
    assert process.poll() is None, ros.log("capture")
    stamps = [json.loads(line)["stamp_ns"] for line in listed.read_text().splitlines()]
    assert len(stamps) >= 25, ros.log("capture")
    assert all(began_ns - 1e9 < s < time.time_ns() for s in stamps), "arrival times, not 0"
    log = ros.log("capture")
    assert log.count("has a zero stamp") == 1, "warned, throttled"
    assert "skipping a frame on /camera/image_raw: image rgb8 8x30000" in log
    assert "nothing received on /cmd_vel" in log
    assert "expecting Twist (reliable, volatile, depth 50)" in log
    assert "nothing received on /camera/image_raw" not in log.split("has a zero stamp")[1]


@pytest.fixture
def tiny_disk(tmp_path):
    """A 256 KiB tmpfs: a few frames fill it (needs root, as the build machine and CI have)."""
    mount = tmp_path / "tiny"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)]).returncode:
        pytest.skip("cannot mount a tmpfs here (not root)")
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=True)


def test_a_full_disk_ends_the_recording_with_one_error_and_the_node_stays_up(ros, tiny_disk):
    frames = ros.node.create_publisher(Image, "/camera/image_raw", qos_profile_sensor_data)
    process = ros.start("capture", "capture_node", dataset=str(tiny_disk / "dataset"))
    ros.wait_until_matched(frames)
    noise = np.random.default_rng(0).integers(0, 256, (120, 160, 3), dtype=np.uint8)
    for i in range(30):  # ~58 KB a frame: the disk is full after a handful
        msg = rgb_to_image(np.roll(noise, i, axis=1), Image())
        msg.header.stamp.sec = 1 + i
        frames.publish(msg)
        time.sleep(0.1)
    time.sleep(1.0)
    assert process.poll() is None, ros.log("capture")
    log = ros.log("capture")
    assert log.count("the disk is full") == 1 and "nothing more is recorded" in log, log
    ros.stop("capture")
    assert process.returncode == 0, ros.log("capture")
    assert "stays complete=false" in ros.log("capture")
    assert "Traceback" not in ros.log("capture")
