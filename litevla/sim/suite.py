"""The benchmark's task suites: closed-loop episodes that a policy can fail in four ways.

An episode is a room, a named cylinder and a start pose, drawn deterministically from its seed
by its family's rule. Each family isolates one skill, so a score separates a policy that reads
the instruction and plans from one that does neither:

- ``reach``: the named cylinder in view with a clear straight way, far from its success zone.
- ``search``: the named cylinder well outside the camera's view; the robot must turn to find it.
- ``choose``: two or more cylinders in view, the named one usually not the nearest.
- ``obstacle``: a box next to the straight line from the start to the named cylinder.

No episode starts inside any cylinder's success zone, so stopping at once never succeeds.
``dev`` and ``test`` draw from disjoint seed ranges: design and tune on ``dev``, report from
``test`` (docs/benchmark.md). Changing a rule here changes every result: bump
:data:`SUITE_VERSION`, which every result records.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal, get_args

import numpy as np

from litevla.sim.operator import reachable
from litevla.sim.world import (
    TARGET_COLOURS,
    Arena,
    SimConfig,
    box_distance,
    half_view_rad,
    in_field_of_view,
    in_view,
    make_arena,
    make_room,
    obstacle_distance,
    sight,
    visible,
    wrap_angle,
    zone_gaps,
)

SUITE_VERSION = "1"
"""The version of the families' rules and the splits' seeds; part of every result."""

Family = Literal["reach", "search", "choose", "obstacle"]
FAMILIES: tuple[Family, ...] = get_args(Family)
Split = Literal["dev", "test"]
SPLITS: tuple[Split, ...] = get_args(Split)
COLOURS = tuple(TARGET_COLOURS)

SPLIT_FIRST_SEED: dict[Split, int] = {"dev": 1_000_000, "test": 2_000_000}
"""First episode seed of each split; family k of a split starts ``k * FAMILY_SEED_STRIDE``
later, so no two families or splits share a seed (nor a room: see :func:`room_seed`)."""
FAMILY_SEED_STRIDE = 10_000
TRAIN_FIRST_SEED = 3_000_000
"""First seed of the episodes recipes record for training (:func:`training_episodes`): drawn
by the same rules as the splits' and from seeds that neither split uses."""
EPISODES_PER_FAMILY = 100
"""Episodes per family in each split."""
ROOM_ATTEMPTS = 50
"""Rooms tried per episode before giving up; a room that cannot hold the family's start is
replaced by the next one drawn from the episode's seed."""


@dataclass(frozen=True)
class SuiteConfig:
    """The families' rules: what each start must satisfy, in metres and degrees."""

    sim: SimConfig = field(default_factory=lambda: SimConfig(target_colours=COLOURS))
    start_clearance_m: float = 0.25
    """Least gap between the robot's rim and any wall, box or cylinder at the start."""
    zone_margin_m: float = 0.25
    """Least distance beyond every cylinder's success radius at the start (every family)."""
    reach_zone_gap_m: float = 1.0
    """``reach``: least distance from the start to the edge of the named cylinder's zone."""
    way_clearance_m: float = 0.30
    """``reach``: the straight way keeps this gap beyond the robot's radius to every obstacle."""
    search_beyond_view_deg: float = 15.0
    """``search``: how far beyond the camera's half-angle the named cylinder's near edge lies."""
    choose_not_nearest_per_10: int = 7
    """``choose``: in this many of every 10 episodes the named cylinder is not the nearest one
    in view (a fixed pattern over seeds, so any 100 consecutive seeds keep at least 60%)."""
    obstacle_line_gap_m: float = 0.30
    """``obstacle``: a box lies within this distance of the straight start-to-target line."""
    obstacle_zone_gap_m: float = 0.6
    """``obstacle``: least distance from the start to the edge of the named cylinder's zone."""

    def __post_init__(self) -> None:
        if set(self.sim.target_colours) != set(COLOURS):
            raise ValueError(f"SuiteConfig.sim must name every colour {COLOURS} as a target")
        if not 6 <= self.choose_not_nearest_per_10 <= 10:
            raise ValueError("SuiteConfig.choose_not_nearest_per_10 must be 6..10")


