"""Closed-loop evaluation: the oracle succeeds, stops and garbage never move, walls are hit."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from litevla.control import ExecutorConfig
from litevla.policy import Prediction, prediction_from_text
from litevla.sim.evaluate import (
    ConstantPolicy,
    EpisodeEval,
    EpisodeJudge,
    EvalConfig,
    OraclePolicy,
    PolicyFactory,
    evaluate,
    evaluate_episode,
    main_eval_sim,
    measured_latency_s,
)
from litevla.sim.robot import TurtleBotSim
from litevla.sim.world import SimConfig, obstacle_distance

SMALL = SimConfig(image_height=48, image_width=64)
SHORT = EvalConfig(sim=SMALL, time_limit_s=3.0)
WHOLE_CHUNKS = ExecutorConfig(execution="stop_and_wait")
"""Each chunk runs in full before the next query."""


def constant(text: str) -> PolicyFactory:
    return lambda sim: ConstantPolicy(text)


def assert_never_moved(episode: EpisodeEval) -> None:
    assert len(episode.trajectory) == round(SHORT.time_limit_s * SHORT.executor.control_rate_hz) + 1
    assert np.abs(np.array(episode.trajectory) - episode.trajectory[0]).max() < 1e-6


class OracleWithoutStop:
    """The oracle, except that it says garbage where it would say stop."""

    def __init__(self, sim: TurtleBotSim) -> None:
        self.oracle = OraclePolicy(sim)

    def predict(self, image: np.ndarray, instruction: str) -> Prediction:
        prediction = self.oracle.predict(image, instruction)
        return prediction_from_text("halt" if prediction.text == "stop" else prediction.text, {})


class DriveThenStop:
    """Drives for half a second at the first query, then says stop."""

    def __init__(self) -> None:
        self.queries = 0

    def predict(self, image: np.ndarray, instruction: str) -> Prediction:
        self.queries += 1
        return prediction_from_text("forward_0.2_0.5s" if self.queries == 1 else "stop", {})


def test_oracle_reaches_held_out_targets_without_collisions() -> None:
    report = evaluate(OraclePolicy, range(1000, 1005), EvalConfig(sim=SMALL), progress=False)
    assert sum(e.success for e in report.episodes) >= 4
    assert report.collision_rate == 0.0
    assert report.parse_failure_rate == 0.0
    for episode in report.episodes:
        if episode.success:
            assert episode.actions[-1] == "stop"
            assert episode.final_distance_m <= SMALL.success_radius_m
            assert episode.time_to_target_s == episode.sim_time_s < 60.0


def test_stop_never_moves_the_robot_and_fails() -> None:
    episode = evaluate_episode(constant("stop"), 1000, SHORT)
    assert_never_moved(episode)
    assert not episode.success and episode.time_to_target_s is None
    assert episode.queries == 60, "after a stop the executor asks again at the next tick"
    assert episode.parse_failures == 0


def test_a_stop_short_of_the_target_ends_the_episode_once_stalled_but_not_before() -> None:
    stalling = replace(SHORT, executor=WHOLE_CHUNKS, stall_s=1.0)
    episode = evaluate_episode(constant("stop"), 1000, stalling)
    assert episode.stalled and episode.outcome == "stalled" and not episode.success
    assert episode.queries == 20, "one second of ticks standing still, then it ends"
    episode = evaluate_episode(lambda sim: DriveThenStop(), 1000, stalling)
    assert 1.5 <= episode.sim_time_s < 2.0, "driving and slowing down are not standing still"
    assert episode.stalled
    assert not evaluate_episode(constant("stop"), 1000, SHORT).stalled


@pytest.mark.parametrize("text", ["forward_0.2", "go!"])
def test_garbage_never_moves_the_robot_and_every_query_is_a_parse_failure(text: str) -> None:
    episode = evaluate_episode(constant(text), 1000, SHORT)
    assert_never_moved(episode)
    assert not episode.success
    assert episode.queries == episode.parse_failures == 60
    assert episode.actions == (text,) * 60


def test_a_stop_that_did_not_parse_is_not_a_success() -> None:
    config = EvalConfig(sim=SMALL, time_limit_s=20.0)
    assert evaluate_episode(OraclePolicy, 1001, config).success
    episode = evaluate_episode(OracleWithoutStop, 1001, config)
    assert not episode.success
    assert episode.final_distance_m <= SMALL.success_radius_m
    assert episode.parse_failures > 0


def test_the_judge_needs_a_stop_held_in_the_target_zone_and_ends_a_stall() -> None:
    judge = EpisodeJudge(hold_ticks=3, stall_ticks=4)
    assert [judge.tick(True, "red", True, 0.0) for _ in range(3)] == [None, None, "success"]
    judge = EpisodeJudge(hold_ticks=3, stall_ticks=4)
    for stopped, zone in ((True, "red"), (True, "red"), (False, "red"), (True, "red")):
        assert judge.tick(stopped, zone, True, 0.0) is None, "a break in the stop restarts it"
    judge = EpisodeJudge(hold_ticks=3, stall_ticks=4)
    ticks = [judge.tick(True, "blue", False, 0.0) for _ in range(4)]
    assert ticks == [None, None, None, "stalled"], "a stop held at another cylinder stalls"
    assert judge.stopped_at == "blue"
    judge = EpisodeJudge(hold_ticks=3)
    assert all(judge.tick(True, None, False, 0.0) is None for _ in range(50)), "no stall limit"
    assert judge.stopped_at is None


def test_driving_into_a_wall_registers_collisions() -> None:
    def facing_wall(sim: TurtleBotSim) -> ConstantPolicy:
        half = sim.arena.size_m / 2
        ys = np.linspace(-half + 0.3, half - 0.3, 41)
        gaps = obstacle_distance(sim.arena, half - 0.5, ys, include_target=True)
        assert gaps.max() > 0.45, "test set-up: no free lane in front of the +x wall"
        sim.place(half - 0.5, float(ys[np.argmax(gaps)]), 0.0)
        return ConstantPolicy("forward_0.3_5.0s")

    episode = evaluate_episode(facing_wall, 0, replace(SHORT, executor=WHOLE_CHUNKS))
    assert episode.collided
    assert 0 < episode.collision_ticks < len(episode.trajectory) - 1  # free at first
    assert episode.queries == 1


def test_same_seed_and_policy_give_the_same_episode() -> None:
    config = EvalConfig(sim=SMALL, time_limit_s=8.0)
    first, second = (evaluate_episode(OraclePolicy, 1002, config) for _ in range(2))
    assert first.trajectory == second.trajectory
    assert first.actions == second.actions
    assert first.trajectory != evaluate_episode(OraclePolicy, 1003, config).trajectory


def test_time_limit_cuts_the_running_action() -> None:
    config = EvalConfig(sim=SMALL, executor=WHOLE_CHUNKS, time_limit_s=2.3)
    episode = evaluate_episode(constant("turn_left_0.5_5.0s"), 1000, config)
    assert episode.sim_time_s == pytest.approx(2.3)
    assert episode.queries == 1
    assert len(episode.trajectory) == 47


def test_replace_on_arrival_queries_back_to_back_while_the_chunk_runs() -> None:
    executor = ExecutorConfig(execution="replace_on_arrival", stale_timeout_s=2.0)
    config = EvalConfig(sim=SMALL, executor=executor, latency_s=(1.0,), time_limit_s=2.3)
    episode = evaluate_episode(constant("turn_left_0.5_5.0s"), 1000, config)
    assert episode.queries == 3, "asked at 0, 1 and 2 s"
    yaws = [pose[2] for pose in episode.trajectory]
    assert yaws[20] == pytest.approx(yaws[0]), "nothing moves before the first answer"
    assert yaws[-1] - yaws[20] == pytest.approx(0.5 * 1.3, abs=0.1)


def test_stop_and_wait_stands_still_while_each_query_runs() -> None:
    executor = ExecutorConfig(execution="stop_and_wait", stale_timeout_s=2.0)
    config = EvalConfig(sim=SMALL, executor=executor, latency_s=(1.0,), time_limit_s=4.5)
    episode = evaluate_episode(constant("turn_left_0.5_1.0s"), 1000, config)
    yaws = np.array([pose[2] for pose in episode.trajectory])
    turning = np.abs(np.diff(yaws)) > 0.01
    assert episode.queries == 3, "asked at 0, 2 and 4 s"
    assert not turning[:20].any() and turning[22:38].all() and not turning[42:58].any()


@pytest.mark.parametrize(
    ("execution", "turning_s"),
    [
        ("replace_on_arrival", 1.5),  # from the first answer at 0.5 s to the end
        ("stop_and_wait", 1.0),  # 0.5-1.3 s, then asked at 1.3 s and turning from 1.8 s
        ("latency_aware", 1.3),  # 0.5-1.3 s, then 1.5-2.0 s: 0.3 s of that chunk was done
    ],
)
def test_each_execution_policy_turns_for_as_long_as_it_should(execution, turning_s) -> None:
    executor = ExecutorConfig(execution=execution)
    config = EvalConfig(sim=SMALL, executor=executor, latency_s=(0.5,), time_limit_s=2.0)
    turned = evaluate_episode(constant("turn_left_0.5_0.8s"), 1000, config).trajectory
    assert turned[-1][2] - turned[0][2] == pytest.approx(0.5 * turning_s, abs=0.04)


def test_latencies_are_drawn_per_query_and_reproducibly() -> None:
    executor = ExecutorConfig(execution="replace_on_arrival", stale_timeout_s=3.0)
    config = EvalConfig(sim=SMALL, executor=executor, latency_s=(0.2, 1.0), time_limit_s=8.0)
    first, second = (evaluate_episode(constant("turn_left_0.5_5.0s"), 1000, config) for _ in "ab")
    assert first.trajectory == second.trajectory
    assert 8 < first.queries < 40, "some answers took 0.2 s and some 1 s"


def test_answers_from_frames_older_than_the_limit_never_move_the_robot() -> None:
    executor = ExecutorConfig(max_frame_age_s=2.0, stale_timeout_s=3.0)
    config = EvalConfig(sim=SMALL, executor=executor, latency_s=(1.0,), time_limit_s=3.0)
    episode = evaluate_episode(constant("forward_0.2_5.0s"), 1000, config)
    assert episode.discarded == 0
    with pytest.raises(ValueError, match=r"max_frame_age_s=0.5 s .* latency of 1 s"):
        EvalConfig(executor=ExecutorConfig(max_frame_age_s=0.5), latency_s=(1.0,))


def test_a_latency_from_a_benchmark_file_is_read_per_query(tmp_path: Path) -> None:
    bench = tmp_path / "bench.json"
    bench.write_text(json.dumps({"rows": [{"backend": "gguf", "totals_s": [1.0, 1.5]}]}))
    assert measured_latency_s(bench, "gguf") == (1.0, 1.5)
    with pytest.raises(ValueError, match="no row for backend 'torch'"):
        measured_latency_s(bench, "torch")


def test_control_period_must_be_whole_physics_steps() -> None:
    with pytest.raises(ValueError, match="whole number"):
        EvalConfig(executor=ExecutorConfig(control_rate_hz=30.0))


def test_main_eval_sim_writes_report_and_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    report = main_eval_sim(constant("stop"), [1000, 1001], tmp_path / "eval", SHORT)
    written = json.loads((tmp_path / "eval" / "eval.json").read_text())
    assert written["success_rate"] == report.success_rate == 0.0
    assert written["mean_time_to_target_s"] is None
    assert [e["seed"] for e in written["episodes"]] == [1000, 1001]
    assert written["episodes"][0]["outcome"] == "timeout"
    assert written["config"]["time_limit_s"] == 3.0
    assert (tmp_path / "eval" / "trajectories.png").stat().st_size > 0
    assert "2 episodes: success 0%" in capsys.readouterr().out
