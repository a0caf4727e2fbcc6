"""``litevla-capture`` as a process: unstamped frames, silent topics and bad frames."""

import json
import time

import numpy as np
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image

from litevla.ros.convert import rgb_to_image


def test_zero_stamps_fall_back_to_arrival_and_a_silent_topic_is_named_with_its_qos(ros, tmp_path):
    dataset = tmp_path / "dataset"
    frames = ros.node.create_publisher(Image, "/camera/image_raw", qos_profile_sensor_data)
    process = ros.start("capture", "capture_node", dataset=str(dataset), silence_warning_s=2.0)
    listed = dataset / "episodes" / "episode_000000" / "frames.jsonl"
    deadline = time.time() + 60
    while time.time() < deadline and not listed.exists():
        time.sleep(0.1)
    time.sleep(1.0)  # the subscription is matched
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