@dataclass(frozen=True)
class Episode:
    """One benchmark episode: its seed and family, and the room with target and start set."""

    seed: int
    family: Family
    arena: Arena

    @property
    def id(self) -> str:
        return f"{self.family}-{self.seed}"

    @property
    def colour(self) -> str:
        return self.arena.target.colour

    @property
    def instruction(self) -> str:
        return self.arena.instruction

    def named(self, colour: str) -> Episode:
        """The same room and start with another cylinder named (the instruction-swap control)."""
        index = [c.colour for c in self.arena.cylinders].index(colour)
        return replace(self, arena=replace(self.arena, target_index=index))


def _straight_way_clear(arena: Arena, x: float, y: float, clearance_m: float) -> bool:
    """Whether the segment from (x, y) to the target keeps ``clearance_m`` from every wall,
    box and other cylinder."""
    t = np.linspace(0.0, 1.0, 32)
    xs, ys = x + t * (arena.target.x - x), y + t * (arena.target.y - y)
    return bool((obstacle_distance(arena, xs, ys, include_target=False) >= clearance_m).all())


def _box_beside_line(arena: Arena, x: float, y: float, gap_m: float) -> bool:
    """Whether a box lies within ``gap_m`` of the line from (x, y) to the target, between the
    two (not behind the start or beyond the target)."""
    t = np.linspace(0.1, 0.9, 33)
    xs, ys = x + t * (arena.target.x - x), y + t * (arena.target.y - y)
    return any((box_distance(box, xs, ys) <= gap_m).any() for box in arena.boxes)


