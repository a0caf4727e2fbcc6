"""What every LiteVLA node does the same way: start, spin, stop; camera and twist topics."""

from __future__ import annotations

import signal
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from litevla.ros import keep_discovery_local


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def run_node(
    make_node: Callable[[], Any], argv: Sequence[str] | None, on_exit: Callable[[Any], None]
) -> None:
    """Spin ``make_node()`` until Ctrl-C or SIGTERM, then ``on_exit(node)`` and tear down.

    rclpy's own signal handlers would shut the context down first, so that ``on_exit`` could
    not publish anymore (no last zero velocity); here SIGINT and SIGTERM only stop the spin.
    """
    keep_discovery_local()
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    for signum in (signal.SIGINT, signal.SIGTERM):  # SIGINT too: a shell may start us ignoring it
        signal.signal(signum, _interrupt)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = make_node()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        on_exit(node)
        node.destroy_node()
        rclpy.try_shutdown()


def subscribe_frames(
    node: Any, topic: str, compressed: bool, on_frame: Callable[[np.ndarray, Any], None]
) -> None:
    """Camera frames (raw or compressed, SensorDataQoS) as RGB arrays with their message.

    A frame that does not decode is logged and skipped, never guessed at.
    """
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import CompressedImage, Image

    from litevla.ros.convert import FrameError, compressed_to_rgb, image_to_rgb

    decode = compressed_to_rgb if compressed else image_to_rgb

    def receive(msg: Any) -> None:
        try:
            frame = decode(msg)
        except FrameError as error:
            node.get_logger().error(f"skipping a frame: {error}")
            return
        on_frame(frame, msg)

    kind = CompressedImage if compressed else Image
    node.create_subscription(kind, topic, receive, qos_profile_sensor_data)


def twist_type(stamped: bool) -> type:
    """``TwistStamped`` (TurtleBot 4 on Jazzy) or plain ``Twist``."""
    from geometry_msgs.msg import Twist, TwistStamped

    return TwistStamped if stamped else Twist
