"""The benchmark's task suites: every family keeps its rule on 500 generated episodes."""

import functools
from collections import Counter

import numpy as np
import pytest

from litevla.sim.operator import reachable
from litevla.sim.suite import (
    COLOURS,
    FAMILIES,
    FAMILY_SEED_STRIDE,
    SPLIT_FIRST_SEED,
    TRAIN_FIRST_SEED,
    SuiteConfig,
    family_of,
    family_seeds,
    make_episode,
    room_seed,
    seed_arena,
    split_of,
    training_episodes,
)
from litevla.sim.world import (
    SimConfig,
    box_distance,
    half_view_rad,
    make_arena,
    obstacle_distance,
    sight,
    visible,
    zone_gaps,
)

CONFIG = SuiteConfig()
PER_FAMILY = 500


def generated(family: str) -> list:
    """The family's 100 test and 100 dev episodes, and 300 more from further on in dev."""
    seeds = [*family_seeds("test", family), *family_seeds("dev", family, 400)]
    assert len(seeds) == PER_FAMILY
    return [make_episode(family, seed) for seed in seeds]


@functools.cache
def generated_once(family: str) -> tuple:
    return tuple(generated(family))


@pytest.fixture(params=FAMILIES)
def family_episodes(request) -> tuple[str, tuple]:
    return request.param, generated_once(request.param)


def test_no_episode_starts_in_any_success_zone_or_against_an_obstacle(family_episodes):
    _, episodes = family_episodes
    for episode in episodes:
        arena, (x, y, _) = episode.arena, episode.arena.start_pose
        assert zone_gaps(arena, x, y, CONFIG.sim).min() >= CONFIG.zone_margin_m, episode.id
        rim_gap = obstacle_distance(arena, x, y, include_target=True) - CONFIG.sim.base_radius_m
        assert rim_gap >= CONFIG.start_clearance_m, episode.id


def test_each_family_keeps_its_rule(family_episodes):
    family, episodes = family_episodes
    half = half_view_rad(CONFIG.sim)
    for episode in episodes:
        arena, pose = episode.arena, episode.arena.start_pose
        x, y, _ = pose
        target = arena.target_index
        bearing, half_width, _ = sight(arena, pose, target)
        seen = visible(arena, pose, CONFIG.sim)
        if family == "reach":
            assert target in seen, episode.id
            assert zone_gaps(arena, x, y, CONFIG.sim)[target] >= 1.0, episode.id
            t = np.linspace(0, 1, 50)
            xs, ys = x + t * (arena.target.x - x), y + t * (arena.target.y - y)
            gap = obstacle_distance(arena, xs, ys, include_target=False)
            assert gap.min() >= CONFIG.sim.base_radius_m, episode.id
        elif family == "search":
            assert abs(bearing) - half_width >= half + np.deg2rad(15.0), episode.id
            assert target not in seen, episode.id
            assert reachable(arena, x, y, CONFIG.sim.base_radius_m), episode.id
        elif family == "choose":
            assert len(seen) >= 2 and target in seen, episode.id
        else:
            t = np.linspace(0, 1, 401)
            xs, ys = x + t * (arena.target.x - x), y + t * (arena.target.y - y)
            near = min(box_distance(b, xs, ys).min() for b in arena.boxes)
            assert near <= 0.3 + 1e-9, episode.id
            assert reachable(arena, x, y, CONFIG.sim.base_radius_m), episode.id


def test_choose_names_a_cylinder_other_than_the_nearest_in_most_episodes():
    episodes = generated_once("choose")
    for first in range(0, PER_FAMILY - 99, 50):  # every window of 100 consecutive seeds
        window = episodes[first : first + 100]
        not_nearest = sum(
            visible(e.arena, e.arena.start_pose, CONFIG.sim)[0] != e.arena.target_index
            for e in window
        )
        assert not_nearest >= 60, (first, not_nearest)


