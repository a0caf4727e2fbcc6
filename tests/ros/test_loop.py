"""The ROS loop's figures, from what a run saw (a run that saw no query too), and benchmark
episodes driven through the nodes and judged by the simulator harness's rule."""

import math
from pathlib import Path

from litevla.ros.loop import run_episode, summarize
from litevla.sim.evaluate import ConstantPolicy, EvalConfig, evaluate_episode
from litevla.sim.suite import family_seeds

from .conftest import REPO

STARTS_AT_TARGET = 1002
"""A single-task arena whose start lies inside the red cylinder's success zone."""


def loop(commands_ns, timings, wall_s=2.0):
    return {
        "commands": commands_ns,
        "timings": timings,
        "final_status": {},
        "wall_s": wall_s,
        "main_thread_cpu_s": 0.2,
        "other_threads_cpu_s": 1.0,
    }


def test_rate_jitter_and_latency_come_from_command_stamps_and_timings():
    commands = [i * 50_000_000 for i in range(41)]
    commands[20] += 2_000_000  # one command 2 ms late
    timings = [{"frame_stamp_ns": 100_000_000, "decided_ns": 130_000_000}]
    figures = summarize(loop(commands, timings))
    assert figures["control_rate_hz"] == 20.0
    assert figures["jitter_ms_max"] == 2.0 and figures["jitter_ms_p50"] == 0.0
    assert figures["decide_ms_median"] == 30.0
    assert figures["to_cmd_ms_median"] == 50.0  # the first command after the decision
    assert figures["queries_per_s"] == 0.5 and figures["main_thread_cpu"] == 0.1


def test_a_run_that_ended_before_its_first_query_gives_nan_not_an_error():
    figures = summarize(loop([0, 50_000_000], []))  # an arena that starts at the target
    assert math.isnan(figures["decide_ms_median"]) and math.isnan(figures["to_cmd_ms_p90"])
    assert figures["queries_per_s"] == 0.0 and figures["control_rate_hz"] == 20.0
    assert math.isnan(summarize(loop([], []))["jitter_ms_max"])


def test_a_benchmark_episode_through_the_nodes_is_judged_as_the_harness_judges_it(ros, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", str(REPO))  # the nodes load the fakes
    domain = int(ros.env["ROS_DOMAIN_ID"])
    config = EvalConfig(time_limit_s=4.0, stall_s=1.5)

    def drive(seed: int, fake: str):
        return run_episode(seed, f"tests.ros.fakes:{fake}", Path("unused"), config, domain)

    at_target = drive(STARTS_AT_TARGET, "stop")
    harness = evaluate_episode(lambda sim: ConstantPolicy("stop"), STARTS_AT_TARGET, config)
    assert harness.success and at_target.success, "a stop held in the target's zone"
    assert at_target.stopped_at == "red"
    assert at_target.time_to_target_s < harness.time_to_target_s + 1.0, "one query's delay"
    reach = family_seeds("dev", "reach").start
    short = drive(reach, "stop")
    assert short.outcome == "stalled" and short.stopped_at is None
    assert 1.5 <= short.sim_time_s < 3.0 and short.queries > 0
    garbage = drive(reach, "garbage")
    assert garbage.outcome == "timeout" and 4.0 <= garbage.sim_time_s < 4.5
    assert garbage.parse_failures == garbage.queries > 0
    assert len(garbage.trajectory) > 60, "a pose every control tick"
    first, last = garbage.trajectory[0], garbage.trajectory[-1]
    assert max(abs(a - b) for a, b in zip(first, last, strict=True)) < 1e-3, "never moved"
