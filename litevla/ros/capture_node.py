"""``litevla-capture``: record teleoperation (camera + ``/cmd_vel``) as a LiteVLA episode.

Each frame and command goes straight to the crash-safe
:class:`~litevla.data.recorder.EpisodeRecorder`, stamped with the frame's header stamp and the
command's arrival time (a plain ``Twist`` has no stamp; a ``TwistStamped`` uses its own), both
on the ROS clock. A zero stamp (a driver that does not stamp) falls back to the arrival time,
with a warning. A SIGKILL loses at most the frame being written; ``litevla data prepare
DATASET`` synchronises and labels afterwards. A write that fails (a full disk) ends the
recording with one error that names the episode and what it keeps; the node stays up, records
nothing more and says so, so that nothing else on the robot goes down with it.

Recording nothing is the silent failure of a capture: a topic name, message type or QoS that
does not match the publisher's. A topic silent for ``silence_warning_s`` is warned about with
the topic, type and QoS this node expects. Parameters:
:class:`~litevla.ros.parameters.CaptureParameters`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rclpy.node import Node

from litevla.data.recorder import EpisodeRecorder, RecordingError, next_episode_dir
from litevla.ros.convert import FrameError, stamp_ns, velocity_of
from litevla.ros.node import (
    Throttle,
    declare_parameters,
    describe_qos,
    frame_decoder,
    frame_type,
    run_node,
    subscribe_frames,
    twist_type,
    watch_parameters,
)
from litevla.ros.parameters import CaptureParameters

CMD_QOS_DEPTH = 50


class CaptureNode(Node):
    def __init__(self) -> None:
        super().__init__("litevla_capture")
        self.p = declare_parameters(self, CaptureParameters)
        watch_parameters(self, lambda: self.p, lambda updated: "")
        episode = next_episode_dir(Path(self.p.dataset))
        self.recorder = EpisodeRecorder(
            episode, {"source": "ros", "instruction": self.p.instruction}
        )
        self.decode = frame_decoder(self.p.compressed, self.p.max_frame_pixels)
        self.warn = Throttle(self.get_logger().warning)
        frame_qos = subscribe_frames(self, self.p.image_topic, self.p.compressed, self.on_frame)
        cmd_type = twist_type(self.p.stamped)
        cmd = self.create_subscription(cmd_type, self.p.cmd_topic, self.on_cmd, CMD_QOS_DEPTH)
        frame_kind = frame_type(self.p.compressed).__name__
        self.expected = {
            self.p.image_topic: f"{frame_kind} ({describe_qos(frame_qos)})",
            self.p.cmd_topic: f"{cmd_type.__name__} ({describe_qos(cmd.qos_profile)})",
        }
        self.last_arrival = {topic: self.now_s() for topic in self.expected}
        self.create_timer(1.0, self.check_silence)
        self.get_logger().info(f"recording into {episode}")

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds / 1e9

    def stamp_or_arrival(self, msg: Any, topic: str) -> int:
        stamp = stamp_ns(msg.header.stamp)
        if stamp == 0:
            self.warn(
                f"zero stamp {topic}",
                f"a message on {topic} has a zero stamp (its driver does not stamp): "
                "recording its arrival time instead",
            )
            return self.get_clock().now().nanoseconds
        return stamp

    def on_frame(self, msg: Any) -> None:
        self.last_arrival[self.p.image_topic] = self.now_s()
        try:
            frame = self.decode(msg)
        except FrameError as error:
            self.warn("frame", f"skipping a frame on {self.p.image_topic}: {error}")
            return
        if self.recorder.failed:
            return
        try:
            self.recorder.add_frame(frame, self.stamp_or_arrival(msg, self.p.image_topic))
        except RecordingError as error:
            self.get_logger().error(f"{error}; nothing more is recorded")

    def on_cmd(self, msg: Any) -> None:
        self.last_arrival[self.p.cmd_topic] = self.now_s()
        if self.recorder.failed:
            return
        if self.p.stamped:
            stamp = self.stamp_or_arrival(msg, self.p.cmd_topic)
        else:
            stamp = self.get_clock().now().nanoseconds
        try:
            self.recorder.add_command(*velocity_of(msg), stamp)
        except RecordingError as error:
            self.get_logger().error(f"{error}; nothing more is recorded")
        except ValueError as error:
            self.warn("command", f"skipping a command on {self.p.cmd_topic}: {error}")

    def check_silence(self) -> None:
        now = self.now_s()
        for topic, expected in self.expected.items():
            silent_s = now - self.last_arrival[topic]
            if silent_s >= self.p.silence_warning_s:
                self.warn(
                    f"silent {topic}",
                    f"nothing received on {topic} for {silent_s:.0f} s: expecting {expected}; "
                    f"compare with `ros2 topic info -v {topic}` (type and QoS must match)",
                )

    def shutdown(self) -> None:
        if self.recorder.failed:
            self.get_logger().error(f"{self.recorder.episode_dir} stays complete=false")
            return
        try:
            self.recorder.close()
        except RecordingError as error:
            self.get_logger().error(str(error))
            return
        self.get_logger().info(f"closed {self.recorder.episode_dir}")


def main(argv: Sequence[str] | None = None) -> None:
    run_node(CaptureNode, argv)


if __name__ == "__main__":
    main()
