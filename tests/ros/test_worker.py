"""The inference node's newest-frame worker on a fake clock: no rclpy, no threads, no sleeping."""

import threading

import numpy as np
import pytest

from litevla.control import ChunkExecutor, ExecutorConfig
from litevla.policy import prediction_from_text
from litevla.ros.convert import FrameError
from litevla.ros.worker import FUTURE_TOLERANCE_S, NewestFrameWorker, warm_up


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class SlowPolicy:
    """Answers ``text`` after ``latency_s`` of fake time; keeps the frames it was given."""

    def __init__(self, clock: Clock, latency_s: float, text: str = "forward_0.2_3.0s") -> None:
        self.clock, self.latency_s, self.text = clock, latency_s, text
        self.frames: list[int] = []
        self.instructions: list[str] = []
        self.fail = False

    def predict(self, image, instruction):
        self.frames.append(int(image[0, 0, 0]))
        self.instructions.append(instruction)
        self.clock.now += self.latency_s
        if self.fail:
            raise RuntimeError("the policy broke")
        return prediction_from_text(self.text, {"total": self.latency_s})


def frame(n: int) -> np.ndarray:
    return np.full((4, 4, 3), n, dtype=np.uint8)


def setup(execution="latency_aware", latency_s=1.0, max_frame_age_s=2.0, text="forward_0.2_3.0s"):
    clock = Clock()
    config = ExecutorConfig(
        stale_timeout_s=10.0, execution=execution, max_frame_age_s=max_frame_age_s
    )
    executor = ChunkExecutor(config, clock)
    policy = SlowPolicy(clock, latency_s, text)
    decoded: list = []
    warnings: list[tuple[str, str]] = []

    def decode(msg):
        decoded.append(msg)
        if isinstance(msg, str):
            raise FrameError(f"frame {msg!r} does not decode")
        return msg

    worker = NewestFrameWorker(
        policy,
        executor,
        decode,
        "drive to the red cylinder",
        clock,
        max_frame_age_s,
        warn=lambda kind, text: warnings.append((kind, text)),
    )
    return clock, executor, policy, worker, decoded, warnings


def test_frames_are_never_queued_and_only_the_taken_one_is_decoded():
    clock, _, policy, worker, decoded, _ = setup(execution="replace_on_arrival")
    for n in range(5):
        worker.offer(frame(n), clock.now)
        clock.now += 0.1
    query = worker.step()
    assert policy.frames == [4] and len(decoded) == 1
    assert query.frame_time_s == pytest.approx(100.4) and query.executed
    assert query.frame_age_s == pytest.approx(1.1)  # waited 0.1 s, thought 1.0 s
    assert worker.step() is None, "that frame was taken; nothing new has arrived"


def test_stamps_from_the_future_or_older_than_the_limit_are_refused_and_counted():
    clock, _, policy, worker, _, warnings = setup()
    worker.offer(frame(1), clock.now + FUTURE_TOLERANCE_S + 0.01)
    worker.offer(frame(2), clock.now - 2.5)
    worker.offer(frame(3), 0.0)
    assert worker.step() is None and policy.frames == []
    assert worker.counts["refused_stamps"] == 3
    assert [kind for kind, _ in warnings] == ["refused_stamps"] * 3
    assert "ahead of the node's clock" in warnings[0][1]
    assert "2.500 s old" in warnings[1][1] and "zero (unset)" in warnings[2][1]
    worker.offer(frame(4), clock.now + FUTURE_TOLERANCE_S / 2)  # clock granularity: accepted
    assert worker.step() is not None and policy.frames == [4]


def test_an_undecodable_frame_is_counted_and_the_next_one_is_used():
    clock, executor, policy, worker, _, warnings = setup()
    worker.offer("garbage", clock.now)
    assert worker.step() is None and worker.counts["rejected_frames"] == 1
    assert "'garbage' does not decode" in warnings[-1][1]
    worker.offer(frame(7), clock.now)
    assert worker.step().executed and policy.frames == [7]
    assert executor.command().linear_x == 0.2


def test_latency_aware_takes_only_frames_taken_after_the_running_chunk_took_effect():
    clock, executor, policy, worker, _, _ = setup(latency_s=1.0)
    worker.offer(frame(1), clock.now)  # t = 100
    clock.now += 0.5
    worker.offer(frame(2), clock.now)  # replaces frame 1 before the worker took it
    worker.step()  # query on frame 2 (the newest) ends at 101.5; the chunk is anchored at 100.5
    assert policy.frames == [2]
    worker.offer(frame(3), 101.0)  # taken while the answer was still being computed
    assert worker.step() is None, "frame 3 cannot show the new chunk's motion"
    assert executor.command().linear_x == 0.2
    clock.now += 0.1
    worker.offer(frame(4), clock.now)  # taken after the chunk took effect
    assert worker.step() is not None and policy.frames == [2, 4]


