"""What every LiteVLA node does the same way: start, spin, stop; parameters; camera and twists."""

from __future__ import annotations

import faulthandler
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import fields
from functools import partial
from typing import Any, TypeVar

import numpy as np
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import CompressedImage, Image

from litevla.ros import keep_discovery_local
from litevla.ros.convert import compressed_to_rgb, image_to_rgb
from litevla.ros.parameters import apply_changes

P = TypeVar("P")
N = TypeVar("N", bound=Node)
STOP_POLL_S = 0.1
"""Longest a spinning node takes to notice SIGINT or SIGTERM (s)."""


class StartError(RuntimeError):
    """A node cannot start as configured; the message says what to change. Exits with 2."""


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def run_node(make_node: Callable[[], N], argv: Sequence[str] | None) -> None:
    """Spin ``make_node()`` until Ctrl-C or SIGTERM, then ``node.shutdown()`` and tear down.

    rclpy's own signal handlers would shut the context down first, so that ``shutdown`` could
    not publish anymore (no last zero velocity); here SIGINT and SIGTERM only stop the spin.
    While the node starts (a model load can take minutes) they interrupt it; once it spins they
    only set a flag that the spin loop reads between callbacks, because an exception raised
    inside rclpy's C++ (taking a message) comes out as a RuntimeError and a traceback instead.
    Parameters that fail validation and other :class:`StartError` end the process with one
    line that names the problem, not a traceback. ``kill -USR1 PID`` prints every thread's
    Python stack to stderr, for a node that seems stuck (at start, a model load or warm-up).
    """
    keep_discovery_local()
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    for signum in (signal.SIGINT, signal.SIGTERM):  # SIGINT too: a shell may start us ignoring it
        signal.signal(signum, _interrupt)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = make_node()
    except (StartError, ValueError) as error:
        rclpy.logging.get_logger("litevla").fatal(f"cannot start: {error}")
        rclpy.try_shutdown()
        sys.exit(2)
    except KeyboardInterrupt:
        rclpy.try_shutdown()
        return
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda signum, frame: stop.set())
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop.is_set():
            executor.spin_once(timeout_sec=STOP_POLL_S)
    finally:
        node.shutdown()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def declare_parameters(node: Node, kind: type[P]) -> P:
    """Declare ``kind``'s fields as ROS parameters; their values, validated by ``kind``."""
    return kind(**{f.name: node.declare_parameter(f.name, f.default).value for f in fields(kind)})


def watch_parameters(
    node: Node,
    current: Callable[[], P],
    apply: Callable[[P], str],
    read_only: Sequence[str] = (),
) -> None:
    """Apply a runtime ``set_parameters`` through :func:`apply_changes` or refuse it.

    ``apply`` installs the new parameters and returns ``""``, or returns why it cannot (the
    change is then refused). ``read_only`` names parameters rclpy declares itself (e.g.
    ``use_sim_time``) that this node cannot change while running.
    """
    names = {f.name for f in fields(current())}

    def on_set(parameters: list[Any]) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name in read_only:
                reason = f"{parameter.name} cannot change while the node runs; restart it"
                return SetParametersResult(successful=False, reason=reason)
        changes = {p.name: p.value for p in parameters if p.name in names}
        if not changes:
            return SetParametersResult(successful=True)
        updated, reason = apply_changes(current(), changes)
        reason = reason or apply(updated)
        if reason:
            node.get_logger().warning(f"refused setting {', '.join(changes)}: {reason}")
        else:
            node.get_logger().info(f"applied {changes}")
        return SetParametersResult(successful=not reason, reason=reason)

    node.add_on_set_parameters_callback(on_set)


class Throttle:
    """At most one log line per ``kind`` every ``period_s`` (the counters keep the rest)."""

    def __init__(self, log: Callable[[str], Any], period_s: float = 5.0) -> None:
        self.log, self.period_s = log, period_s
        self._last: dict[str, float] = {}

    def __call__(self, kind: str, text: str) -> None:
        now = time.monotonic()
        if now - self._last.get(kind, -float("inf")) >= self.period_s:
            self._last[kind] = now
            self.log(text)


def frame_type(compressed: bool) -> type:
    return CompressedImage if compressed else Image


def frame_decoder(compressed: bool, max_pixels: int) -> Callable[[Any], np.ndarray]:
    """The decoder for the frames :func:`subscribe_frames` delivers (raises FrameError)."""
    return partial(compressed_to_rgb if compressed else image_to_rgb, max_pixels=max_pixels)


def subscribe_frames(
    node: Node, topic: str, compressed: bool, on_msg: Callable[[Any], None]
) -> QoSProfile:
    """Undecoded camera messages (SensorDataQoS); the QoS used, to name it in warnings."""
    node.create_subscription(frame_type(compressed), topic, on_msg, qos_profile_sensor_data)
    return qos_profile_sensor_data


def describe_qos(qos: QoSProfile) -> str:
    """``reliable, volatile, depth 10`` for a message that says what a subscription expects."""
    return f"{qos.reliability.name.lower()}, {qos.durability.name.lower()}, depth {qos.depth}"


def twist_type(stamped: bool) -> type:
    """``TwistStamped`` (TurtleBot 4 on Jazzy) or plain ``Twist``."""
    from geometry_msgs.msg import Twist, TwistStamped

    return TwistStamped if stamped else Twist
