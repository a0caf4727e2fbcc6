from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from litevla.data.sync import label_commands, match_frames, run_ends_ns

MS = 1_000_000
TIMEOUT_NS = 500 * MS


def commands_table(stamps_ms: list[int], velocities: list[tuple[float, float]]) -> pd.DataFrame:
    linear, angular = zip(*velocities, strict=True)
    return pd.DataFrame(
        {"stamp_ns": [s * MS for s in stamps_ms], "linear": linear, "angular": angular}
    )


def frames_table(stamps_ms: list[int]) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "index": range(len(stamps_ms)),
            "file": [f"frames/{i:06d}.png" for i in range(len(stamps_ms))],
            "stamp_ns": [s * MS for s in stamps_ms],
        }
    )


def test_matching_counts_jitter_gaps_and_duplicates() -> None:
    rng = np.random.default_rng(0)
    command_ms = [i * 100 for i in range(20) if not 10 <= i < 15]  # 0.5 s gap at 1.0-1.5 s
    commands = label_commands(commands_table(command_ms, [(0.2, 0.0)] * 15), TIMEOUT_NS)
    frame_ms = [int(i * 100 + rng.integers(-20, 21)) for i in range(20)]
    frame_ms[5] = frame_ms[4]  # a duplicate frame stamp
    joined, report = match_frames(frames_table(frame_ms), commands, tolerance_ns=30 * MS)
    # Frames 10-14 lie in the gap: > 80 ms from the commands at 0.9 s and 1.5 s.
    expected_unmatched = 5
    assert report.frames == 20
    assert report.unmatched == expected_unmatched
    assert report.matched == 20 - expected_unmatched
    assert report.duplicate_frame_stamps == 1
    assert report.commands_reused == 1  # frames 4 and 5 share a stamp, so a command
    assert report.invalid == 0
    matched = joined.dropna(subset=["command_stamp_ns"])
    assert (abs(matched["stamp_ns"] - matched["command_stamp_ns"]) <= 30 * MS).all()


def test_nearest_not_previous() -> None:
    commands = label_commands(commands_table([0, 100], [(0.2, 0.0), (0.0, 0.5)]), TIMEOUT_NS)
    joined, _ = match_frames(frames_table([90]), commands, tolerance_ns=50 * MS)
    assert joined.loc[0, "command_stamp_ns"] == 100 * MS
    assert joined.loc[0, "verb"] == "turn_left"


def test_a_lookahead_labels_each_frame_with_the_command_that_much_later() -> None:
    # Forward for 2 s, then a left turn for 1 s, then stop; commands and frames at 10 Hz.
    velocities = [(0.2, 0.0)] * 20 + [(0.0, 0.5)] * 10 + [(0.0, 0.0)] * 5
    stamps = [i * 100 for i in range(35)]
    commands = label_commands(commands_table(stamps, velocities), TIMEOUT_NS, horizon_s=1.0)
    joined, report = match_frames(
        frames_table(stamps), commands, tolerance_ns=30 * MS, lookahead_ns=1000 * MS
    )
    assert joined["stamp_ns"].tolist() == [s * MS for s in stamps]  # frames keep their stamps
    assert (joined["command_stamp_ns"].dropna() - joined["stamp_ns"][:25] == 1000 * MS).all()
    assert joined.loc[0, "action"] == "forward_0.2_1.0s"
    assert joined.loc[10, "verb"] == "turn_left"  # 1 s before the turn begins
    assert joined.loc[20, "verb"] == "stop"
    assert report.unmatched == 10  # the last second has no command a second later


def test_frames_beyond_limits_are_invalid_not_matched() -> None:
    commands = label_commands(commands_table([0, 100], [(0.2, 0.0), (2.0, 0.0)]), TIMEOUT_NS)
    assert commands["action"].isna().tolist() == [False, True]
    assert "safety limit" in commands.loc[1, "label_error"]
    _, report = match_frames(frames_table([0, 100]), commands, tolerance_ns=10 * MS)
    assert (report.matched, report.invalid, report.unmatched) == (1, 1, 0)


def test_run_length_duration_counts_ahead_until_the_class_changes() -> None:
    # 3 s forward at 0.2, 1 s turning left, then stop: commands at 10 Hz.
    velocities = [(0.2, 0.0)] * 30 + [(0.0, 0.5)] * 10 + [(0.0, 0.0)] * 5
    commands = label_commands(commands_table([i * 100 for i in range(45)], velocities), TIMEOUT_NS)
    assert commands.loc[0, "action"] == "forward_0.2_3.0s"
    assert commands.loc[10, "action"] == "forward_0.2_2.0s"
    assert commands.loc[29, "action"] == "forward_0.2_0.5s"  # 0.1 s rounds up to one step
    assert commands.loc[30, "action"] == "turn_left_0.5_1.0s"
    assert commands.loc[44, "action"] == "stop"


