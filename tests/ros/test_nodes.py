"""The ROS 2 nodes as separate processes: the loop moves the robot only on valid actions."""

import json
import signal
import time

import numpy as np
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image
from std_msgs.msg import String

from litevla.data.prepare import prepare_dataset
from litevla.ros.convert import image_to_rgb, stamp_ns
from litevla.ros.parameters import STATUS_TOPIC
from tests.ros.fakes import PLAN

CONTROL_PERIOD_S = 0.05
OPEN_ARENA = 1001
"""An arena whose start pose has 2.5 m free ahead, so driving forward hits nothing."""


def statuses(ros):
    return [json.loads(msg.data) for _, msg in ros.messages(STATUS_TOPIC)]


def start_loop(ros, backend, execution="replace_on_arrival", **infer):
    """The bridge and the inference node on a fake policy, which starts its script (and its
    fault) once the listeners hear both nodes. Each answer replaces the running chunk, so the
    fakes' chunks run back to back (test_latency runs every execution policy)."""
    go = ros.tmp_path / "go"
    ros.env["LITEVLA_TEST_GO_FILE"] = str(go)
    for topic, kind in (("/cmd_vel", Twist), ("/litevla/action", String), (STATUS_TOPIC, String)):
        ros.listen(topic, kind)
    ros.start("bridge", "sim_bridge", seed=OPEN_ARENA)
    ros.start("infer", "infer_node", backend=backend, execution=execution, **infer)
    ros.wait_for("/litevla/action", 3, timeout_s=60)
    ros.wait_for("/cmd_vel", 3, timeout_s=30)
    ros.wait_for(STATUS_TOPIC, 2, timeout_s=30)
    go.touch()


def test_the_bridge_publishes_camera_and_odometry(ros):
    ros.listen("/camera/image_raw", Image, qos_profile_sensor_data)
    ros.listen("/odom", Odometry)
    ros.start("bridge", "sim_bridge", seed=1000)
    frames = ros.wait_for("/camera/image_raw", 10, timeout_s=60)
    ros.wait_for("/odom", 20, timeout_s=10)
    assert image_to_rgb(frames[-1][1]).shape == (224, 224, 3)
    stamps = [msg.header.stamp.sec + msg.header.stamp.nanosec / 1e9 for _, msg in frames[-10:]]
    assert 0.07 < float(np.median(np.diff(stamps))) < 0.13, "10 Hz camera"


def test_a_policy_that_emits_garbage_never_moves_the_robot(ros):
    start_loop(ros, "tests.ros.fakes:garbage")
    time.sleep(2.0)
    commands = ros.messages("/cmd_vel")
    assert len(commands) > 30
    assert all(msg.linear.x == 0.0 and msg.angular.z == 0.0 for _, msg in commands)
    assert all(msg.data == "forward_0.2_3.0s now!" for _, msg in ros.messages("/litevla/action"))
    poses = [status["pose"] for status in statuses(ros)]
    assert np.hypot(poses[-1][0] - poses[0][0], poses[-1][1] - poses[0][1]) < 0.005
    assert "NOT PARSED" in ros.log("infer")


def test_valid_actions_drive_the_robot_at_the_control_rate(ros):
    start_loop(ros, "tests.ros.fakes:forward")
    first = statuses(ros)[-1]["pose"]
    time.sleep(3.0)
    last = statuses(ros)[-1]["pose"]
    moved = np.hypot(last[0] - first[0], last[1] - first[1])
    assert 0.15 < moved < 0.4, f"forward_0.1 for ~3 s moved {moved:.3f} m"
    arrivals = [t for t, msg in ros.messages("/cmd_vel")[-40:]]
    assert abs(float(np.median(np.diff(arrivals))) - CONTROL_PERIOD_S) < 0.01
    assert all(msg.linear.x == 0.1 for _, msg in ros.messages("/cmd_vel")[-20:])
    ros.stop("infer")  # SIGINT: the node's last command must be zero velocity
    time.sleep(0.5)  # the listener thread takes what was delivered before the node exited
    last = ros.messages("/cmd_vel")[-1][1]
    assert (last.linear.x, last.angular.z) == (0.0, 0.0), ros.log("infer")[-1500:]
    assert ros.processes["infer"].returncode == 0, ros.log("infer")[-1500:]
    assert "Traceback" not in ros.log("infer"), ros.log("infer")[-1500:]