def _start_ok(
    family: Family, arena: Arena, pose: tuple[float, float, float], config: SuiteConfig, k: int
) -> bool:
    """Whether ``pose`` satisfies ``family``'s rule for episode index ``k`` (its seed)."""
    sim = config.sim
    x, y, _ = pose
    target = arena.target_index
    gaps = zone_gaps(arena, x, y, sim)
    if gaps.min() < config.zone_margin_m:
        return False
    radius = sim.base_radius_m
    if family == "reach":
        return (
            gaps[target] >= config.reach_zone_gap_m
            and _straight_way_clear(arena, x, y, radius + config.way_clearance_m)
            and in_view(arena, pose, target, sim)
        )
    if family == "search":
        bearing, half_width, _ = sight(arena, pose, target)
        beyond = np.deg2rad(config.search_beyond_view_deg)
        return abs(bearing) - half_width >= half_view_rad(sim) + beyond and reachable(
            arena, x, y, radius
        )
    if family == "choose":
        if not in_view(arena, pose, target, sim):
            return False
        seen = visible(arena, pose, sim)
        want_not_nearest = (k // len(COLOURS)) % 10 < config.choose_not_nearest_per_10
        return len(seen) >= 2 and target in seen and (seen[0] != target) == want_not_nearest
    return (  # obstacle
        gaps[target] >= config.obstacle_zone_gap_m
        and in_field_of_view(arena, pose, target, sim)
        and _box_beside_line(arena, x, y, config.obstacle_line_gap_m)
        and reachable(arena, x, y, radius)
    )


def _yaw(family: Family, bearing_to_target: float, config: SuiteConfig, rng) -> float:
    """A start heading drawn so the family's view condition is likely to hold."""
    half = half_view_rad(config.sim)
    if family == "search":
        beyond = half + np.deg2rad(config.search_beyond_view_deg) + 0.1
        return bearing_to_target + rng.choice([-1, 1]) * rng.uniform(beyond, np.pi)
    return bearing_to_target + rng.uniform(-half, half)


def room_seed(seed: int, attempt: int) -> int:
    """The seed of the ``attempt``-th room tried for episode ``seed``: the seed itself first,
    then values far above every split's range (no other episode's)."""
    return seed if attempt == 0 else 1_000_000_000 + seed * ROOM_ATTEMPTS + attempt


def make_episode(family: Family, seed: int, config: SuiteConfig = SuiteConfig()) -> Episode:
    """The episode of ``family`` drawn from ``seed``; its colour cycles with the seed, so any
    run of consecutive seeds names every colour equally often."""
    if family not in FAMILIES:
        raise ValueError(f"no family {family!r}; the families are {', '.join(FAMILIES)}")
    colour = COLOURS[seed % len(COLOURS)]
    half = config.sim.arena_size_m / 2 - config.sim.base_radius_m
    for attempt in range(ROOM_ATTEMPTS):
        room = make_room(room_seed(seed, attempt), config.sim)
        arena = replace(room, target_index=[c.colour for c in room.cylinders].index(colour))
        rng = np.random.default_rng([seed, attempt, FAMILIES.index(family)])
        xs, ys = rng.uniform(-half, half, (2, 256))
        rim_gap = obstacle_distance(arena, xs, ys, include_target=True) - config.sim.base_radius_m
        far = np.min([np.hypot(c.x - xs, c.y - ys) for c in arena.cylinders], axis=0)
        far -= config.sim.target_radius_m + config.sim.success_radius_m + config.zone_margin_m
        candidates = np.flatnonzero((rim_gap >= config.start_clearance_m) & (far >= 0))
        for x, y in zip(xs[candidates[:60]], ys[candidates[:60]], strict=True):
            to_target = np.arctan2(arena.target.y - y, arena.target.x - x)
            pose = (float(x), float(y), wrap_angle(_yaw(family, to_target, config, rng)))
            if _start_ok(family, arena, pose, config, seed):
                return Episode(seed, family, replace(arena, start_pose=pose))
    raise RuntimeError(f"no {family} start in {ROOM_ATTEMPTS} rooms for seed {seed}")


def family_seeds(split: Split, family: Family, episodes: int = EPISODES_PER_FAMILY) -> range:
    """The seeds of ``family``'s episodes in ``split``."""
    if split not in SPLITS:
        raise ValueError(f"no split {split!r}; the splits are {', '.join(SPLITS)}")
    if family not in FAMILIES:
        raise ValueError(f"no family {family!r}; the families are {', '.join(FAMILIES)}")
    first = SPLIT_FIRST_SEED[split] + FAMILIES.index(family) * FAMILY_SEED_STRIDE
    return range(first, first + episodes)


def split_episodes(
    split: Split,
    families: tuple[Family, ...] = FAMILIES,
    episodes: int = EPISODES_PER_FAMILY,
    config: SuiteConfig = SuiteConfig(),
) -> list[Episode]:
    """Every episode of ``split``, family by family."""
    return [
        make_episode(family, seed, config)
        for family in families
        for seed in family_seeds(split, family, episodes)
    ]


def training_episodes(
    per_family: int, families: tuple[Family, ...] = FAMILIES, config: SuiteConfig = SuiteConfig()
) -> list[Episode]:
    """``per_family`` episodes of each family for a training dataset, family k's seeds
    starting ``k * FAMILY_SEED_STRIDE`` after :data:`TRAIN_FIRST_SEED`; every colour is named
    equally often in each family when ``per_family`` is a multiple of four."""
    if not 0 < per_family <= FAMILY_SEED_STRIDE:
        raise ValueError(f"per_family must be 1..{FAMILY_SEED_STRIDE}, not {per_family}")
    firsts = {f: TRAIN_FIRST_SEED + FAMILIES.index(f) * FAMILY_SEED_STRIDE for f in families}
    return [
        make_episode(family, firsts[family] + i, config)
        for family in families
        for i in range(per_family)
    ]


def family_of(seed: int) -> Family | None:
    """The family whose seeds (in a split or :func:`training_episodes`) hold ``seed``."""
    for first in (*SPLIT_FIRST_SEED.values(), TRAIN_FIRST_SEED):
        offset = seed - first
        if 0 <= offset < len(FAMILIES) * FAMILY_SEED_STRIDE:
            return FAMILIES[offset // FAMILY_SEED_STRIDE]
    return None


def split_of(seed: int) -> Split | None:
    """The split whose seed range holds ``seed`` (None: outside every split)."""
    for split in SPLITS:
        first = SPLIT_FIRST_SEED[split]
        if first <= seed < first + len(FAMILIES) * FAMILY_SEED_STRIDE:
            return split
    return None


def seed_arena(seed: int, config: SuiteConfig = SuiteConfig()) -> Arena:
    """The room a seed names wherever a seed is all that is given (the ROS sim bridge): the
    benchmark episode where a family's seeds hold ``seed`` (the splits, training), else the
    single-task arena :func:`~litevla.sim.world.make_arena` draws (the seeds below them)."""
    family = family_of(seed)
    if family is None:
        return make_arena(seed, SimConfig())
    return make_episode(family, seed, config).arena
