"""``litevla-sim-bridge``: the MuJoCo TurtleBot as a ROS 2 robot.

Publishes camera frames (``sensor_msgs/Image``, rgb8, SensorDataQoS) and ``nav_msgs/Odometry``
at realistic rates, and drives the base from ``/cmd_vel`` (``Twist`` or ``TwistStamped``). Like
a real base it stops when commands stop arriving for ``cmd_timeout_s``. Physics runs in real
time: each tick advances sim time to the wall time elapsed since start.

With ``operator:=true`` it also runs the scripted operator as a teleop publisher on the command
topic, so ``litevla-capture`` records exactly as it would on a robot. ``/litevla/sim_status``
carries JSON (pose, distance to the target, reached, collisions) for tests and scripts.

With ``time_limit_s`` > 0 it runs one judged benchmark episode (``litevla eval suite --ros``):
from the first command, the success rule of the simulator's harness
(:class:`~litevla.sim.evaluate.EpisodeJudge`) is applied to the inference node's command
reason (read from ``/litevla/diagnostics``) and the robot's zone every control tick of sim
time, as the harness applies it: physics stops at each tick to be judged, so the ticks are 50
ms of sim time apart however late the timers fire (the commands are what they were when
physics ran). The episode ends at success, at a stall or at the
limit: the base then stands still, and the status carries the outcome and the trajectory.

With ``publish_clock:=true`` it publishes sim time on ``/clock`` (from 0, as Gazebo does) and
stamps everything with it: nodes started with
``use_sim_time:=true`` then run their timers, executors and stamps on the simulator's clock.
Parameters: :class:`~litevla.ros.parameters.SimBridgeParameters`.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from std_msgs.msg import String

from litevla.ros.convert import rgb_to_image, velocity_message, velocity_of
from litevla.ros.node import declare_parameters, run_node, twist_type, watch_parameters
from litevla.ros.parameters import DIAGNOSTICS_TOPIC, STATUS_TOPIC, SimBridgeParameters
from litevla.sim.evaluate import EpisodeJudge
from litevla.sim.operator import Operator, OperatorConfig
from litevla.sim.robot import TurtleBotSim
from litevla.sim.suite import seed_arena
from litevla.sim.world import SimConfig

JUDGE_RATE_HZ = 20
"""Ticks per sim second of the episode judge: the inference node's default control rate."""
JUDGE_PERIOD_NS = 1_000_000_000 // JUDGE_RATE_HZ


