"""``litevla-capture``: record teleoperation (camera + ``/cmd_vel``) as a LiteVLA episode.

Each frame and command goes straight to the crash-safe
:class:`~litevla.data.recorder.EpisodeRecorder`, stamped with the frame's header stamp and the
command's arrival time (a plain ``Twist`` has no stamp; a ``TwistStamped`` uses its own), both
on the ROS clock. A SIGKILL loses at most the frame being written; ``litevla data prepare``
reads the episode as the recorder left it. ``litevla data prepare DATASET`` synchronises and
labels afterwards.

Parameters: ``dataset`` (root folder; each run adds ``episodes/episode_NNNNNN``),
``instruction``, ``image_topic``, ``compressed``, ``cmd_topic``, ``stamped``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from litevla.ros import keep_discovery_local

PARAMETERS: dict[str, Any] = {
    "dataset": "runs/data/robot",
    "instruction": "drive to the red cylinder",
    "image_topic": "/camera/image_raw",
    "compressed": False,
    "cmd_topic": "/cmd_vel",
    "stamped": False,
}


def main(argv: Sequence[str] | None = None) -> None:
    keep_discovery_local()
    import rclpy
    from geometry_msgs.msg import Twist, TwistStamped
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import CompressedImage, Image

    from litevla.data.recorder import EpisodeRecorder, next_episode_dir
    from litevla.ros.convert import (
        FrameError,
        compressed_to_rgb,
        image_to_rgb,
        stamp_ns,
        velocity_of,
    )

    class CaptureNode(Node):
        def __init__(self) -> None:
            super().__init__("litevla_capture")
            self.p = {k: self.declare_parameter(k, v).value for k, v in PARAMETERS.items()}
            episode = next_episode_dir(Path(self.p["dataset"]))
            self.recorder = EpisodeRecorder(
                episode,
                {"source": "ros", "instruction": self.p["instruction"]},
            )
            self.stamped = self.p["stamped"]
            self.decode = compressed_to_rgb if self.p["compressed"] else image_to_rgb
            image_type = CompressedImage if self.p["compressed"] else Image
            self.create_subscription(
                image_type, self.p["image_topic"], self.on_frame, qos_profile_sensor_data
            )
            twist_type = TwistStamped if self.stamped else Twist
            self.create_subscription(twist_type, self.p["cmd_topic"], self.on_cmd, 50)
            self.get_logger().info(f"recording into {episode}")

        def on_frame(self, msg: Any) -> None:
            try:
                frame = self.decode(msg)
            except FrameError as error:
                self.get_logger().error(f"skipping a frame: {error}")
                return
            self.recorder.add_frame(frame, stamp_ns(msg.header.stamp))

        def on_cmd(self, msg: Any) -> None:
            now = self.get_clock().now().nanoseconds
            stamp = stamp_ns(msg.header.stamp) if self.stamped else now
            try:
                self.recorder.add_command(*velocity_of(msg), stamp)
            except ValueError as error:
                self.get_logger().error(f"skipping a command: {error}")

    rclpy.init(args=argv)
    node = CaptureNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.recorder.close()
        node.get_logger().info(f"closed {node.recorder.episode_dir}")
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