def test_every_colour_is_named_equally_often(family_episodes):
    _, episodes = family_episodes
    assert Counter(e.colour for e in episodes) == {c: PER_FAMILY // len(COLOURS) for c in COLOURS}


def test_an_episode_is_drawn_the_same_way_every_time():
    for family in FAMILIES:
        seed = family_seeds("test", family).start + 7
        assert make_episode(family, seed) == make_episode(family, seed)


def test_a_seed_alone_names_its_benchmark_episode_or_else_a_single_task_arena():
    for family in FAMILIES:
        seed = family_seeds("test", family).start + 3
        assert seed_arena(seed) == make_episode(family, seed).arena
    seed = training_episodes(1)[0].seed
    assert seed_arena(seed) == make_episode("reach", seed).arena
    assert seed_arena(1000) == make_arena(1000, SimConfig())
    assert seed_arena(1000).instruction == "drive to the red cylinder"


def test_splits_and_families_use_disjoint_seeds_and_rooms():
    seeds = {
        (split, family): set(family_seeds(split, family))
        for split in SPLIT_FIRST_SEED
        for family in FAMILIES
    }
    everything = [s for group in seeds.values() for s in group]
    assert len(everything) == len(set(everything))
    assert all(split_of(s) == split for (split, _), group in seeds.items() for s in group)
    rooms = {
        split: {
            room_seed(s, a)
            for (sp, _), g in seeds.items()
            if sp == split
            for s in g
            for a in range(3)
        }
        for split in SPLIT_FIRST_SEED
    }
    assert not rooms["dev"] & rooms["test"]
    assert FAMILY_SEED_STRIDE >= 100


def test_training_episodes_follow_the_rules_on_seeds_no_split_uses():
    episodes = training_episodes(8)
    assert [e.family for e in episodes] == [f for f in FAMILIES for _ in range(8)]
    assert all(split_of(e.seed) is None and family_of(e.seed) == e.family for e in episodes)
    assert all(e.seed >= TRAIN_FIRST_SEED for e in episodes)
    for family in FAMILIES:
        named = Counter(e.colour for e in episodes if e.family == family)
        assert named == {c: 2 for c in COLOURS}, "every colour equally often per family"
    assert family_of(family_seeds("test", "choose").start + 3) == "choose"
    assert family_of(7) is None
    with pytest.raises(ValueError, match="per_family"):
        training_episodes(0)


def test_unknown_families_and_splits_are_refused_by_name():
    with pytest.raises(ValueError, match="no family 'dance'"):
        make_episode("dance", 1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="no split 'train'"):
        family_seeds("train", "reach")  # type: ignore[arg-type]


def colour_pixels(image: np.ndarray) -> dict[str, int]:
    """Pixels of each target colour in a rendered frame, by hue (lighting varies brightness)."""
    x = image.astype(float) / 255 + 1e-3
    r, g, b = x[..., 0], x[..., 1], x[..., 2]
    masks = {
        "red": (r > 2 * g) & (r > 2 * b),
        "green": (g > 1.8 * r) & (g > 1.8 * b),
        "blue": (b > 1.8 * r) & (b > 1.3 * g),
        "yellow": (r > 2.5 * b) & (g > 2.5 * b) & (abs(r - g) < 0.35 * r),
    }
    return {colour: int(mask.sum()) for colour, mask in masks.items()}


@pytest.mark.parametrize("family", FAMILIES)
def test_the_camera_sees_what_the_geometry_says(family):
    """The start frame, rendered: the named cylinder shows in reach and choose (and a second
    colour beside it in choose), and not at all in search."""
    from litevla.sim.robot import TurtleBotSim

    for seed in family_seeds("test", family, 8):
        episode = make_episode(family, seed)
        with TurtleBotSim(episode.arena, CONFIG.sim) as sim:
            pixels = colour_pixels(sim.render())
        named = pixels[episode.colour]
        if family == "search":
            assert named <= 5, (episode.id, pixels)
        elif family in ("reach", "choose"):
            assert named >= 50, (episode.id, pixels)
        if family == "choose":
            assert sum(count >= 50 for count in pixels.values()) >= 2, (episode.id, pixels)
