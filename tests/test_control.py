"""The chunk executor on a fake clock: chunks run, get replaced, end, and the watchdog stops."""

import pytest

from litevla.actions import SafetyLimits, format_action, parse_action
from litevla.control import ChunkExecutor, Command, ExecutorConfig
from litevla.policy import prediction_from_text


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


@pytest.fixture
def run():
    """An executor whose every answer replaces the running chunk: the behaviour that all
    execution policies share (the differences have their own tests below)."""
    clock = Clock()
    config = ExecutorConfig(stale_timeout_s=1.0, execution="replace_on_arrival")
    return clock, ChunkExecutor(config, clock)


def predict(text):
    return prediction_from_text(text, {})


def test_idle_until_the_first_prediction(run):
    _, executor = run
    assert executor.command() == Command(0.0, 0.0, "idle")


def test_a_chunk_runs_for_its_duration_then_stops(run):
    clock, executor = run
    executor = ChunkExecutor(ExecutorConfig(stale_timeout_s=5.0), clock)
    executor.submit(predict("forward_0.2_3.0s"), clock.now)
    for t in (0.0, 1.0, 2.95):
        clock.now = 100.0 + t
        assert executor.command() == Command(0.2, 0.0, "executing")
    clock.now = 103.0
    assert executor.command() == Command(0.0, 0.0, "chunk_done")


def test_turns_follow_rep_103(run):
    clock, executor = run
    executor.submit(predict("turn_left_0.5_1.0s"), clock.now)
    assert executor.command() == Command(0.0, 0.5, "executing")
    executor.submit(predict("turn_right_0.25_1.0s"), clock.now)
    assert executor.command() == Command(0.0, -0.25, "executing")
    executor.submit(predict("backward_0.1_1.0s"), clock.now)
    assert executor.command() == Command(-0.1, 0.0, "executing")


def test_a_newer_prediction_replaces_the_running_chunk_and_restarts_its_clock(run):
    clock, executor = run
    executor.submit(predict("forward_0.2_1.0s"), clock.now)
    clock.now += 0.9
    executor.submit(predict("turn_left_0.5_1.0s"), clock.now)
    clock.now += 0.5
    assert executor.command() == Command(0.0, 0.5, "executing")


@pytest.mark.parametrize("text", ["stop", "forward_9.0_1.0s", "go left", "", "forward_0.2_1.0s "])
def test_stop_and_anything_unparsed_give_zero_velocity(run, text):
    clock, executor = run
    executor.submit(predict("forward_0.2_3.0s"), clock.now)
    executor.submit(predict(text), clock.now)
    command = executor.command()
    assert (command.linear_x, command.angular_z) == (0.0, 0.0)
    assert command.reason == ("stop" if text == "stop" else "unparsed")


def test_the_watchdog_stops_a_long_chunk_when_predictions_stall(run):
    clock, executor = run
    executor.submit(predict("forward_0.2_5.0s"), clock.now)
    clock.now += 1.0
    assert executor.command().reason == "executing"
    clock.now += 0.01
    assert executor.command() == Command(0.0, 0.0, "stale")
    executor.submit(predict("forward_0.2_5.0s"), clock.now)
    assert executor.command().reason == "executing", "a fresh prediction resumes"


def test_a_policy_fault_stops_until_the_next_prediction(run):
    clock, executor = run
    executor.submit(predict("forward_0.2_5.0s"), clock.now)
    executor.fault("RuntimeError: boom")
    assert executor.command() == Command(0.0, 0.0, "fault")
    executor.submit(predict("turn_left_0.5_1.0s"), clock.now)
    assert executor.command().reason == "executing"


def test_the_executor_enforces_its_own_limits(run):
    clock, _ = run
    strict = ChunkExecutor(ExecutorConfig(limits=SafetyLimits(max_linear_mps=0.1)), clock)
    prediction = predict("forward_0.2_1.0s")  # valid under the default limits
    assert prediction.parsed and format_action(parse_action(prediction.text)) == prediction.text
    strict.submit(prediction, clock.now)
    assert strict.command() == Command(0.0, 0.0, "unparsed")


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match="control_rate_hz"):
        ExecutorConfig(control_rate_hz=0)


def test_after_close_nothing_moves_the_robot_again(run):
    clock, executor = run
    executor.submit(predict("forward_0.2_5.0s"), clock.now)
    executor.close()
    executor.submit(predict("forward_0.2_5.0s"), clock.now)  # a query that finished during shutdown
    assert executor.command() == Command(0.0, 0.0, "closed")


