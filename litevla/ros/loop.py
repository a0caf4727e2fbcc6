"""The ROS 2 loop on the simulated robot, as separate processes, and what it did.

:func:`run_episode` drives one benchmark episode through the nodes, judged by the bridge by
the simulator harness's success rule, in real time: the policy's latency is its own;
:func:`run_ros_suite` drives many (``litevla eval suite --ros``).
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
from tqdm import tqdm

from litevla.control import ExecutorConfig
from litevla.ros import loopback_environment, sim_instruction
from litevla.ros.parameters import STATUS_TOPIC, TIMING_TOPIC
from litevla.ros.up import node_command, stop_process
from litevla.sim.benchmark import (
    BASELINE_PREFIX,
    BASELINES,
    BenchmarkConfig,
    Run,
    episode_row,
    run_suite,
)
from litevla.sim.evaluate import EpisodeEval, EvalConfig
from litevla.sim.suite import Episode


def thread_cpu_s(pid: int) -> dict[int, float]:
    """CPU seconds (user + system) of every thread of ``pid``."""
    ticks = os.sysconf("SC_CLK_TCK")
    times = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
        times[int(task.name)] = (int(fields[11]) + int(fields[12])) / ticks
    return times


def _start_nodes(
    bridge_parameters: dict[str, Any], infer_parameters: dict[str, Any], domain_id: int, name: str
) -> tuple[subprocess.Popen, subprocess.Popen, Any]:
    """The sim bridge and ``litevla-infer`` (both ``TwistStamped``) as processes on loopback,
    and a listener node ``name`` in this process."""
    import rclpy

    env = loopback_environment(domain_id)
    os.environ.update(env)
    stamped = {"stamped": True}
    bridge = subprocess.Popen(node_command("sim_bridge", bridge_parameters | stamped), env=env)
    infer = subprocess.Popen(node_command("infer_node", infer_parameters | stamped), env=env)
    rclpy.init(domain_id=domain_id)
    return bridge, infer, rclpy.create_node(name)


def _json_messages(node: Any, topics: tuple[str, ...]) -> list[list[dict]]:
    """One list per topic, filled with its JSON ``String`` messages as they arrive."""
    from std_msgs.msg import String

    logs: list[list[dict]] = []
    for topic in topics:
        logs.append([])
        append = logs[-1].append
        node.create_subscription(String, topic, lambda m, add=append: add(json.loads(m.data)), 50)
    return logs


def _stop_nodes(processes: tuple[subprocess.Popen, ...], node: Any) -> None:
    import rclpy

    for process in processes:
        stop_process(process)
    node.destroy_node()
    rclpy.try_shutdown()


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

    from litevla.ros.convert import stamp_ns

    infer_parameters = {
        "instruction": sim_instruction(seed),
        "backend": backend,
        "checkpoint": checkpoint,
        "threads": threads,
        "image_side_px": image_side_px,
        "execution": execution,
    }
    bridge, infer, node = _start_nodes(
        {"seed": seed}, infer_parameters, domain_id, "litevla_ros_bench"
    )
    commands: list[int] = []
    node.create_subscription(
        TwistStamped, "/cmd_vel", lambda m: commands.append(stamp_ns(m.header.stamp)), 50
    )
    timings, statuses = _json_messages(node, (TIMING_TOPIC, STATUS_TOPIC))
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
        _stop_nodes((infer, bridge), node)
    used = {tid: cpu_after.get(tid, 0.0) - cpu_before.get(tid, 0.0) for tid in cpu_after}
    return {
        "commands": sorted(commands),
        "timings": timings,
        "final_status": statuses[-1] if statuses else {},
        "wall_s": wall,
        "main_thread_cpu_s": used.get(infer.pid, 0.0),
        "other_threads_cpu_s": sum(v for k, v in used.items() if k != infer.pid),
    }


STARTUP_LIMIT_S = 300.0
"""Wall seconds an episode may take beyond its time limit: loading a model and warming it up."""


def run_episode(
    seed: int,
    backend: str,
    checkpoint: Path,
    config: EvalConfig,
    domain_id: int = 61,
    threads: int = 0,
    image_side_px: int = 0,
) -> EpisodeEval:
    """Benchmark episode ``seed`` driven by ``litevla-infer`` through ``litevla-sim-bridge``.

    The bridge judges it (``time_limit_s``, ``success_hold_s`` and ``stall_s`` of ``config``)
    from the first command; ``config``'s executor gives the execution policy (the node derives
    its limits from its warm-up query, as on the robot). Times are the episode's sim seconds.
    """
    import rclpy
    from std_msgs.msg import String

    from litevla.ros.parameters import InferParameters

    bridge_parameters = {
        "seed": seed,
        "time_limit_s": config.time_limit_s,
        "success_hold_s": config.success_hold_s,
        "stall_s": config.stall_s,
    }
    instruction = sim_instruction(seed)
    infer_parameters = {
        "instruction": instruction,
        "backend": backend,
        "checkpoint": checkpoint,
        "threads": threads,
        "image_side_px": image_side_px,
        "execution": config.executor.execution,
    }
    bridge, infer, node = _start_nodes(
        bridge_parameters, infer_parameters, domain_id, "litevla_ros_episode"
    )
    actions: list[str] = []
    node.create_subscription(
        String, InferParameters.action_topic, lambda m: actions.append(m.data), 50
    )
    timings, statuses = _json_messages(node, (TIMING_TOPIC, STATUS_TOPIC))
    limit_s = config.time_limit_s + STARTUP_LIMIT_S
    deadline = time.monotonic() + limit_s
    try:
        while infer.poll() is None and bridge.poll() is None and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            episode = statuses[-1].get("episode") if statuses else None
            if episode is not None and episode["outcome"] is not None:
                break
        else:
            if infer.poll() is None and bridge.poll() is None:
                raise RuntimeError(f"episode {seed} did not end within {limit_s:.0f} wall s")
            died = "litevla-infer" if infer.poll() is not None else "litevla-sim-bridge"
            raise RuntimeError(f"{died} exited during episode {seed}")
    finally:
        _stop_nodes((infer, bridge), node)
    status = statuses[-1]
    success = episode["outcome"] == "success"
    return EpisodeEval(
        seed=seed,
        instruction=instruction,
        success=success,
        time_to_target_s=episode["time_s"] if success else None,
        sim_time_s=episode["time_s"],
        collision_ticks=episode["collision_ticks"],
        queries=len(timings),
        parse_failures=sum(not t["parsed"] for t in timings),
        discarded=sum(not t["executed"] for t in timings),
        actions=tuple(actions),
        trajectory=tuple(tuple(pose) for pose in episode["trajectory"]),
        final_distance_m=status["distance_to_target_m"],
        stopped_at=episode["stopped_at"],
        policy_wall_s=sum(t["latency_s"] for t in timings),
        stalled=episode["outcome"] == "stalled",
    )


def run_ros_suite(
    spec: str,
    episodes: list[Episode],
    config: BenchmarkConfig,
    backend: str,
    domain_id: int,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """The policy folder ``spec`` driving every episode through the ROS 2 nodes, one at a time
    in real time (:func:`run_episode`), then the baselines in this harness.

    No instruction-swap runs: the bridge names the episode's own cylinder.
    """
    policy_config = config.eval_config((0.0,))
    rows = []
    for episode in tqdm(episodes, unit="episode", desc="ROS 2 episodes", disable=not progress):
        result = run_episode(episode.seed, backend, Path(spec), policy_config, domain_id)
        rows.append(episode_row(Run("policy", episode), result, policy_config.sim))
    baselines = run_suite(BASELINE_PREFIX + BASELINES[0], episodes, config, progress=progress)
    return rows + baselines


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