def test_stop_and_wait_waits_for_a_frame_taken_after_the_chunk_ended():
    clock, executor, policy, worker, _, _ = setup(
        execution="stop_and_wait", text="forward_0.2_1.0s"
    )
    worker.offer(frame(1), clock.now)
    worker.step()
    for _ in range(9):  # during the 1 s chunk
        clock.now += 0.1
        worker.offer(frame(2), clock.now)
        assert worker.step() is None
    clock.now += 0.2
    assert executor.command().linear_x == 0.0
    worker.offer(frame(3), clock.now)
    assert worker.step() is not None and policy.frames == [1, 3]


def test_a_frame_that_waited_beyond_the_age_limit_is_dropped_not_used():
    clock, _, policy, worker, _, _ = setup(execution="stop_and_wait", text="forward_0.2_3.0s")
    worker.offer(frame(1), clock.now)
    worker.step()
    worker.offer(frame(2), clock.now)  # not wanted while the 3 s chunk runs
    clock.now += 3.5  # chunk over, and frame 2 is now older than max_frame_age_s
    assert worker.step() is None and policy.frames == [1]
    worker.offer(frame(3), clock.now)
    assert worker.step() is not None and policy.frames == [1, 3]


def test_a_prediction_on_a_frame_older_than_the_limit_is_discarded_and_never_moves():
    clock, executor, _, worker, _, _ = setup(latency_s=2.5, max_frame_age_s=2.0)
    worker.offer(frame(1), clock.now)
    query = worker.step()
    assert not query.executed and query.frame_age_s == pytest.approx(2.5)
    assert executor.discarded == 1 and executor.command().linear_x == 0.0


def test_a_disabled_worker_takes_no_frame_and_drops_an_answer_that_finishes_after():
    clock, executor, policy, worker, _, _ = setup()
    worker.offer(frame(1), clock.now)
    worker.step()
    assert executor.command().linear_x == 0.2
    worker.set_enabled(False)
    assert executor.command().linear_x == 0.0, "the running chunk is dropped"
    clock.now += 0.1
    worker.offer(frame(2), clock.now)
    assert worker.step() is None and policy.frames == [1]

    def disable_mid_query(image, instruction, predict=policy.predict):
        worker.set_enabled(False)
        return predict(image, instruction)

    worker.set_enabled(True)
    policy.predict = disable_mid_query
    assert worker.step() is None and worker.counts["dropped_disabled"] == 1
    assert executor.command().linear_x == 0.0


def test_a_new_instruction_stops_the_old_chunk_and_drops_an_answer_to_the_old_one():
    clock, executor, policy, worker, _, _ = setup(execution="replace_on_arrival")
    worker.offer(frame(1), clock.now)
    worker.step()
    assert executor.command().linear_x == 0.2
    worker.set_instruction("drive to the blue cylinder")
    assert executor.command().linear_x == 0.0, "the chunk planned for red stops"

    def switch_mid_query(image, instruction, predict=policy.predict):
        worker.set_instruction("drive to the green cylinder")
        return predict(image, instruction)

    policy.predict = switch_mid_query
    worker.offer(frame(2), clock.now)
    assert worker.step() is None and worker.counts["dropped_old_instruction"] == 1
    assert executor.command().linear_x == 0.0, "an answer to blue never moves the robot"
    del policy.predict
    worker.offer(frame(3), clock.now)
    assert worker.step().executed
    assert policy.instructions[-1] == "drive to the green cylinder"


def test_without_a_valid_instruction_no_frame_is_taken_and_the_robot_stands():
    clock, executor, policy, worker, _, _ = setup(execution="replace_on_arrival")
    worker.offer(frame(1), clock.now)
    worker.step()
    worker.set_instruction(None)
    assert executor.command().linear_x == 0.0 and worker.instruction is None
    worker.offer(frame(2), clock.now)
    assert worker.step() is None and policy.frames == [1]
    worker.set_instruction("drive to the red cylinder")
    assert worker.step().executed and policy.frames == [1, 2]


def test_a_policy_exception_stops_the_robot_and_the_worker_goes_on():
    clock, executor, policy, worker, _, warnings = setup()
    worker.offer(frame(1), clock.now)
    worker.step()
    policy.fail = True
    clock.now += 0.1
    worker.offer(frame(2), clock.now)
    assert worker.step() is None
    assert executor.command().reason == "fault" and worker.counts["policy_errors"] == 1
    assert "the policy broke" in warnings[-1][1]


def test_run_wakes_on_each_frame_and_stop_ends_it():
    clock, _, policy, worker, _, _ = setup(execution="replace_on_arrival", latency_s=0.0)
    done = threading.Event()
    worker.report = lambda query: done.set()
    thread = threading.Thread(target=worker.run, args=(10.0,))
    thread.start()
    worker.offer(frame(5), clock.now)
    assert done.wait(5.0), "the arrival woke the waiting worker"
    worker.stop()
    thread.join(5.0)
    assert not thread.is_alive() and policy.frames == [5]


def test_warm_up_measures_one_query():
    clock = Clock()
    assert warm_up(SlowPolicy(clock, 2.5), "drive", clock) == pytest.approx(2.5)
