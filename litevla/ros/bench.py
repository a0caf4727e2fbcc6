"""Print the ROS 2 loop's timing: camera stamp -> /cmd_vel latency, control rate and jitter.

Starts ``litevla-sim-bridge`` and ``litevla-infer`` (TwistStamped, so every command carries its
publish time) on loopback for ``--seconds``, listens to ``/cmd_vel`` and ``/litevla/timing``,
and reads the CPU time of each thread of the inference process: its main thread runs the
control timer and the subscriptions, every other thread belongs to inference (the worker,
torch or llama.cpp threads) or to DDS. Run on an idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from litevla.ros import loopback_environment
from litevla.ros.infer_node import TIMING_TOPIC
from litevla.ros.up import node_command


def thread_cpu_s(pid: int) -> dict[int, float]:
    """CPU seconds (user + system) of every thread of ``pid``."""
    ticks = os.sysconf("SC_CLK_TCK")
    times = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
        times[int(task.name)] = (int(fields[11]) + int(fields[12])) / ticks
    return times


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="litevla bench ros", description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default="gguf")
    parser.add_argument("--checkpoint", type=Path, required=True)
    parser.add_argument("--image-size", type=int, default=0)
    parser.add_argument("--threads", type=int, default=0)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=1001)
    parser.add_argument("--domain-id", type=int, default=61)
    args = parser.parse_args(argv)

    import rclpy
    from geometry_msgs.msg import TwistStamped
    from std_msgs.msg import String

    from litevla.ros.convert import stamp_ns

    env = loopback_environment(args.domain_id)
    os.environ.update(env)
    bridge = subprocess.Popen(
        node_command("sim_bridge", {"seed": args.seed, "stamped": True}), env=env
    )
    infer_parameters = {
        "backend": args.backend,
        "checkpoint": args.checkpoint,
        "stamped": True,
        "threads": args.threads,
        "image_size": args.image_size,
    }
    infer = subprocess.Popen(node_command("infer_node", infer_parameters), env=env)
    rclpy.init(domain_id=args.domain_id)
    node = rclpy.create_node("litevla_ros_bench")
    commands: list[int] = []
    timings: list[dict] = []
    node.create_subscription(
        TwistStamped, "/cmd_vel", lambda m: commands.append(stamp_ns(m.header.stamp)), 50
    )
    node.create_subscription(String, TIMING_TOPIC, lambda m: timings.append(json.loads(m.data)), 10)
    try:
        while not timings and infer.poll() is None:  # model loading and warm-up
            rclpy.spin_once(node, timeout_sec=0.1)
        commands.clear()
        timings.clear()
        cpu_before, wall_before = thread_cpu_s(infer.pid), time.monotonic()
        deadline = time.monotonic() + args.seconds
        while time.monotonic() < deadline and infer.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.05)
        cpu_after, wall = thread_cpu_s(infer.pid), time.monotonic() - wall_before
    finally:
        for process in (infer, bridge):
            process.terminate()
            process.wait(timeout=15)
        node.destroy_node()
        rclpy.try_shutdown()
    _report(args, commands, timings, cpu_before, cpu_after, wall, infer.pid)


def _report(
    args: argparse.Namespace,
    commands: list[int],
    timings: list[dict],
    cpu_before: dict[int, float],
    cpu_after: dict[int, float],
    wall: float,
    pid: int,
) -> None:
    stamps = np.array(sorted(commands))
    intervals_ms = np.diff(stamps) / 1e6
    period_ms = 1000 / 20.0
    decide_ms = [(t["decided_ns"] - t["frame_stamp_ns"]) / 1e6 for t in timings]
    to_cmd_ms = []
    for timing in timings:
        later = stamps[stamps >= timing["decided_ns"]]
        if later.size:
            to_cmd_ms.append((later[0] - timing["frame_stamp_ns"]) / 1e6)
    used = {tid: cpu_after.get(tid, 0.0) - cpu_before.get(tid, 0.0) for tid in cpu_after}
    main_thread, others = used.get(pid, 0.0), sum(v for k, v in used.items() if k != pid)
    print(
        f"{args.backend} {args.checkpoint}, {args.seconds:.0f} s, {os.cpu_count()} CPUs: "
        f"{len(timings)} queries ({len(timings) / wall:.2f}/s), {len(commands)} commands"
    )
    print(
        f"camera stamp -> action decided: median {statistics.median(decide_ms):.0f} ms, "
        f"p90 {np.percentile(decide_ms, 90):.0f} ms"
    )
    print(
        f"camera stamp -> first /cmd_vel with it: median {statistics.median(to_cmd_ms):.0f} ms, "
        f"p90 {np.percentile(to_cmd_ms, 90):.0f} ms"
    )
    jitter = np.abs(intervals_ms - period_ms)
    print(
        f"control loop: {1000 / np.median(intervals_ms):.2f} Hz median, jitter p50 "
        f"{np.percentile(jitter, 50):.2f} ms, p99 {np.percentile(jitter, 99):.2f} ms, "
        f"max {jitter.max():.2f} ms (bar: 20 Hz, p99 < 5 ms)"
    )
    print(
        f"inference process CPU over {wall:.0f} s: main thread (control timer, callbacks) "
        f"{main_thread / wall:.1%} of a core, other threads (inference, DDS) "
        f"{others / wall:.1%}"
    )


if __name__ == "__main__":
    sys.exit(main())
