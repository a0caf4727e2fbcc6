"""Print the ROS 2 loop's timing: camera stamp -> /cmd_vel latency, control rate and jitter.

Runs :func:`litevla.ros.loop.run_loop` (sim bridge and ``litevla-infer`` on loopback) for
``--seconds`` and prints :func:`~litevla.ros.loop.summarize`'s figures. Run on an idle machine.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from pathlib import Path

from litevla.control import EXECUTION_POLICIES
from litevla.policy_spec import default_execution
from litevla.ros.loop import run_loop, summarize


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="litevla bench ros", description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default="gguf")
    parser.add_argument("--checkpoint", type=Path, required=True)
    parser.add_argument("--image-side-px", type=int, default=0)
    parser.add_argument("--threads", type=int, default=0)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=1001)
    parser.add_argument("--domain-id", type=int, default=61)
    parser.add_argument(
        "--execution",
        choices=EXECUTION_POLICIES,
        default=None,
        help="the executor (default: the one the policy's policy.json recommends)",
    )
    args = parser.parse_args(argv)
    args.execution = args.execution or default_execution(args.checkpoint)
    loop = run_loop(
        args.backend,
        args.checkpoint,
        args.seconds,
        args.seed,
        args.domain_id,
        args.image_side_px,
        args.threads,
        args.execution,
    )
    figures = summarize(loop)
    if not loop["timings"]:
        print(f"arena {args.seed}: no query finished within the run (it started at the target?)")
    print(
        f"{args.backend} {args.checkpoint}, {args.execution}, {loop['wall_s']:.0f} s, "
        f"{os.cpu_count()} CPUs: "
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
        f"control loop: {figures['control_rate_hz']:.2f} Hz median, jitter p50 "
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
