"""The scripted operator: reaches the target without collisions, with paper-like labels."""

from collections import Counter
from dataclasses import dataclass

import numpy as np
import pytest

from litevla.actions import VERBS, label_from_velocity
from litevla.sim.operator import Operator, OperatorConfig, PathPlanner
from litevla.sim.robot import TurtleBotSim
from litevla.sim.world import SimConfig

SEEDS = range(1000, 1030)
TIME_LIMIT_S = 60.0


@dataclass(frozen=True)
class Drive:
    reached: bool
    done: bool
    collision_ticks: int
    labels: Counter


def _drive(seed: int) -> Drive:
    """One physics-only episode with the default operator; every command labelled."""
    config = OperatorConfig()
    sim = TurtleBotSim(seed, SimConfig())
    operator = Operator(sim, config, np.random.default_rng(seed))
    labels: Counter = Counter()
    collision_ticks = 0
    while not operator.done and sim.time_s < TIME_LIMIT_S:
        linear, angular = operator.command()
        labels[label_from_velocity(linear, angular, 1 / config.control_rate_hz).verb] += 1
        sim.step(linear, angular, 1 / config.control_rate_hz)
        collision_ticks += sim.in_collision()
    return Drive(sim.reached_target(), operator.done, collision_ticks, labels)


@pytest.fixture(scope="module")
def drives() -> list[Drive]:
    return [_drive(seed) for seed in SEEDS]


def test_operator_reaches_the_target_on_most_seeds(drives: list[Drive]) -> None:
    successes = sum(d.reached and d.done for d in drives)
    assert successes >= 0.9 * len(drives)


def test_operator_does_not_bump_into_things(drives: list[Drive]) -> None:
    assert sum(d.collision_ticks > 0 for d in drives) <= 1


def test_every_action_class_is_recorded(drives: list[Drive]) -> None:
    # Off-centre starts give the turns and the closest near-target starts the reversing; the
    # share of forward and stop is larger than the paper's balanced classes, since the default
    # task is to drive to a target in view.
    total = sum((d.labels for d in drives), Counter())
    share = {verb: total[verb] / total.total() for verb in VERBS}
    assert 0.003 <= share["backward"] <= 0.1, share
    assert min(share["turn_left"], share["turn_right"]) >= 0.04, share
    assert max(share["forward"], share["stop"]) <= 0.6, share


def test_the_operator_turns_until_aligned_then_drives_until_the_error_grows() -> None:
    # A turn ends at `aligned_below_rad` (0.07), well inside the band in which a drive goes on
    # (up to `turn_above_rad`, 0.15), so drives do not run along the bearing of the switch.
    sim = TurtleBotSim(1000, SimConfig(start_close_to_target_prob=0.0))
    operator = Operator(sim, OperatorConfig(), np.random.default_rng(0))
    x, y, _ = sim.arena.start_pose
    facing = np.arctan2(sim.arena.target.y - y, sim.arena.target.x - x)
    verbs = []
    for error in (0.4, 0.1, 0.05, 0.1, 0.2, 0.05, -0.4):
        sim.place(x, y, facing - error)  # the target lies `error` rad to the left
        verbs.append(label_from_velocity(*operator.command(), 0.05).verb)
    assert verbs == [
        "turn_left",
        "turn_left",
        "forward",
        "forward",
        "turn_left",
        "forward",
        "turn_right",
    ]


def test_the_path_ends_at_the_target_centre_not_its_grid_cell() -> None:
    sim = TurtleBotSim(1000, SimConfig())
    x, y, _ = sim.arena.start_pose
    end = PathPlanner(sim.arena, sim.config.base_radius_m, OperatorConfig()).path(x, y)[-1]
    assert end == (sim.arena.target.x, sim.arena.target.y)


def test_operator_holds_the_stop_at_the_end(drives: list[Drive]) -> None:
    hold_ticks = OperatorConfig().stop_hold_s * OperatorConfig().control_rate_hz
    assert all(d.labels["stop"] >= hold_ticks for d in drives if d.done)


def test_a_searching_operator_turns_left_until_the_target_is_in_view_then_reaches_it() -> None:
    # Under `shorter`, a search's first turn goes to the hidden target's side, which its frames
    # cannot show; under `left` every turn before the target is in view goes left.
    from litevla.sim.suite import SuiteConfig, family_seeds, make_episode
    from litevla.sim.world import in_field_of_view

    suite = SuiteConfig()
    first_turns = {"shorter": Counter(), "left": Counter()}
    for seed in family_seeds("dev", "search")[:8]:
        episode = make_episode("search", seed, suite)
        for rule in first_turns:
            config = OperatorConfig(search_turn=rule)
            sim = TurtleBotSim(episode.arena, suite.sim)
            operator = Operator(sim, config, np.random.default_rng(seed))
            seen = False
            while not operator.done and sim.time_s < TIME_LIMIT_S:
                pose = sim.pose()
                view = (pose.x, pose.y, pose.yaw)
                seen = seen or in_field_of_view(sim.arena, view, sim.arena.target_index, sim.config)
                linear, angular = operator.command()
                verb = label_from_velocity(linear, angular, 1 / config.control_rate_hz).verb
                if sim.time_s == 0.0:
                    first_turns[rule][verb] += 1
                if rule == "left" and not seen:
                    assert verb == "turn_left", (seed, sim.time_s, verb)
                sim.step(linear, angular, 1 / config.control_rate_hz)
            assert operator.done and sim.reached_target(), (seed, rule)
    assert first_turns["left"] == Counter(turn_left=8)
    assert first_turns["shorter"]["turn_right"] >= 2, first_turns["shorter"]
