"""The ROS loop's figures: from what a run saw, including a run that saw no query."""

import math

from litevla.ros.loop import summarize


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
