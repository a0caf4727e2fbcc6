"""Arenas: the episode's target and start poses that a single frame can act on."""

from collections import Counter

import numpy as np
import pytest

from litevla.model.prompt import DEFAULT_INSTRUCTION
from litevla.sim.world import SimConfig, make_arena, obstacle_distance, wrap_angle

SEEDS = range(200)


def _bearing_and_distance(seed: int, config: SimConfig) -> tuple[float, float]:
    """|Bearing| (rad) from the start heading to the target, and centre-to-surface metres."""
    arena = make_arena(seed, config)
    x, y, yaw = arena.start_pose
    target = arena.target
    bearing = wrap_angle(np.arctan2(target.y - y, target.x - x) - yaw)
    return abs(bearing), float(np.hypot(target.x - x, target.y - y)) - target.radius


def test_the_default_task_always_seeks_the_red_cylinder() -> None:
    arenas = [make_arena(seed, SimConfig()) for seed in SEEDS]
    assert {arena.instruction for arena in arenas} == {DEFAULT_INSTRUCTION}
    assert all(len(arena.cylinders) == 4 for arena in arenas)  # three distractors remain


def test_more_target_colours_give_instruction_conditioned_episodes() -> None:
    config = SimConfig(target_colours=("red", "blue"))
    colours = Counter(make_arena(seed, config).target.colour for seed in SEEDS)
    assert set(colours) == {"red", "blue"}
    assert min(colours.values()) > 0.3 * len(SEEDS)


def test_starts_see_the_target_or_are_near_it() -> None:
    config = SimConfig()
    low, high = config.start_bearing_rad
    rim = config.base_radius_m
    close = 0
    for seed in SEEDS:
        bearing, distance = _bearing_and_distance(seed, config)
        if distance < rim + config.start_close_gap_m[1] + 1e-9:
            close += 1
            assert distance >= rim + config.start_close_gap_m[0] - 1e-9
            assert bearing <= config.start_close_bearing_rad[1] + 1e-9
        else:
            assert low - 1e-9 <= bearing <= high + 1e-9
            assert config.start_distance_m[0] - 0.1 <= distance <= config.start_distance_m[1]
    share = close / len(SEEDS)
    assert abs(share - config.start_close_to_target_prob) < 0.1, share


@pytest.mark.parametrize(
    "field, value",
    [
        ("start_close_gap_m", (0.0, 0.1)),
        ("start_close_gap_m", (0.2, 0.1)),
        ("start_close_bearing_rad", (0.4, 0.1)),
    ],
)
def test_close_start_ranges_are_checked(field: str, value: tuple[float, float]) -> None:
    with pytest.raises(ValueError, match=field):
        SimConfig(**{field: value})


def test_free_starts_have_a_clear_way_to_the_target() -> None:
    config = SimConfig(start_close_to_target_prob=0.0)
    for seed in SEEDS:
        arena = make_arena(seed, config)
        x, y, _ = arena.start_pose
        t = np.linspace(0.0, 1.0, 50)
        gaps = obstacle_distance(
            arena,
            x + t * (arena.target.x - x),
            y + t * (arena.target.y - y),
            include_target=False,
        )
        assert gaps.min() >= config.base_radius_m + 0.1, seed


@pytest.mark.parametrize(
    "bad",
    [
        {"target_colours": ()},
        {"target_colours": ("purple",)},
        {"start_close_to_target_prob": 0.7, "start_facing_obstacle_prob": 0.5},
    ],
)
def test_bad_sim_config_is_refused(bad: dict) -> None:
    with pytest.raises(ValueError, match="SimConfig"):
        SimConfig(**bad)
