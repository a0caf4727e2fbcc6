"""The scripted operator: reaches the target without collisions, with paper-like labels."""

from collections import Counter
from dataclasses import dataclass

import numpy as np
import pytest

from litevla.actions import VERBS, label_from_velocity
from litevla.sim.operator import Operator, OperatorConfig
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
        labels[label_from_velocity(linear, angular, 1 / config.control_hz).verb] += 1
        sim.step(linear, angular, 1 / config.control_hz)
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


def test_action_classes_are_balanced_like_the_paper(drives: list[Drive]) -> None:
    total = sum((d.labels for d in drives), Counter())
    share = {verb: total[verb] / total.total() for verb in VERBS}
    assert 0.04 <= share["backward"] <= 0.16, share
    for verb in ("forward", "turn_left", "turn_right", "stop"):
        assert 0.14 <= share[verb] <= 0.32, share


def test_operator_holds_the_stop_at_the_end(drives: list[Drive]) -> None:
    hold_ticks = OperatorConfig().stop_hold_s * OperatorConfig().control_hz
    assert all(d.labels["stop"] >= hold_ticks for d in drives if d.done)