def test_a_policy_exception_stops_the_robot_within_two_control_periods(ros, tmp_path):
    mark = tmp_path / "fault"
    ros.env["LITEVLA_TEST_FAULT_FILE"] = str(mark)
    start_loop(ros, "tests.ros.fakes:forward_then_raise")
    deadline = time.time() + 20
    while not mark.exists() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    fault = float(mark.read_text())
    moving = [t for t, msg in ros.messages("/cmd_vel") if t < fault and msg.linear.x > 0]
    assert moving, "the robot was driving before the fault"
    stopped = ros.first_stop_after(fault)
    assert stopped is not None and stopped - fault <= 2 * CONTROL_PERIOD_S
    assert "policy failed, stopping" in ros.log("infer")


def test_a_plan_runs_its_actions_in_order_at_the_control_rate(ros):
    start_loop(ros, "tests.ros.fakes:plan_on_go", "stop_and_wait", stale_timeout_s=5.0)
    deadline = time.time() + 30
    while PLAN not in [msg.data for _, msg in ros.messages("/litevla/action")]:
        assert time.time() < deadline, f"no plan on /litevla/action\n{ros.log_tails()}"
        time.sleep(0.05)
    time.sleep(3.0)  # 1 s of turning, 1 s of driving, then the plan's stop; the next query stalls
    commands = [(msg.linear.x, msg.angular.z) for _, msg in ros.messages("/cmd_vel")]
    moving = [c for c in commands if c != (0.0, 0.0)]
    assert moving and moving == sorted(moving, key=lambda c: c[0]), "the turn, then the drive"
    assert abs(moving.count((0.0, 0.5)) - 20) <= 2 and abs(moving.count((0.1, 0.0)) - 20) <= 2
    assert commands[-10:] == [(0.0, 0.0)] * 10, "and it holds the plan's stop"


def test_a_stalled_policy_stops_the_robot_when_the_watchdog_expires(ros, tmp_path):
    mark = tmp_path / "stall"
    ros.env["LITEVLA_TEST_FAULT_FILE"] = str(mark)
    start_loop(ros, "tests.ros.fakes:forward_then_stall", stale_timeout_s=0.5)
    deadline = time.time() + 20
    while not mark.exists() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    last_action = ros.messages("/litevla/action")[-1][0]
    stopped = ros.first_stop_after(last_action)
    assert stopped is not None
    # Both times are arrivals at this listener, so the upper bound also allows for one late
    # delivery on a loaded host (a CI run saw 0.667 s); stopping early would be the fault.
    assert 0.5 - CONTROL_PERIOD_S <= stopped - last_action <= 0.5 + 4 * CONTROL_PERIOD_S
    tail = ros.messages("/cmd_vel")[-5:]
    assert all(msg.linear.x == 0.0 for _, msg in tail), "and it stays stopped"


def test_killing_the_inference_node_stops_the_base(ros):
    ros.listen("/odom", Odometry)
    start_loop(ros, "tests.ros.fakes:forward")
    time.sleep(1.0)
    assert ros.messages("/odom")[-1][1].twist.twist.linear.x > 0.05
    ros.stop("infer", signal.SIGKILL)
    time.sleep(1.5)  # the bridge's cmd_vel timeout is 0.5 s
    assert abs(ros.messages("/odom")[-1][1].twist.twist.linear.x) < 0.01


def test_capture_in_sim_survives_sigkill_and_prepares(ros, tmp_path):
    dataset = tmp_path / "dataset"
    ros.listen("/camera/image_raw", Image, qos_profile_sensor_data)
    ros.start("bridge", "sim_bridge", seed=3, operator=True)
    ros.wait_for("/camera/image_raw", 5, timeout_s=60)
    ros.start("capture", "capture_node", dataset=str(dataset), instruction="drive to the target")
    episode = dataset / "episodes" / "episode_000000"
    frames_log = episode / "frames.jsonl"
    deadline = time.time() + 60
    while time.time() < deadline and not (frames_log.exists() and frames_log.read_text()):
        time.sleep(0.1)  # the node starts and discovers the camera (on a loaded host, seconds)
    time.sleep(6.0)
    ros.stop("capture", signal.SIGKILL)
    killed = time.time()
    listed = [json.loads(line) for line in frames_log.read_text().splitlines()]
    # against the frames the camera published from the first one recorded on, not a fixed
    # 10 Hz: a loaded host renders the simulator slower
    first = listed[0]["stamp_ns"]
    camera = ros.messages("/camera/image_raw")
    published = [t for t, msg in camera if stamp_ns(msg.header.stamp) >= first and t <= killed]
    assert len(listed) >= 20 and len(listed) >= 0.9 * len(published), (len(listed), len(published))
    on_disk = {path.name for path in (episode / "frames").iterdir()}
    assert {row["file"].split("/")[1] for row in listed} <= on_disk
    assert len(on_disk) - len(listed) <= 1, "a SIGKILL loses at most the frame being written"
    report = prepare_dataset(dataset)
    assert report.usable_episodes == 1 and report.sync.matched >= 30
