"""``litevla-ros-up``: the simulated robot and the LiteVLA nodes as separate ROS 2 processes.

Where ``ros2 launch`` is not installed (the PyPI wheels have no launch system), this starts
``litevla-sim-bridge`` and ``litevla-infer`` (or, with ``--capture``, the bridge's scripted
operator and ``litevla-capture``) on loopback only, with their own ``ROS_DOMAIN_ID``, and stops
them on Ctrl-C or after ``--seconds``. On a robot use ``launch/litevla.launch.py`` instead.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from litevla.ros import loopback_environment, sim_instruction
from litevla.runs import EDGE_EXPORT


def node_command(module: str, parameters: dict[str, object]) -> list[str]:
    """Command line that runs ``litevla.ros.<module>`` with ROS parameters."""
    command = [sys.executable, "-m", f"litevla.ros.{module}", "--ros-args"]
    for name, value in parameters.items():
        rendered = str(value).lower() if isinstance(value, bool) else str(value)
        command += ["-p", f"{name}:={rendered}"]
    return command


def stop_process(process: subprocess.Popen, timeout_s: float = 10.0) -> None:
    """SIGINT (a node's last command is zero velocity), then SIGKILL if it does not exit."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    try:
        process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="litevla-ros-up", description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1000, help="simulated arena")
    parser.add_argument("--backend", default="gguf")
    parser.add_argument("--checkpoint", type=Path, default=EDGE_EXPORT)
    parser.add_argument("--capture", type=Path, help="record operator teleop into this dataset")
    parser.add_argument("--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", 42)))
    parser.add_argument("--seconds", type=float, default=0.0, help="stop after this; 0 = never")
    args = parser.parse_args(argv)
    env = loopback_environment(args.domain_id)
    instruction = sim_instruction(args.seed)
    bridge = {"seed": args.seed, "operator": args.capture is not None}
    commands = [node_command("sim_bridge", bridge)]
    if args.capture:
        capture = {"dataset": args.capture, "instruction": instruction}
        commands.append(node_command("capture_node", capture))
    else:
        infer = {"backend": args.backend, "checkpoint": args.checkpoint, "instruction": instruction}
        commands.append(node_command("infer_node", infer))
    processes: list[subprocess.Popen] = []
    deadline = time.monotonic() + args.seconds if args.seconds else float("inf")
    try:
        processes += [subprocess.Popen(command, env=env) for command in commands]
        while time.monotonic() < deadline and all(p.poll() is None for p in processes):
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        for process in processes:
            stop_process(process)


if __name__ == "__main__":
    main()
