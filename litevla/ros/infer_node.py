"""``litevla-infer``: camera frames in, action text and velocity commands out.

A :class:`~litevla.ros.worker.NewestFrameWorker` thread queries the policy on the newest frame
the :class:`~litevla.control.ChunkExecutor` wants and submits each answer with its frame's
header stamp; a timer publishes the executor's command at ``control_rate_hz``. Timer, executor
and stamps share the node's clock (``use_sim_time:=true`` puts all three on ``/clock``; a node
asked to but hearing no ``/clock`` refuses to start). The watchdog is the executor's: a
stalled, crashed or garbled policy gives zero velocity.

At start one warm-up query measures the backend's latency; ``stale_timeout_s`` and
``max_frame_age_s`` must exceed it (0 derives them from it), else the node refuses to start
and names both numbers.

The operator's override is ``/litevla/enable`` (``std_msgs/Bool``, reliable, transient local):
``false`` gives zero velocity from the next control tick and no motion until ``true``; the
state at start is ``enabled_at_start`` (default true; a latched ``false`` published earlier
wins). Behind twist_mux, publish on a topic of its own at a priority below teleop (see
``docs/ros.md``).

The task is ``/litevla/instruction`` (``std_msgs/String``, reliable, transient local), or the
``instruction`` parameter until one arrives: a new one stops the chunk planned for the old, and
the next query asks it. One that is empty, too long, not UTF-8 or holds control characters is
refused with one log line naming why, and the robot stands still until a valid one arrives.
Parameters: :class:`~litevla.ros.parameters.InferParameters`.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, replace
from typing import Any

from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool, String

from litevla.control import ChunkExecutor, Command
from litevla.ros.convert import stamp_ns, string_from_cdr, velocity_message
from litevla.ros.node import (
    StartError,
    Throttle,
    declare_parameters,
    frame_decoder,
    run_node,
    subscribe_frames,
    twist_type,
    watch_parameters,
)
from litevla.ros.parameters import (
    DIAGNOSTICS_TOPIC,
    ENABLE_TOPIC,
    INSTRUCTION_TOPIC,
    TIMING_TOPIC,
    InferParameters,
    check_instruction,
    make_policy,
)
from litevla.ros.worker import NewestFrameWorker, Query, warm_up

ENABLE_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
CLOCK_WAIT_S = 10.0
"""How long a node with ``use_sim_time`` waits for a first ``/clock`` message at start."""
ENABLE_WAIT_S = 4.0
"""How long the node listens for a publisher of ``/litevla/enable`` before it takes any frame:
an earlier ``false`` must win before a first query can move, and a participant whose first
announcements were missed is found at its next one (Fast DDS: every 3 s)."""
LATCHED_WAIT_S = 8.0
"""How long it waits for the latched state of a publisher it has found: a reliable writer whose
first send crossed the match resends at its next heartbeat (Fast DDS: every 3 s)."""


class InferNode(Node):
    def __init__(self, **node_options: Any) -> None:
        """``node_options`` go to rclpy's ``Node`` (a context, parameter overrides)."""
        super().__init__("litevla_infer", **node_options)
        self.p = declare_parameters(self, InferParameters)
        self.use_sim_time = self.get_parameter("use_sim_time").value
        if self.use_sim_time:
            self._wait_for_clock()
        log = self.get_logger()
        log.info(f"loading the {self.p.backend} policy from {self.p.checkpoint}")
        self.policy = make_policy(self.p.backend, self.p.policy_config())
        self.loaded_limits = self.p.limits()
        log.info("warm-up query (it measures the latency the limits must exceed)")
        self.latency_s = warm_up(self.policy, self.p.instruction)
        try:
            config = self.p.executor_config(self.latency_s)
        except ValueError as error:
            raise StartError(f"the warm-up query took {self.latency_s:.2f} s: {error}") from error
        self.executor_ = ChunkExecutor(config, self.now_s)
        self.warn = Throttle(self.get_logger().warning)
        self.worker = NewestFrameWorker(
            self.policy,
            self.executor_,
            frame_decoder(self.p.compressed, self.p.max_frame_pixels),
            self.p.instruction,
            self.now_s,
            config.max_frame_age_s,
            self.on_query,
            self.on_worker_warning,
        )
        self.worker.set_enabled(self.p.enabled_at_start)
        self.last_reason = "idle"
        self.cmd_pub = self.create_publisher(twist_type(self.p.stamped), self.p.cmd_topic, 10)
        self.action_pub = self.create_publisher(String, self.p.action_topic, 10)
        self.timing_pub = self.create_publisher(String, TIMING_TOPIC, 10)
        self.diagnostics_pub = self.create_publisher(String, DIAGNOSTICS_TOPIC, 10)
        self.create_subscription(Bool, ENABLE_TOPIC, self.on_enable, ENABLE_QOS)
        # raw: the node decodes the text itself, so bytes that are not UTF-8 are refused here
        self.create_subscription(
            String, INSTRUCTION_TOPIC, self.on_instruction, ENABLE_QOS, raw=True
        )
        self._receive_latched_enable()
        subscribe_frames(self, self.p.image_topic, self.p.compressed, self.on_frame)
        watch_parameters(self, lambda: self.p, self.apply_parameters, read_only=["use_sim_time"])
        self.thread = threading.Thread(target=self.worker.run, daemon=True)
        self.thread.start()
        self.create_timer(1.0 / self.p.control_rate_hz, self.on_control_tick)
        self.create_timer(1.0, self.on_diagnostics)
        self.get_logger().info(
            f"{self.p.backend} policy on {self.p.image_topic} -> {self.p.cmd_topic}; "
            f"warm-up query {self.latency_s:.2f} s, stale_timeout_s {config.stale_timeout_s:.2f}, "
            f"max_frame_age_s {config.max_frame_age_s:.2f}, execution {config.execution}, "
            f"{'enabled' if self.worker.enabled else 'DISABLED'} until {ENABLE_TOPIC} says "
            f"otherwise, {'sim' if self.use_sim_time else 'system'} time"
        )

    def now_s(self) -> float:
        """The node's clock in seconds: the one the timer, executor and stamps share."""
        return self.get_clock().now().nanoseconds / 1e9

    def _spin_while(self, waiting: Callable[[], bool]) -> None:
        """Run this node's callbacks, on its own context, while ``waiting()``: a start-up wait."""
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self)
        try:
            while waiting():
                executor.spin_once(timeout_sec=0.1)
        finally:
            executor.remove_node(self)
            executor.shutdown()

    def _wait_for_clock(self) -> None:
        deadline = time.monotonic() + CLOCK_WAIT_S

        def waiting() -> bool:
            if time.monotonic() > deadline:
                raise StartError(
                    f"use_sim_time is true but no /clock message arrived in {CLOCK_WAIT_S:.0f} "
                    "s; start the simulator with its clock (litevla-sim-bridge "
                    "publish_clock:=true) or set use_sim_time:=false"
                )
            return self.get_clock().now().nanoseconds == 0

        self._spin_while(waiting)

    def _receive_latched_enable(self) -> None:
        self.enable_received = False
        started = time.monotonic()

        def waiting() -> bool:
            found = self.count_publishers(ENABLE_TOPIC) > 0
            if time.monotonic() - started <= (LATCHED_WAIT_S if found else ENABLE_WAIT_S):
                return not self.enable_received
            if found and not self.enable_received:
                self.get_logger().warning(
                    f"{ENABLE_TOPIC} has a publisher but no state arrived in "
                    f"{LATCHED_WAIT_S:.0f} s; starting "
                    f"{'enabled' if self.worker.enabled else 'DISABLED'}"
                )
            return False

        self._spin_while(waiting)

    def on_frame(self, msg: Any) -> None:
        self.worker.offer(msg, stamp_ns(msg.header.stamp) / 1e9)

    def on_enable(self, msg: Bool) -> None:
        self.enable_received = True
        if msg.data != self.worker.enabled:
            self.worker.set_enabled(msg.data)
            state = "enabled: moving again" if msg.data else "DISABLED by the operator: stopped"
            self.get_logger().warning(f"{ENABLE_TOPIC}: {state}")

    def on_instruction(self, raw: bytes) -> None:
        try:
            instruction = check_instruction(string_from_cdr(raw))
        except ValueError as error:
            self.get_logger().error(
                f"{INSTRUCTION_TOPIC}: refused, {error}; standing still until a valid one arrives"
            )
            self.worker.set_instruction(None)
            return
        if instruction != self.worker.instruction:
            self.worker.set_instruction(instruction)
            self.get_logger().info(f"{INSTRUCTION_TOPIC}: now {instruction!r}")

    def on_worker_warning(self, kind: str, text: str) -> None:
        if kind == "policy_errors":
            self.get_logger().error(text)  # every one: each stops the robot
        else:
            self.warn(kind, text)

    def on_query(self, query: Query) -> None:
        prediction = query.prediction
        self.action_pub.publish(String(data=prediction.text))
        timing = {
            "frame_stamp_ns": round(query.frame_time_s * 1e9),
            "decided_ns": round(query.decided_s * 1e9),
            "frame_age_s": query.frame_age_s,
            "latency_s": query.latency_s,
            "parsed": prediction.parsed,
            "executed": query.executed,
            "execution": self.executor_.config.execution,
        }
        self.timing_pub.publish(String(data=json.dumps(timing)))
        status = "" if prediction.parsed else f" (NOT PARSED, stopping: {prediction.error})"
        if not query.executed:
            status += f" (DISCARDED: frame {query.frame_age_s:.2f} s old)"
        self.get_logger().info(f"{prediction.text!r} in {query.latency_s * 1000:.0f} ms{status}")

    def on_control_tick(self) -> None:
        enabled = self.worker.enabled
        command = self.executor_.command() if enabled else Command(0.0, 0.0, "disabled")
        changed, self.last_reason = command.reason != self.last_reason, command.reason
        stamp = self.get_clock().now().to_msg()
        msg = velocity_message(command.linear_x, command.angular_z, self.p.stamped, stamp)
        self.cmd_pub.publish(msg)
        if changed:  # why the robot does what it does, as it changes (a judge reads the stops)
            self.on_diagnostics()

    def on_diagnostics(self) -> None:
        diagnostics = {
            **self.worker.counts,
            "discarded_predictions": self.executor_.discarded,
            "enabled": self.worker.enabled,
            "instruction": self.worker.instruction,
            "execution": self.executor_.config.execution,
            "command_reason": self.last_reason,
            "warm_up_latency_s": self.latency_s,
            "stale_timeout_s": self.executor_.config.stale_timeout_s,
            "max_frame_age_s": self.worker.max_frame_age_s,
        }
        self.diagnostics_pub.publish(String(data=json.dumps(diagnostics)))

    def apply_parameters(self, updated: InferParameters) -> str:
        """Install runtime changes (instruction, lower limits); why not, if they cannot be."""
        limits = updated.limits()
        loaded = asdict(self.loaded_limits)
        raised = [name for name, value in asdict(limits).items() if value > loaded[name]]
        if raised:
            return (
                f"{', '.join(raised)} above the value the policy was loaded with "
                f"({', '.join(f'{n}={loaded[n]}' for n in raised)}) takes a restart"
            )
        if limits != self.executor_.config.limits:
            self.executor_.config = replace(self.executor_.config, limits=limits)
            self.executor_.fault("limits changed")  # the next chunk is checked against them
        if updated.instruction != self.p.instruction:
            self.worker.set_instruction(updated.instruction)
        self.p = updated
        return ""

    def shutdown(self) -> None:
        self.worker.stop()
        self.executor_.close()  # a query finishing now cannot move the robot any more
        self.on_control_tick()  # the last command is zero velocity, delivered before teardown
        self.cmd_pub.wait_for_all_acked(Duration(seconds=1.0))
        self.thread.join(timeout=3)  # let a running query finish before teardown


def main(argv: Sequence[str] | None = None) -> None:
    run_node(InferNode, argv)


if __name__ == "__main__":
    main()
