"""The ROS 2 loop on the simulated robot, as separate processes, and what it did.

:func:`run_loop` starts ``litevla-sim-bridge`` and ``litevla-infer`` (TwistStamped, so every
command carries its publish time) on loopback, listens to ``/cmd_vel``, ``/litevla/timing`` and
the bridge's status, and reads the CPU time of each thread of the inference process: its main
thread runs the control timer and the subscriptions, every other thread belongs to inference
(the worker, torch or llama.cpp threads) or to DDS. :func:`summarize` turns that into latency,
rate, jitter and CPU figures (``litevla bench ros`` prints them; the demo reports them).
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

from litevla.control import ExecutorConfig
from litevla.ros import loopback_environment, sim_instruction
from litevla.ros.parameters import STATUS_TOPIC, TIMING_TOPIC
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
    image_side_px: int = 0,
    threads: int = 0,
    execution: str = ExecutorConfig.execution,
) -> dict[str, Any]:
    """Run sim bridge + inference node for ``seconds`` after the first answer; what it saw.

    Stops early once the robot has reached the target (an arena may start there).
    """
    import rclpy
    from geometry_msgs.msg import TwistStamped
    from std_msgs.msg import String

    from litevla.ros.convert import stamp_ns

    env = loopback_environment(domain_id)
    os.environ.update(env)
    bridge = subprocess.Popen(node_command("sim_bridge", {"seed": seed, "stamped": True}), env=env)
    infer_parameters = {
        "instruction": sim_instruction(seed),
        "backend": backend,
        "checkpoint": checkpoint,
        "stamped": True,
        "threads": threads,
        "image_side_px": image_side_px,
        "execution": execution,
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


def _percentile(values: list[float] | np.ndarray, q: float) -> float:
    """``q``-th percentile, NaN for no values (a loop that ended before its first query)."""
    return float(np.percentile(values, q)) if len(values) else float("nan")


def summarize(loop: dict[str, Any], control_rate_hz: float = 20.0) -> dict[str, float]:
    """Latency, rate, jitter and CPU figures of a :func:`run_loop` result (NaN where none)."""
    stamps = np.array(loop["commands"], dtype=np.int64)
    intervals_ms = np.diff(stamps) / 1e6
    jitter = np.abs(intervals_ms - 1000 / control_rate_hz)
    timings = loop["timings"]
    decide_ms = [(t["decided_ns"] - t["frame_stamp_ns"]) / 1e6 for t in timings]
    to_cmd_ms = []
    for timing in timings:
        later = stamps[stamps >= timing["decided_ns"]]
        if later.size:
            to_cmd_ms.append((later[0] - timing["frame_stamp_ns"]) / 1e6)
    wall = loop["wall_s"]
    median_interval_ms = _percentile(intervals_ms, 50)
    return {
        "queries_per_s": len(timings) / wall if wall else float("nan"),
        "decide_ms_median": _percentile(decide_ms, 50),
        "decide_ms_p90": _percentile(decide_ms, 90),
        "to_cmd_ms_median": _percentile(to_cmd_ms, 50),
        "to_cmd_ms_p90": _percentile(to_cmd_ms, 90),
        "control_rate_hz": 1000 / median_interval_ms if median_interval_ms else float("nan"),
        "jitter_ms_p50": _percentile(jitter, 50),
        "jitter_ms_p99": _percentile(jitter, 99),
        "jitter_ms_max": float(jitter.max()) if jitter.size else float("nan"),
        "main_thread_cpu": loop["main_thread_cpu_s"] / wall if wall else float("nan"),
        "other_threads_cpu": loop["other_threads_cpu_s"] / wall if wall else float("nan"),
    }
