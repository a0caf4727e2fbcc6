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
    clock = Clock()
    return clock, ChunkExecutor(ExecutorConfig(stale_timeout_s=1.0), clock)


def predict(text):
    return prediction_from_text(text, {})


def test_idle_until_the_first_prediction(run):
    _, executor = run
    assert executor.command() == Command(0.0, 0.0, "idle")


def test_a_chunk_runs_for_its_duration_then_stops(run):
    clock, executor = run
    executor = ChunkExecutor(ExecutorConfig(stale_timeout_s=5.0), clock)
    executor.submit(predict("forward_0.2_3.0s"))
    for t in (0.0, 1.0, 2.95):
        clock.now = 100.0 + t
        assert executor.command() == Command(0.2, 0.0, "executing")
    clock.now = 103.0
    assert executor.command() == Command(0.0, 0.0, "chunk_done")


def test_turns_follow_rep_103(run):
    _, executor = run
    executor.submit(predict("turn_left_0.5_1.0s"))
    assert executor.command() == Command(0.0, 0.5, "executing")
    executor.submit(predict("turn_right_0.25_1.0s"))
    assert executor.command() == Command(0.0, -0.25, "executing")
    executor.submit(predict("backward_0.1_1.0s"))
    assert executor.command() == Command(-0.1, 0.0, "executing")


def test_a_newer_prediction_replaces_the_running_chunk_and_restarts_its_clock(run):
    clock, executor = run
    executor.submit(predict("forward_0.2_1.0s"))
    clock.now += 0.9
    executor.submit(predict("turn_left_0.5_1.0s"))
    clock.now += 0.5
    assert executor.command() == Command(0.0, 0.5, "executing")


@pytest.mark.parametrize("text", ["stop", "forward_9.0_1.0s", "go left", "", "forward_0.2_1.0s "])
def test_stop_and_anything_unparsed_give_zero_velocity(run, text):
    _, executor = run
    executor.submit(predict("forward_0.2_3.0s"))
    executor.submit(predict(text))
    command = executor.command()
    assert (command.linear_x, command.angular_z) == (0.0, 0.0)
    assert command.reason == ("stop" if text == "stop" else "unparsed")


def test_the_watchdog_stops_a_long_chunk_when_predictions_stall(run):
    clock, executor = run
    executor.submit(predict("forward_0.2_5.0s"))
    clock.now += 1.0
    assert executor.command().reason == "executing"
    clock.now += 0.01
    assert executor.command() == Command(0.0, 0.0, "stale")
    executor.submit(predict("forward_0.2_5.0s"))
    assert executor.command().reason == "executing", "a fresh prediction resumes"


def test_a_policy_fault_stops_until_the_next_prediction(run):
    _, executor = run
    executor.submit(predict("forward_0.2_5.0s"))
    executor.fault("RuntimeError: boom")
    assert executor.command() == Command(0.0, 0.0, "fault")
    executor.submit(predict("turn_left_0.5_1.0s"))
    assert executor.command().reason == "executing"


def test_the_executor_enforces_its_own_limits(run):
    clock, _ = run
    strict = ChunkExecutor(ExecutorConfig(limits=SafetyLimits(max_linear_mps=0.1)), clock)
    prediction = predict("forward_0.2_1.0s")  # valid under the default limits
    assert prediction.parsed and format_action(parse_action(prediction.text)) == prediction.text
    strict.submit(prediction)
    assert strict.command() == Command(0.0, 0.0, "unparsed")


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match="control_rate_hz"):
        ExecutorConfig(control_rate_hz=0)


def test_after_close_nothing_moves_the_robot_again(run):
    _, executor = run
    executor.submit(predict("forward_0.2_5.0s"))
    executor.close()
    executor.submit(predict("forward_0.2_5.0s"))  # a query that finished during shutdown
    assert executor.command() == Command(0.0, 0.0, "closed")
