"""``litevla-infer`` as a process: the operator's override, bad input, parameters and clocks.

These tests publish the camera themselves (no sim bridge) where they need to control exactly
what arrives; a fake policy answers ``forward_0.1_1.0s`` in 50 ms.
"""

import io
import json
import re
import time

import numpy as np
from geometry_msgs.msg import Twist
from PIL import Image as PILImage
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import serialize_message
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import Bool, String

from litevla.ros.convert import rgb_to_image
from litevla.ros.parameters import (
    DIAGNOSTICS_TOPIC,
    ENABLE_TOPIC,
    INSTRUCTION_TOPIC,
    STATUS_TOPIC,
    TIMING_TOPIC,
)

CONTROL_PERIOD_S = 0.05
ENABLE_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
FRAME = np.full((64, 64, 3), 90, dtype=np.uint8)


def now_msg(ros, offset_s=0.0):
    ns = ros.node.get_clock().now().nanoseconds + round(offset_s * 1e9)
    from builtin_interfaces.msg import Time

    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def jpeg(rgb):
    buffer = io.BytesIO()
    PILImage.fromarray(rgb).save(buffer, format="JPEG")
    return buffer.getvalue()


def bomb():
    """A 30000x30000 px JPEG header in a few hundred bytes."""
    data = bytearray(jpeg(FRAME))
    sof = data.index(b"\xff\xc0")
    data[sof + 5 : sof + 9] = (30000).to_bytes(2, "big") * 2
    return bytes(data)


def diagnostics(ros):
    return [json.loads(msg.data) for _, msg in ros.messages(DIAGNOSTICS_TOPIC)]


def start_infer(ros, **parameters):
    """The inference node on the fake forward policy, each answer replacing the running chunk:
    the robot drives without the pause between chunks that would make a sampled command zero."""
    for topic, kind in (
        ("/cmd_vel", Twist),
        ("/litevla/action", String),
        (TIMING_TOPIC, String),
        (DIAGNOSTICS_TOPIC, String),
    ):
        ros.listen(topic, kind)
    parameters = {
        "backend": "tests.ros.fakes:forward",
        "execution": "replace_on_arrival",
        **parameters,
    }
    return ros.start("infer", "infer_node", **parameters)


def test_enable_false_stops_a_moving_robot_within_two_periods_until_true(ros):
    ros.listen(STATUS_TOPIC, String)
    ros.start("bridge", "sim_bridge", seed=1001)
    start_infer(ros)
    enable = ros.node.create_publisher(Bool, ENABLE_TOPIC, ENABLE_QOS)
    ros.wait_for("/litevla/action", 3, timeout_s=60)
    time.sleep(0.5)
    assert ros.messages("/cmd_vel")[-1][1].linear.x == 0.1, "driving before the override"
    disabled_at = time.time()
    enable.publish(Bool(data=False))
    time.sleep(2.0)
    stopped = ros.first_stop_after(disabled_at)
    # Through DDS on a loaded host the stop took 0.3 s; the next tick is asserted in-process.
    assert stopped is not None and stopped - disabled_at < 1.0, "the chunks would go on"
    after = [msg for t, msg in ros.messages("/cmd_vel") if t > stopped]
    assert len(after) > 25 and all(m.linear.x == 0.0 and m.angular.z == 0.0 for m in after)
    assert "DISABLED by the operator" in ros.log("infer")
    assert diagnostics(ros)[-1]["enabled"] is False
    statuses = [json.loads(m.data) for t, m in ros.messages(STATUS_TOPIC) if t > stopped + 0.6]
    assert np.ptp([s["pose"][0] for s in statuses]) < 0.002, "the base stands still"
    enabled_at = time.time()
    enable.publish(Bool(data=True))
    time.sleep(1.0)
    assert any(m.linear.x == 0.1 for t, m in ros.messages("/cmd_vel") if t > enabled_at)


def test_a_false_gives_zero_from_the_next_control_tick_mid_chunk(ros_context, monkeypatch):
    from rclpy.parameter import Parameter

    from litevla.policy import prediction_from_text
    from litevla.ros.infer_node import InferNode

    backend = Parameter("backend", value="tests.ros.fakes:forward")
    node = InferNode(context=ros_context, parameter_overrides=[backend])
    sent = []
    monkeypatch.setattr(node.cmd_pub, "publish", sent.append)
    forward = prediction_from_text("forward_0.1_1.0s", {"total": 0.05})
    try:
        node.executor_.submit(forward, node.now_s())
        node.on_control_tick()
        node.on_enable(Bool(data=False))
        node.on_control_tick()
        node.on_enable(Bool(data=True))
        node.executor_.submit(forward, node.now_s())
        node.on_control_tick()
        assert [msg.linear.x for msg in sent] == [0.1, 0.0, 0.1]
    finally:
        node.shutdown()
        node.destroy_node()


