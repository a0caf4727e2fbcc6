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

from litevla.ros import loopback_environment


def node_command(module: str, parameters: dict[str, object]) -> list[str]:
    """Command line that runs ``litevla.ros.<module>`` with ROS parameters."""
    command = [sys.executable, "-m", f"litevla.ros.{module}", "--ros-args"]
    for name, value in parameters.items():
        rendered = str(value).lower() if isinstance(value, bool) else str(value)
        command += ["-p", f"{name}:={rendered}"]
    return command


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="litevla-ros-up", description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1000, help="simulated arena")
    parser.add_argument("--backend", default="gguf")
    parser.add_argument("--checkpoint", type=Path, default=Path("runs/edge/tiny_sim"))
    parser.add_argument("--capture", type=Path, help="record operator teleop into this dataset")
    parser.add_argument("--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", 42)))
    parser.add_argument("--seconds", type=float, default=0.0, help="stop after this; 0 = never")
    args = parser.parse_args(argv)
    env = loopback_environment(args.domain_id)
    bridge = {"seed": args.seed, "operator": args.capture is not None}
    commands = [node_command("sim_bridge", bridge)]
    if args.capture:
        commands.append(node_command("capture_node", {"dataset": args.capture}))
    else:
        infer = {"backend": args.backend, "checkpoint": args.checkpoint}
        commands.append(node_command("infer_node", infer))
    processes = [subprocess.Popen(command, env=env) for command in commands]
    deadline = time.monotonic() + args.seconds if args.seconds else float("inf")
    try:
        while time.monotonic() < deadline and all(p.poll() is None for p in processes):
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        for process in processes:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        for process in processes:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()


if __name__ == "__main__":
    main()
