"""``litevla-sim-bridge``: the MuJoCo TurtleBot as a ROS 2 robot.

Publishes camera frames (``sensor_msgs/Image``, rgb8, SensorDataQoS) and ``nav_msgs/Odometry``
at realistic rates, and drives the base from ``/cmd_vel`` (``Twist`` or ``TwistStamped``). Like
a real base it stops when commands stop arriving for ``cmd_timeout_s``. Physics runs in real
time: each tick advances sim time to the wall time elapsed since start.

With ``operator:=true`` it also runs the scripted operator as a teleop publisher on the command
topic, so ``litevla-capture`` records exactly as it would on a robot. ``/litevla/sim_status``
carries JSON (pose, distance to the target, reached, collisions) for tests and scripts.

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
from litevla.ros.parameters import STATUS_TOPIC, SimBridgeParameters
from litevla.sim.operator import Operator, OperatorConfig
from litevla.sim.robot import TurtleBotSim
from litevla.sim.world import SimConfig


class SimBridge(Node):
    def __init__(self) -> None:
        super().__init__("litevla_sim_bridge")
        self.p = declare_parameters(self, SimBridgeParameters)
        watch_parameters(self, lambda: self.p, lambda updated: "")
        self.sim = TurtleBotSim(self.p.seed, SimConfig())
        self.command = (0.0, 0.0)
        self.command_at = -math.inf
        self.collisions = 0
        self.started = time.monotonic()
        twist = twist_type(self.p.stamped)
        self.create_subscription(twist, self.p.cmd_topic, self.on_cmd, 10)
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

    def on_physics(self) -> None:
        stale = time.monotonic() - self.command_at > self.p.cmd_timeout_s
        linear, angular = (0.0, 0.0) if stale else self.command
        behind = (time.monotonic() - self.started) - self.sim.time_s
        timestep = self.sim.config.timestep_s
        if behind >= timestep:
            self.sim.step(linear, angular, math.floor(behind / timestep) * timestep)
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