def test_a_latched_false_before_start_keeps_the_robot_still_from_its_first_command(ros):
    enable = ros.node.create_publisher(Bool, ENABLE_TOPIC, ENABLE_QOS)
    enable.publish(Bool(data=False))
    frames = ros.node.create_publisher(Image, "/camera/image_raw", qos_profile_sensor_data)
    start_infer(ros)
    deadline = time.time() + 60
    while time.time() < deadline and len(ros.messages("/cmd_vel")) < 40:
        msg = rgb_to_image(FRAME, Image())
        msg.header.stamp = now_msg(ros)
        frames.publish(msg)
        time.sleep(0.1)
    commands = ros.messages("/cmd_vel")
    assert len(commands) >= 40, ros.log("infer")[-2000:]
    assert all(m.linear.x == 0.0 for _, m in commands)
    assert ros.messages("/litevla/action") == [], ros.log("infer")[-3000:]  # no query ran


def test_bombs_malformed_frames_and_bad_stamps_never_stop_the_node(ros):
    """A stream of bad input: the node keeps publishing zero, counts it, warns a few times,
    and drives as soon as one good frame arrives."""
    process = start_infer(ros, compressed=True, image_topic="/camera/compressed")
    raw = ros.node.create_publisher(Image, "/camera/raw", qos_profile_sensor_data)
    compressed = ros.node.create_publisher(
        CompressedImage, "/camera/compressed", qos_profile_sensor_data
    )

    def send(data, offset_s=0.0):
        msg = CompressedImage(format="jpeg")
        msg.header.stamp = now_msg(ros, offset_s)
        msg.data = data
        compressed.publish(msg)

    ros.wait_for(DIAGNOSTICS_TOPIC, 1, timeout_s=60)  # warmed up
    ros.wait_until_matched(compressed)
    bad = [bomb(), b"garbage", jpeg(FRAME)[:50]]
    for i in range(30):
        send(bad[i % 3])
        time.sleep(0.05)
    for offset_s in (30.0, -30.0):  # from the future, and long past the age limit
        for _ in range(5):
            send(jpeg(FRAME), offset_s)
            time.sleep(0.05)
    time.sleep(1.2)
    assert process.poll() is None, ros.log("infer")[-2000:]
    counts = diagnostics(ros)[-1]
    assert counts["rejected_frames"] >= 25 and counts["refused_stamps"] == 10, counts
    assert all(m.linear.x == 0.0 for _, m in ros.messages("/cmd_vel"))
    log = ros.log("infer")
    assert "DecompressionBombError" in log and "ahead of the node's clock" in log
    assert log.count("rejecting a frame") <= 3, "warnings are throttled"
    del raw
    good_at = time.time()
    send(jpeg(FRAME))
    time.sleep(1.0)
    assert any(m.linear.x == 0.1 for t, m in ros.messages("/cmd_vel") if t > good_at)


def set_parameter(ros, name, value):
    client = ros.node.create_client(SetParameters, "/litevla_infer/set_parameters")
    assert client.wait_for_service(timeout_sec=10)
    if isinstance(value, float):
        typed = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    else:
        typed = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    future = client.call_async(
        SetParameters.Request(parameters=[Parameter(name=name, value=typed)])
    )
    deadline = time.time() + 10
    while not future.done() and time.time() < deadline:
        time.sleep(0.05)
    assert future.done()
    return future.result().results[0]


def test_a_new_instruction_mid_drive_is_asked_next_and_a_bad_one_stops_the_robot(ros):
    ros.start("bridge", "sim_bridge", seed=1001)
    start_infer(ros, backend="tests.ros.fakes:by_colour")
    instruction = ros.node.create_publisher(String, INSTRUCTION_TOPIC, ENABLE_QOS)
    ros.wait_for("/litevla/action", 3, timeout_s=60)
    time.sleep(0.5)
    assert ros.messages("/cmd_vel")[-1][1].linear.x == 0.1, "driving to red"
    switched_at = time.time()
    instruction.publish(String(data="drive to the blue cylinder"))
    time.sleep(1.5)
    after = [m for t, m in ros.messages("/cmd_vel") if t > switched_at + 0.5]
    assert after and all(m.linear.x == 0.0 for m in after), "the chunk for red stopped"
    assert any(m.angular.z > 0 for m in after), "the next query asked for blue"
    assert "now 'drive to the blue cylinder'" in ros.log("infer")
    assert diagnostics(ros)[-1]["instruction"] == "drive to the blue cylinder"
    for bad, why in (
        (String(data=""), "the instruction is empty"),
        (String(data="blue " * 50), "the instruction has 250 characters, more than 200"),
    ):
        refused_at = time.time()
        instruction.publish(bad)
        time.sleep(1.0)
        after = [m for t, m in ros.messages("/cmd_vel") if t > refused_at + 2 * CONTROL_PERIOD_S]
        assert after and all(m.linear.x == 0.0 and m.angular.z == 0.0 for m in after)
        assert f"refused, {why}; standing still" in ros.log("infer")
        instruction.publish(String(data="drive to the red cylinder"))
        ros.wait_for("/litevla/action", len(ros.messages("/litevla/action")) + 2, timeout_s=10)
    not_utf8 = serialize_message(String(data="drive to the blue cylinder"))
    instruction.publish(not_utf8[:8] + b"\xff" + not_utf8[9:])
    time.sleep(1.0)
    assert "refused, the text is not UTF-8 (bytes b'\\xff' at offset 0)" in ros.log("infer")
    assert diagnostics(ros)[-1]["instruction"] is None
    assert ros.messages("/cmd_vel")[-1][1].linear.x == 0.0