def executor_for(clock, execution, **fields):
    return ChunkExecutor(ExecutorConfig(execution=execution, **fields), clock)


def assert_runs_for(clock, executor, seconds, command, then):
    """``command`` until ``seconds`` from now, then a command for the reason ``then``."""
    clock.now += seconds - 0.01
    assert executor.command() == command
    clock.now += 0.02
    assert executor.command().reason == then


def test_latency_aware_skips_what_the_robot_already_drove_of_a_continued_motion():
    clock = Clock()
    executor = executor_for(clock, "latency_aware")
    executor.submit(predict("forward_0.2_1.0s"), frame_time_s=clock.now)
    clock.now += 0.6
    executor.submit(predict("forward_0.2_1.0s"), frame_time_s=clock.now - 0.3)
    clock.now += 0.69  # 0.3 s of it had been driven when it arrived
    assert executor.command() == Command(0.2, 0.0, "executing")
    clock.now += 0.02
    assert executor.command() == Command(0.0, 0.0, "chunk_done")


def test_latency_aware_runs_a_new_motion_in_full_from_its_arrival():
    clock = Clock()
    executor = executor_for(clock, "latency_aware")
    executor.submit(predict("forward_0.2_3.0s"), frame_time_s=clock.now)
    clock.now += 1.0
    executor.submit(predict("turn_left_0.5_0.5s"), frame_time_s=clock.now - 1.0)
    clock.now += 0.49  # shorter than its latency, yet none of it has been done
    assert executor.command() == Command(0.0, 0.5, "executing")
    clock.now += 0.02
    assert executor.command().reason == "chunk_done"


def test_latency_aware_drops_a_chunk_the_robot_has_already_driven_in_full():
    clock = Clock()
    executor = executor_for(clock, "latency_aware", stale_timeout_s=5.0)
    executor.submit(predict("forward_0.2_2.0s"), frame_time_s=clock.now)
    clock.now += 1.5
    executor.submit(predict("forward_0.2_0.5s"), frame_time_s=clock.now - 1.0)
    assert executor.command() == Command(0.0, 0.0, "chunk_done")


def test_latency_aware_counts_only_the_time_the_motion_really_ran():
    clock = Clock()
    executor = executor_for(clock, "latency_aware", stale_timeout_s=5.0)
    executor.submit(predict("turn_left_0.5_0.5s"), frame_time_s=clock.now)
    clock.now += 1.0  # the turn ended 0.5 s ago; the robot has stood still since
    executor.submit(predict("turn_left_0.5_1.0s"), frame_time_s=clock.now - 0.8)
    clock.now += 0.69  # 0.3 s of the new turn (100.2 to 100.5) had been done
    assert executor.command() == Command(0.0, 0.5, "executing")
    clock.now += 0.02
    assert executor.command().reason == "chunk_done"


def test_latency_aware_counts_a_faster_drive_by_the_distance_it_covered():
    """The robot drove 0.2 m in the second since the frame; the new plan's slow 0.05 m and
    the first 0.15 m of its next drive are behind it, so only 0.05 m of driving is left."""
    clock = Clock()
    executor = executor_for(clock, "latency_aware")
    executor.submit(predict("forward_0.2_3.0s"), clock.now)
    frame = clock.now
    clock.now += 1.0
    executor.submit(predict("forward_0.1_0.5s forward_0.2_1.0s stop"), frame)
    assert_runs_for(clock, executor, 0.25, Command(0.2, 0.0, "executing"), then="stop")


def test_latency_aware_counts_a_slower_turn_by_the_angle_it_covered():
    clock = Clock()
    executor = executor_for(clock, "latency_aware")
    executor.submit(predict("turn_left_0.25_2.0s"), clock.now)
    frame = clock.now
    clock.now += 1.0  # 0.25 rad of the new plan's 0.5 rad turn at 0.5 rad/s: 0.5 s of it
    executor.submit(predict("turn_left_0.5_1.0s"), frame)
    assert_runs_for(clock, executor, 0.5, Command(0.0, 0.5, "executing"), then="chunk_done")


