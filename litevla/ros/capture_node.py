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

PARAMETERS: dict[str, Any] = {
    "dataset": "runs/data/robot",
    "instruction": "drive to the red cylinder",
    "image_topic": "/camera/image_raw",
    "compressed": False,
    "cmd_topic": "/cmd_vel",
    "stamped": False,
}


def main(argv: Sequence[str] | None = None) -> None:
    from rclpy.node import Node

    from litevla.data.recorder import EpisodeRecorder, next_episode_dir
    from litevla.ros.convert import stamp_ns, velocity_of
    from litevla.ros.node import run_node, subscribe_frames, twist_type

    class CaptureNode(Node):
        def __init__(self) -> None:
            super().__init__("litevla_capture")
            self.p = {k: self.declare_parameter(k, v).value for k, v in PARAMETERS.items()}
            episode = next_episode_dir(Path(self.p["dataset"]))
            self.recorder = EpisodeRecorder(
                episode, {"source": "ros", "instruction": self.p["instruction"]}
            )
            self.stamped = self.p["stamped"]
            subscribe_frames(self, self.p["image_topic"], self.p["compressed"], self.on_frame)
            self.create_subscription(twist_type(self.stamped), self.p["cmd_topic"], self.on_cmd, 50)
            self.get_logger().info(f"recording into {episode}")

        def on_frame(self, frame: Any, msg: Any) -> None:
            self.recorder.add_frame(frame, stamp_ns(msg.header.stamp))

        def on_cmd(self, msg: Any) -> None:
            now = self.get_clock().now().nanoseconds
            stamp = stamp_ns(msg.header.stamp) if self.stamped else now
            try:
                self.recorder.add_command(*velocity_of(msg), stamp)
            except ValueError as error:
                self.get_logger().error(f"skipping a command: {error}")

    def close(node: CaptureNode) -> None:
        node.recorder.close()
        node.get_logger().info(f"closed {node.recorder.episode_dir}")

    run_node(CaptureNode, argv, close)


if __name__ == "__main__":
    main()