def test_runtime_parameters_are_applied_or_refused_never_ignored(ros):
    ros.start("bridge", "sim_bridge", seed=1001)
    start_infer(ros)
    ros.wait_for("/litevla/action", 3, timeout_s=60)
    time.sleep(0.3)
    assert ros.messages("/cmd_vel")[-1][1].linear.x == 0.1
    refused = set_parameter(ros, "backend", "torch")
    assert not refused.successful and "cannot change while the node runs" in refused.reason
    refused = set_parameter(ros, "max_linear_mps", -1.0)
    assert not refused.successful and "max_linear_mps must be a finite number > 0" in refused.reason
    refused = set_parameter(ros, "max_linear_mps", 0.5)
    assert not refused.successful and "above the value the policy was loaded with" in refused.reason
    assert ros.messages("/cmd_vel")[-1][1].linear.x == 0.1, "refused changes change nothing"
    lowered_at = time.time()
    applied = set_parameter(ros, "max_linear_mps", 0.05)  # below the policy's 0.1 m/s
    assert applied.successful, applied.reason
    time.sleep(1.5)
    after = [m for t, m in ros.messages("/cmd_vel") if t > lowered_at + 2 * CONTROL_PERIOD_S]
    assert after and all(m.linear.x == 0.0 for m in after), "0.1 m/s is now beyond the limit"
    assert diagnostics(ros)[-1]["command_reason"] == "unparsed", "the executor refused it"


def test_a_stale_timeout_below_the_measured_latency_is_refused_at_start_naming_both(ros):
    ros.env["LITEVLA_TEST_LATENCY_S"] = "1.0"
    process = start_infer(ros, backend="tests.ros.fakes:slow_forward", stale_timeout_s=0.5)
    assert process.wait(timeout=60) == 2
    log = ros.log("infer")
    assert re.search(r"warm-up query took 1\.\d\d s: stale_timeout_s=0.5 s does not exceed", log)
    assert "Traceback" not in log


def test_use_sim_time_without_a_clock_is_refused_at_start(ros):
    process = start_infer(ros, use_sim_time=True)
    assert process.wait(timeout=60) == 2
    assert "no /clock message arrived" in ros.log("infer")


def test_on_sim_time_timer_executor_and_stamps_follow_the_bridges_clock(ros):
    ros.listen(STATUS_TOPIC, String)
    ros.start("bridge", "sim_bridge", seed=1001, publish_clock=True)
    start_infer(ros, use_sim_time=True)
    ros.wait_for(TIMING_TOPIC, 5, timeout_s=60)
    timings = [json.loads(m.data) for _, m in ros.messages(TIMING_TOPIC)]
    # sim time advances in /clock steps, so a 50 ms query may see none pass: age >= 0
    assert all(0.0 <= t["frame_age_s"] < 1.0 and t["executed"] for t in timings), timings
    assert all(t["frame_stamp_ns"] < 3600e9 for t in timings), "sim time starts at 0, not 1970"
    assert "sim time" in ros.log("infer")
    # A bridge that falls behind catches up by stepping its clock several periods at once, and
    # the timer then fires once per step within milliseconds (a CI run: 5 of the first 10
    # commands): the median period is taken over 40 commands after the first 20.
    arrivals = [t for t, m in ros.wait_for("/cmd_vel", 60, timeout_s=60)[20:60]]
    assert abs(float(np.median(np.diff(arrivals))) - CONTROL_PERIOD_S) < 0.01
    assert any(m.linear.x == 0.1 for _, m in ros.messages("/cmd_vel")[-20:])