def test_latency_aware_leaves_out_a_turn_beyond_the_plans_and_counts_the_drive_after_it():
    """The robot turned 0.5 rad and drove 0.1 m since the frame; the plan turns 0.25 rad, then
    drives 0.2 m: its turn is done (the extra quarter is not in it) and half its drive."""
    clock = Clock()
    executor = executor_for(clock, "latency_aware", stale_timeout_s=5.0)
    executor.submit(predict("turn_left_0.5_1.0s forward_0.2_2.0s"), clock.now)
    frame = clock.now
    clock.now += 1.5
    executor.submit(predict("turn_left_0.5_0.5s forward_0.2_1.0s"), frame)
    assert_runs_for(clock, executor, 0.5, Command(0.2, 0.0, "executing"), then="chunk_done")


def test_replace_on_arrival_runs_a_chunk_in_full_from_its_arrival():
    clock = Clock()
    executor = executor_for(clock, "replace_on_arrival")
    executor.submit(predict("forward_0.2_1.0s"), frame_time_s=clock.now - 0.6)
    clock.now += 0.99
    assert executor.command() == Command(0.2, 0.0, "executing")
    assert executor.wants_frame(clock.now - 5.0), "it queries whatever frame is newest"


def test_latency_aware_waits_for_a_frame_that_shows_the_running_chunk():
    clock = Clock()
    executor = executor_for(clock, "latency_aware")
    assert executor.wants_frame(clock.now - 0.3), "nothing runs yet: any frame will do"
    executor.submit(predict("forward_0.2_3.0s"), frame_time_s=clock.now - 0.5)
    assert not executor.wants_frame(clock.now - 0.01)
    assert executor.wants_frame(clock.now)
    clock.now += 0.1
    assert executor.wants_frame(clock.now - 0.05)


def test_stop_and_wait_queries_only_once_the_chunk_has_ended():
    clock = Clock()
    executor = executor_for(clock, "stop_and_wait", stale_timeout_s=1.0)
    executor.submit(predict("forward_0.2_3.0s"), frame_time_s=clock.now - 1.0)
    for elapsed in (0.0, 1.5, 2.9):  # no answer is awaited while the chunk runs: no watchdog
        clock.now = 100.0 + elapsed
        assert executor.command() == Command(0.2, 0.0, "executing")
        assert not executor.wants_frame(clock.now)
    clock.now = 103.0
    assert executor.command() == Command(0.0, 0.0, "chunk_done"), "still while it thinks"
    assert not executor.wants_frame(102.9), "a frame from before the chunk ended"
    assert executor.wants_frame(103.0)
    clock.now = 104.01
    assert executor.command() == Command(0.0, 0.0, "stale"), "the watchdog counts from the end"


def test_stop_and_wait_queries_again_at_once_after_a_stop():
    clock = Clock()
    executor = executor_for(clock, "stop_and_wait")
    executor.submit(predict("stop"), frame_time_s=clock.now)
    assert executor.command() == Command(0.0, 0.0, "stop")
    assert executor.wants_frame(clock.now)


@pytest.mark.parametrize("execution", ["stop_and_wait", "replace_on_arrival", "latency_aware"])
def test_a_prediction_on_a_frame_older_than_the_limit_is_discarded_and_counted(execution):
    clock = Clock()
    executor = executor_for(clock, execution, max_frame_age_s=1.0, stale_timeout_s=1.0)
    executor.submit(predict("turn_left_0.5_5.0s"), frame_time_s=clock.now)
    clock.now += 0.5
    assert not executor.submit(predict("forward_0.3_5.0s"), frame_time_s=clock.now - 1.01)
    assert executor.discarded == 1
    assert executor.command() == Command(0.0, 0.5, "executing"), "the running chunk goes on"
    assert executor.submit(predict("forward_0.3_5.0s"), frame_time_s=clock.now - 0.99)
    assert executor.command() == Command(0.3, 0.0, "executing")


def test_too_old_answers_alone_end_in_the_watchdog_stop():
    clock = Clock()
    executor = executor_for(clock, "latency_aware", max_frame_age_s=1.0, stale_timeout_s=1.0)
    executor.submit(predict("forward_0.2_5.0s"), frame_time_s=clock.now)
    for _ in range(3):
        clock.now += 0.4
        executor.submit(predict("forward_0.2_5.0s"), frame_time_s=clock.now - 2.0)
    assert executor.command() == Command(0.0, 0.0, "stale")
    assert executor.discarded == 3


def test_a_latency_the_watchdog_would_cut_is_refused_naming_both_numbers():
    config = ExecutorConfig(stale_timeout_s=1.5, max_frame_age_s=4.0)
    config.check_latency(1.2)
    with pytest.raises(ValueError, match=r"stale_timeout_s=1.5 s .* latency of 2.5 s"):
        config.check_latency(2.5)
    with pytest.raises(ValueError, match="max_frame_age_s"):
        ExecutorConfig(stale_timeout_s=9.0, max_frame_age_s=2.0).check_latency(2.5)