class SimBridge(Node):
    def __init__(self, **node_options: Any) -> None:
        """``node_options`` go to rclpy's ``Node`` (a context, parameter overrides)."""
        super().__init__("litevla_sim_bridge", **node_options)
        self.p = declare_parameters(self, SimBridgeParameters)
        watch_parameters(self, lambda: self.p, lambda updated: "")
        self.sim = TurtleBotSim(seed_arena(self.p.seed), SimConfig())
        self.command = (0.0, 0.0)
        self.command_at = -math.inf
        self.collisions = 0
        self.started = time.monotonic()
        self.command_reason = ""
        self.episode: dict[str, Any] | None = None  # the judged episode, from its first command
        twist = twist_type(self.p.stamped)
        self.create_subscription(twist, self.p.cmd_topic, self.on_cmd, 10)
        if self.p.time_limit_s > 0:
            ticks = max(1, round(self.p.success_hold_s * JUDGE_RATE_HZ))
            stall = max(1, round(self.p.stall_s * JUDGE_RATE_HZ)) if self.p.stall_s > 0 else None
            self.judge = EpisodeJudge(ticks, stall)
            self.create_subscription(String, DIAGNOSTICS_TOPIC, self.on_diagnostics, 10)
        self.image_pub = self.create_publisher(Image, self.p.image_topic, qos_profile_sensor_data)
        self.odom_pub = self.create_publisher(Odometry, self.p.odom_topic, 10)
        self.status_pub = self.create_publisher(String, STATUS_TOPIC, 10)
        self.clock_pub = None
        if self.p.publish_clock:
            self.clock_pub = self.create_publisher(Clock, "/clock", 10)
        self.create_timer(1.0 / self.p.physics_rate_hz, self.on_physics)
        self.create_timer(1.0 / self.p.camera_rate_hz, self.on_camera)
        self.create_timer(1.0 / self.p.odom_rate_hz, self.on_odom)
        self.create_timer(0.5, self.on_status)
        if self.p.operator:
            rng = np.random.default_rng(self.p.seed)
            self.operator = Operator(self.sim, OperatorConfig(), rng)
            self.teleop_pub = self.create_publisher(twist, self.p.cmd_topic, 10)
            self.create_timer(1.0 / self.p.operator_rate_hz, self.on_operator)
        self.get_logger().info(f"arena {self.p.seed}: {self.sim.instruction}")

    def stamp(self) -> Time:
        """Now, on the clock this bridge publishes: sim time with ``publish_clock``."""
        if self.clock_pub is None:
            return self.get_clock().now().to_msg()
        ns = self.sim.time_ns
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def on_cmd(self, msg: Any) -> None:
        linear, angular = velocity_of(msg)
        if not (math.isfinite(linear) and math.isfinite(angular)):
            self.get_logger().error(f"ignoring a non-finite command ({linear}, {angular})")
            return
        self.command, self.command_at = (linear, angular), time.monotonic()
        if self.episode is None and self.p.time_limit_s > 0:
            pose = self.sim.pose()
            self.episode = {
                "started_ns": self.sim.time_ns,
                "time_s": 0.0,
                "outcome": None,
                "stopped_at": None,
                "collision_ticks": 0,
                "trajectory": [[pose.x, pose.y, pose.yaw]],
            }

    def on_diagnostics(self, msg: String) -> None:
        try:
            self.command_reason = json.loads(msg.data).get("command_reason", "")
        except (ValueError, AttributeError):
            self.get_logger().error(f"{DIAGNOSTICS_TOPIC}: not a JSON object: {msg.data[:80]!r}")

    def judge_tick(self) -> None:
        """One control tick of the episode: the success rule, collisions, the time limit."""
        episode = self.episode
        assert episode is not None and episode["outcome"] is None
        pose = self.sim.pose()
        previous = episode["trajectory"][-1]
        episode["trajectory"].append([pose.x, pose.y, pose.yaw])
        episode["time_s"] = (self.sim.time_ns - episode["started_ns"]) / 1e9
        episode["collision_ticks"] += self.sim.in_collision()
        stopped = self.command_reason == "stop"
        moved = max(abs(a - b) for a, b in zip((pose.x, pose.y, pose.yaw), previous, strict=True))
        zone = self.sim.zone_colour() if stopped else None
        outcome = self.judge.tick(stopped, zone, self.sim.reached_target(), moved)
        episode["stopped_at"] = self.judge.stopped_at
        if outcome is None and episode["time_s"] >= self.p.time_limit_s:
            outcome = "timeout"
        if outcome is not None:
            episode["outcome"] = outcome
            self.get_logger().info(f"episode over: {outcome} after {episode['time_s']:.1f} s")
            self.on_status()

    def next_tick_ns(self) -> int | None:
        """Sim time of the episode's next judged tick (its trajectory has a pose per tick,
        after the first command's); None outside an episode."""
        episode = self.episode
        if episode is None or episode["outcome"] is not None:
            return None
        return episode["started_ns"] + len(episode["trajectory"]) * JUDGE_PERIOD_NS

    def on_physics(self) -> None:
        """Advance sim time to the wall time since start, stopping at each judged tick (the
        tick falls on the physics step that reaches it)."""
        timestep_ns = round(self.sim.config.timestep_s * 1e9)
        wall_ns = round((time.monotonic() - self.started) * 1e9)
        began_ns = self.sim.time_ns
        while True:
            tick_ns = self.next_tick_ns()
            if tick_ns is not None and tick_ns - self.sim.time_ns < timestep_ns:
                self.judge_tick()  # adds a pose, so the next tick is a period on, or ends it
                continue
            until_ns = wall_ns if tick_ns is None else min(wall_ns, tick_ns)
            if until_ns - self.sim.time_ns < timestep_ns:
                break
            stale = time.monotonic() - self.command_at > self.p.cmd_timeout_s
            over = self.episode is not None and self.episode["outcome"] is not None
            linear, angular = (0.0, 0.0) if stale or over else self.command
            steps = (until_ns - self.sim.time_ns) // timestep_ns
            self.sim.step(linear, angular, steps * self.sim.config.timestep_s)
        if self.sim.time_ns > began_ns:
            self.collisions += self.sim.in_collision()
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=self.stamp()))

    def on_camera(self) -> None:
        msg = rgb_to_image(self.sim.render(), Image())
        msg.header.stamp = self.stamp()
        msg.header.frame_id = "camera"
        self.image_pub.publish(msg)

    def on_odom(self) -> None:
        pose = self.sim.pose()
        linear, angular = self.sim.velocity()
        msg = Odometry()
        msg.header.stamp = self.stamp()
        msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
        msg.pose.pose.position.x, msg.pose.pose.position.y = pose.x, pose.y
        msg.pose.pose.orientation.z = math.sin(pose.yaw / 2)
        msg.pose.pose.orientation.w = math.cos(pose.yaw / 2)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = linear, angular
        self.odom_pub.publish(msg)

    def on_status(self) -> None:
        pose = self.sim.pose()
        status = {
            "sim_time_s": self.sim.time_s,
            "pose": [pose.x, pose.y, pose.yaw],
            "distance_to_target_m": self.sim.distance_to_target(),
            "reached_target": self.sim.reached_target(),
            "collision_steps": self.collisions,
            "instruction": self.sim.instruction,
        }
        if self.episode is not None:
            over = self.episode["outcome"] is not None
            status["episode"] = {
                key: value
                for key, value in self.episode.items()
                if key != "trajectory" or over  # the trajectory only once the episode is over
            }
        self.status_pub.publish(String(data=json.dumps(status)))

    def on_operator(self) -> None:
        msg = velocity_message(*self.operator.command(), self.p.stamped, self.stamp())
        self.teleop_pub.publish(msg)

    def shutdown(self) -> None:
        self.sim.close()


def main(argv: Sequence[str] | None = None) -> None:
    run_node(SimBridge, argv)


if __name__ == "__main__":
    main()