def test_run_length_is_capped_by_limits_and_speed_changes_split_runs() -> None:
    velocities = [(0.2, 0.0)] * 80 + [(0.1, 0.0)] * 10
    commands = label_commands(commands_table([i * 100 for i in range(90)], velocities), TIMEOUT_NS)
    assert commands.loc[0, "action"] == "forward_0.2_5.0s"  # 8 s run, limit 5 s
    assert commands.loc[70, "action"] == "forward_0.2_1.0s"
    assert commands.loc[80, "action"] == "forward_0.1_1.0s"


def test_horizon_cuts_durations_to_the_action_chunk() -> None:
    velocities = [(0.2, 0.0)] * 30 + [(0.0, 0.5)] * 10
    commands = label_commands(
        commands_table([i * 100 for i in range(40)], velocities), TIMEOUT_NS, horizon_s=1.0
    )
    assert commands.loc[0, "action"] == "forward_0.2_1.0s"  # 3 s run, 1 s chunk
    assert commands.loc[22, "action"] == "forward_0.2_1.0s"  # 0.8 s left rounds to 1.0
    assert commands.loc[23, "action"] == "forward_0.2_0.5s"  # 0.7 s left rounds to 0.5
    assert commands.loc[30, "action"] == "turn_left_0.5_1.0s"


def test_run_ends_at_watchdog_gap_and_invalid_commands() -> None:
    stamps = np.array([0, 100, 200, 2000, 2100]) * MS
    ends = run_ends_ns(stamps, ["a", "a", "a", "a", None], TIMEOUT_NS)
    # 200 ms -> 2000 ms exceeds the 500 ms watchdog: the run ends at 700 ms.
    assert (ends // MS).tolist() == [700, 700, 700, 2100, 2200]


@pytest.mark.parametrize("count", [0, 1])
def test_run_ends_short_streams(count: int) -> None:
    stamps = np.arange(count, dtype=np.int64) * 100 * MS
    assert len(run_ends_ns(stamps, ["a"] * count, TIMEOUT_NS)) == count


def plan_labels(velocities, horizon_s, plan_actions, stamps_ms=None):
    stamps_ms = stamps_ms or [i * 100 for i in range(len(velocities))]
    table = commands_table(stamps_ms, velocities)
    return label_commands(table, TIMEOUT_NS, horizon_s=horizon_s, plan_actions=plan_actions)


def test_a_plan_label_lists_the_operators_next_runs_within_the_horizon() -> None:
    # 1.5 s turning left, 2 s forward at 0.2, 1 s at 0.1, then stop: commands at 10 Hz.
    velocities = [(0.0, 0.5)] * 15 + [(0.2, 0.0)] * 20 + [(0.1, 0.0)] * 10 + [(0.0, 0.0)] * 5
    commands = plan_labels(velocities, horizon_s=3.0, plan_actions=4)
    assert commands.loc[0, "action"] == "turn_left_0.5_1.5s forward_0.2_1.5s"  # cut at 3 s
    assert commands.loc[10, "action"] == "turn_left_0.5_0.5s forward_0.2_2.0s forward_0.1_0.5s"
    assert commands.loc[35, "action"] == "forward_0.1_1.0s stop"
    assert commands.loc[45, "action"] == "stop"
    # the first action's columns, as for single actions
    assert commands.loc[10, ["verb", "speed", "duration_s"]].tolist() == ["turn_left", 0.5, 0.5]


def test_a_plan_stops_at_a_watchdog_gap_and_at_its_action_cap() -> None:
    stamps = [0, 100, 200, 1500, 1600, 1700]
    velocities = [(0.2, 0.0)] * 3 + [(0.0, 0.5)] * 3
    commands = plan_labels(velocities, 5.0, 4, stamps)
    assert commands.loc[0, "action"] == "forward_0.2_0.5s stop"  # the robot stood still
    zigzag = [(0.2, 0.0), (0.0, 0.5)] * 3 * 5
    zigzag = [v for v in zigzag for _ in range(5)]  # 0.5 s runs, alternating
    assert len(plan_labels(zigzag, 5.0, 2).loc[0, "action"].split()) == 2
    assert len(plan_labels(zigzag, 5.0, 4).loc[0, "action"].split()) == 4


def test_one_action_labels_are_the_plans_of_length_one() -> None:
    velocities = [(0.0, 0.5)] * 15 + [(0.2, 0.0)] * 20
    single = label_commands(commands_table([i * 100 for i in range(35)], velocities), TIMEOUT_NS)
    assert single["action"].tolist() == plan_labels(velocities, np.inf, 1)["action"].tolist()
    with pytest.raises(ValueError, match="plan_actions"):
        plan_labels(velocities, 3.0, 5)