def test_an_unknown_execution_policy_is_refused():
    with pytest.raises(ValueError, match="execution"):
        ExecutorConfig(execution="wait_and_see")


def test_covering_raises_only_the_limits_that_leave_no_room_for_the_latency():
    config = ExecutorConfig(stale_timeout_s=1.5, max_frame_age_s=9.0).covering(2.0)
    assert (config.stale_timeout_s, config.max_frame_age_s) == (3.5, 9.0)
    config.check_latency(2.0)
    assert ExecutorConfig().covering(0.01) == ExecutorConfig()


def test_a_plan_runs_its_actions_one_after_the_other_then_holds_its_stop(run):
    clock, executor = run
    executor = ChunkExecutor(ExecutorConfig(stale_timeout_s=5.0), clock)
    executor.submit(predict("turn_left_0.5_1.0s forward_0.2_1.5s stop"), clock.now)
    expected = {0.0: (0.0, 0.5), 0.95: (0.0, 0.5), 1.0: (0.2, 0.0), 2.45: (0.2, 0.0)}
    for t, (linear, angular) in expected.items():
        clock.now = 100.0 + t
        assert executor.command() == Command(linear, angular, "executing"), t
    clock.now = 102.5
    assert executor.command() == Command(0.0, 0.0, "stop")
    executor.submit(predict("forward_0.1_0.5s turn_right_0.2_0.5s"), clock.now)
    clock.now += 0.75
    assert executor.command() == Command(0.0, -0.2, "executing")
    clock.now += 0.25
    assert executor.command() == Command(0.0, 0.0, "chunk_done")


def test_one_action_beyond_the_limits_stops_the_whole_plan(run):
    clock, executor = run
    executor.config = ExecutorConfig(limits=SafetyLimits(max_duration_s=2.0))
    executor.submit(predict("forward_0.2_1.0s forward_0.2_3.0s"), clock.now)
    assert executor.command() == Command(0.0, 0.0, "unparsed")


def test_stop_and_wait_waits_for_the_whole_plan():
    clock = Clock()
    executor = ChunkExecutor(ExecutorConfig(execution="stop_and_wait"), clock)
    executor.submit(predict("turn_left_0.5_1.0s forward_0.2_1.5s"), clock.now)
    clock.now += 2.0
    assert not executor.wants_frame(clock.now)
    clock.now += 0.5
    assert executor.wants_frame(clock.now)


def test_latency_aware_skips_the_part_of_a_plan_the_robot_already_did_action_by_action():
    """The new plan, laid out from its frame, agrees with the turn and the first 0.5 s of the
    drive the robot executed since then: it goes on 1.0 s into the plan, not from its start."""
    clock = Clock()
    executor = ChunkExecutor(ExecutorConfig(execution="latency_aware"), clock)
    executor.submit(predict("turn_left_0.5_0.5s forward_0.2_2.0s"), clock.now)
    frame = clock.now  # the next query's frame, taken as the first plan took effect
    clock.now += 1.0
    executor.submit(predict("turn_left_0.5_0.5s forward_0.2_1.0s turn_right_0.5_1.0s"), frame)
    assert executor.command() == Command(0.2, 0.0, "executing")
    clock.now += 0.45
    assert executor.command() == Command(0.2, 0.0, "executing")
    clock.now += 0.1
    assert executor.command() == Command(0.0, -0.5, "executing")


def test_latency_aware_runs_a_plan_from_where_it_parts_from_what_the_robot_did():
    """The robot turned 1.0 s where the new plan turns 0.5 s: the plan's turn is done, and its
    drive runs in full from the arrival (the robot has driven none of it)."""
    clock = Clock()
    executor = ChunkExecutor(ExecutorConfig(execution="latency_aware"), clock)
    executor.submit(predict("turn_left_0.5_1.0s forward_0.2_1.0s"), clock.now)
    frame = clock.now
    clock.now += 1.0
    executor.submit(predict("turn_left_0.5_0.5s forward_0.2_1.0s"), frame)
    assert executor.command() == Command(0.2, 0.0, "executing")
    clock.now += 0.95
    assert executor.command() == Command(0.2, 0.0, "executing")
    clock.now += 0.1
    assert executor.command() == Command(0.0, 0.0, "chunk_done")
