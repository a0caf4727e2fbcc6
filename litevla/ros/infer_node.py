"""``litevla-infer``: camera frames in, action text and velocity commands out.

A worker thread always infers on the newest frame (older ones are dropped, never queued) and
hands each prediction to the :class:`~litevla.control.ChunkExecutor`; a timer publishes the
executor's command at ``control_rate_hz``. The watchdog is the executor's: a stalled, crashed or
garbled policy gives zero velocity.

Parameters (``--ros-args -p name:=value`` or ``--params-file``): ``backend`` (a LiteVLA backend,
or ``package.module:factory`` taking a PolicyConfig), ``checkpoint``, ``instruction``,
``image_topic``, ``compressed``, ``cmd_topic``, ``stamped`` (TwistStamped, as TurtleBot 4 on
Jazzy expects), ``control_rate_hz``, ``stale_timeout_s``, ``max_linear_mps``,
``max_angular_radps``, ``max_duration_s``, ``threads``, ``image_size``.
"""

from __future__ import annotations

import importlib
import json
import threading
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from litevla.actions import SafetyLimits
from litevla.control import ChunkExecutor, ExecutorConfig
from litevla.policy import Policy
from litevla.runtime import BACKENDS, PolicyConfig, load_policy

TIMING_TOPIC = "/litevla/timing"
"""JSON per query: the frame's stamp, when the action was decided, latency, parsed."""
PARAMETERS: dict[str, Any] = {
    "backend": "gguf",
    "checkpoint": "runs/edge/tiny_sim",
    "instruction": "drive to the red cylinder",
    "image_topic": "/camera/image_raw",
    "compressed": False,
    "cmd_topic": "/cmd_vel",
    "stamped": False,
    "action_topic": "/litevla/action",
    "control_rate_hz": ExecutorConfig.control_rate_hz,
    "stale_timeout_s": ExecutorConfig.stale_timeout_s,
    "max_linear_mps": SafetyLimits.max_linear_mps,
    "max_angular_radps": SafetyLimits.max_angular_radps,
    "max_duration_s": SafetyLimits.max_duration_s,
    "threads": 0,
    "image_size": 0,
}


def make_policy(backend: str, config: PolicyConfig) -> Policy:
    """A LiteVLA backend by name, or any factory given as ``package.module:callable``."""
    if backend in BACKENDS:
        return load_policy(replace(config, backend=backend))
    module, separator, name = backend.partition(":")
    if not separator:
        raise ValueError(f"backend {backend!r} is neither one of {BACKENDS} nor module:callable")
    return getattr(importlib.import_module(module), name)(config)


def main(argv: Sequence[str] | None = None) -> None:
    from rclpy.duration import Duration
    from rclpy.node import Node
    from std_msgs.msg import String

    from litevla.ros.convert import stamp_ns, velocity_message
    from litevla.ros.node import run_node, subscribe_frames, twist_type

    class InferNode(Node):
        def __init__(self) -> None:
            super().__init__("litevla_infer")
            self.p = {k: self.declare_parameter(k, v).value for k, v in PARAMETERS.items()}
            limits = SafetyLimits(
                self.p["max_linear_mps"], self.p["max_angular_radps"], self.p["max_duration_s"]
            )
            config = PolicyConfig(
                checkpoint=Path(self.p["checkpoint"]),
                threads=self.p["threads"],
                image_size=self.p["image_size"],
                limits=limits,
            )
            self.policy = make_policy(self.p["backend"], config)
            self.executor_ = ChunkExecutor(
                ExecutorConfig(self.p["control_rate_hz"], self.p["stale_timeout_s"], limits)
            )
            self.stamped = self.p["stamped"]
            self.cmd_pub = self.create_publisher(twist_type(self.stamped), self.p["cmd_topic"], 10)
            self.action_pub = self.create_publisher(String, self.p["action_topic"], 10)
            self.timing_pub = self.create_publisher(String, TIMING_TOPIC, 10)
            subscribe_frames(self, self.p["image_topic"], self.p["compressed"], self.on_frame)
            self.newest: tuple[Any, Any, float] | None = None
            self.fresh = threading.Condition()
            self.running = True
            self.worker = threading.Thread(target=self.infer_forever, daemon=True)
            self.worker.start()
            self.create_timer(1.0 / self.p["control_rate_hz"], self.on_control_tick)
            self.get_logger().info(
                f"{self.p['backend']} policy on {self.p['image_topic']} -> {self.p['cmd_topic']}"
            )

        def on_frame(self, frame: Any, msg: Any) -> None:
            with self.fresh:
                # a frame not yet taken is replaced: stale frames drop
                self.newest = frame, msg, self.executor_.clock()
                self.fresh.notify()

        def infer_forever(self) -> None:
            while self.running:
                with self.fresh:
                    while self.newest is None and self.running:
                        self.fresh.wait(0.1)
                    taken, self.newest = self.newest, None
                if taken is None:
                    continue
                frame, msg, received = taken
                began = time.monotonic()
                try:
                    prediction = self.policy.predict(frame, self.p["instruction"])
                except Exception as error:  # any policy failure must stop the robot
                    self.executor_.fault(f"{type(error).__name__}: {error}")
                    self.get_logger().error(f"policy failed, stopping: {error!r}")
                    continue
                self.executor_.submit(prediction, received)
                if not self.running:  # shut down while the query ran
                    return
                self.action_pub.publish(String(data=prediction.text))
                latency = time.monotonic() - began
                timing = {
                    "frame_stamp_ns": stamp_ns(msg.header.stamp),
                    "decided_ns": self.get_clock().now().nanoseconds,
                    "latency_s": latency,
                    "parsed": prediction.parsed,
                }
                self.timing_pub.publish(String(data=json.dumps(timing)))
                status = "" if prediction.parsed else f" (NOT PARSED, stopping: {prediction.error})"
                self.get_logger().info(f"{prediction.text!r} in {latency * 1000:.0f} ms{status}")

        def on_control_tick(self) -> None:
            command = self.executor_.command()
            stamp = self.get_clock().now().to_msg()
            self.cmd_pub.publish(
                velocity_message(command.linear_x, command.angular_z, self.stamped, stamp)
            )

    def stop(node: InferNode) -> None:
        node.running = False
        node.executor_.close()  # a query finishing now cannot move the robot any more
        node.on_control_tick()  # the last command is zero velocity, delivered before teardown
        node.cmd_pub.wait_for_all_acked(Duration(seconds=1.0))
        node.worker.join(timeout=3)  # let a running query finish before teardown

    run_node(InferNode, argv, stop)


if __name__ == "__main__":
    main()
