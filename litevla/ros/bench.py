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
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from litevla.ros import loopback_environment, sim_instruction
from litevla.ros.infer_node import TIMING_TOPIC
from litevla.ros.up import node_command, stop_process


def thread_cpu_s(pid: int) -> dict[int, float]:
    """CPU seconds (user + system) of every thread of ``pid``."""
    ticks = os.sysconf("SC_CLK_TCK")
    times = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
        times[int(task.name)] = (int(fields[11]) + int(fields[12])) / ticks
    return times


def run_loop(
    backend: str,
    checkpoint: Path,
    seconds: float,
    seed: int = 1001,
    domain_id: int = 61,
    image_size: int = 0,
    threads: int = 0,
) -> dict[str, Any]:
    """Run sim bridge + inference node for ``seconds`` after the first answer; what it saw."""
    import rclpy
    from geometry_msgs.msg import TwistStamped
    from std_msgs.msg import String

    from litevla.ros.convert import stamp_ns
    from litevla.ros.sim_bridge import STATUS_TOPIC

    env = loopback_environment(domain_id)
    os.environ.update(env)
    bridge = subprocess.Popen(node_command("sim_bridge", {"seed": seed, "stamped": True}), env=env)
    infer_parameters = {
        "instruction": sim_instruction(seed),
        "backend": backend,
        "checkpoint": checkpoint,
        "stamped": True,
        "threads": threads,
        "image_size": image_size,
    }
    infer = subprocess.Popen(node_command("infer_node", infer_parameters), env=env)
    rclpy.init(domain_id=domain_id)
    node = rclpy.create_node("litevla_ros_bench")
    commands: list[int] = []
    timings: list[dict] = []
    statuses: list[dict] = []
    node.create_subscription(
        TwistStamped, "/cmd_vel", lambda m: commands.append(stamp_ns(m.header.stamp)), 50
    )
    for topic, log in ((TIMING_TOPIC, timings), (STATUS_TOPIC, statuses)):
        append = log.append
        node.create_subscription(String, topic, lambda m, add=append: add(json.loads(m.data)), 10)
    try:
        while not timings and infer.poll() is None:  # model loading and warm-up
            rclpy.spin_once(node, timeout_sec=0.1)
        if infer.poll() is not None:
            raise RuntimeError(f"litevla-infer exited with {infer.returncode} before answering")
        commands.clear()
        timings.clear()
        cpu_before, wall_before = thread_cpu_s(infer.pid), time.monotonic()
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and infer.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.05)
            if statuses and statuses[-1]["reached_target"]:
                break
        if infer.poll() is not None:
            raise RuntimeError(f"litevla-infer exited with {infer.returncode} during the run")
        cpu_after, wall = thread_cpu_s(infer.pid), time.monotonic() - wall_before
    finally:
        for process in (infer, bridge):
            stop_process(process)
        node.destroy_node()
        rclpy.try_shutdown()
    used = {tid: cpu_after.get(tid, 0.0) - cpu_before.get(tid, 0.0) for tid in cpu_after}
    return {
        "commands": sorted(commands),
        "timings": timings,
        "final_status": statuses[-1] if statuses else {},
        "wall_s": wall,
        "main_thread_cpu_s": used.get(infer.pid, 0.0),
        "other_threads_cpu_s": sum(v for k, v in used.items() if k != infer.pid),
    }


def summarize(loop: dict[str, Any], control_rate_hz: float = 20.0) -> dict[str, float]:
    """Latency, rate, jitter and CPU figures of a :func:`run_loop` result."""
    stamps = np.array(loop["commands"])
    intervals_ms = np.diff(stamps) / 1e6
    jitter = np.abs(intervals_ms - 1000 / control_rate_hz)
    decide_ms = [(t["decided_ns"] - t["frame_stamp_ns"]) / 1e6 for t in loop["timings"]]
    to_cmd_ms = []
    for timing in loop["timings"]:
        later = stamps[stamps >= timing["decided_ns"]]
        if later.size:
            to_cmd_ms.append((later[0] - timing["frame_stamp_ns"]) / 1e6)
    wall = loop["wall_s"]
    return {
        "queries_per_s": len(loop["timings"]) / wall,
        "decide_ms_median": statistics.median(decide_ms),
        "decide_ms_p90": float(np.percentile(decide_ms, 90)),
        "to_cmd_ms_median": statistics.median(to_cmd_ms),
        "to_cmd_ms_p90": float(np.percentile(to_cmd_ms, 90)),
        "control_hz": 1000 / float(np.median(intervals_ms)),
        "jitter_ms_p50": float(np.percentile(jitter, 50)),
        "jitter_ms_p99": float(np.percentile(jitter, 99)),
        "jitter_ms_max": float(jitter.max()),
        "main_thread_cpu": loop["main_thread_cpu_s"] / wall,
        "other_threads_cpu": loop["other_threads_cpu_s"] / wall,
    }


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
    loop = run_loop(
        args.backend,
        args.checkpoint,
        args.seconds,
        args.seed,
        args.domain_id,
        args.image_size,
        args.threads,
    )
    figures = summarize(loop)
    print(
        f"{args.backend} {args.checkpoint}, {loop['wall_s']:.0f} s, {os.cpu_count()} CPUs: "
        f"{len(loop['timings'])} queries ({figures['queries_per_s']:.2f}/s), "
        f"{len(loop['commands'])} commands"
    )
    print(
        f"camera stamp -> action decided: median {figures['decide_ms_median']:.0f} ms, "
        f"p90 {figures['decide_ms_p90']:.0f} ms"
    )
    print(
        f"camera stamp -> first /cmd_vel with it: median {figures['to_cmd_ms_median']:.0f} ms, "
        f"p90 {figures['to_cmd_ms_p90']:.0f} ms"
    )
    print(
        f"control loop: {figures['control_hz']:.2f} Hz median, jitter p50 "
        f"{figures['jitter_ms_p50']:.2f} ms, p99 {figures['jitter_ms_p99']:.2f} ms, "
        f"max {figures['jitter_ms_max']:.2f} ms (bar: 20 Hz, p99 < 5 ms)"
    )
    print(
        f"inference process CPU: main thread (control timer, callbacks) "
        f"{figures['main_thread_cpu']:.1%} of a core, other threads (inference, DDS) "
        f"{figures['other_threads_cpu']:.1%}"
    )
    status = loop["final_status"]
    if status:
        print(
            f"arena {args.seed}: {status['instruction']}; reached: {status['reached_target']}, "
            f"{status['distance_to_target_m']:.2f} m left, {status['collision_steps']} "
            "collision steps"
        )


if __name__ == "__main__":
    main()
