"""Collision avoidance between agents: sampled reciprocal velocity obstacles (RVO).

Each tick an agent scores a fan of candidate velocities and takes the cheapest: the distance
from its preferred velocity, plus a penalty that grows as the predicted time to collision
shrinks. A peer that runs the same rule is *reciprocal*: each side takes half the avoiding
(the candidate is tested as ``2 v' - v``), so two robots do not both swerve the full amount.
A peer that may not react (silent, or not running the rule) is tested with the plain velocity
obstacle. A small bias to the right (REP 103: negative cross product) breaks the symmetry of
head-on encounters, as the sea's rule of passing port to port does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AvoidanceConfig:
    """Geometry and weights of the velocity-obstacle rule."""

    radius_m: float = 0.2
    """Body radius of every agent (m); a TurtleBot 4 is 0.17 m."""
    margin_m: float = 0.1
    """Extra clearance kept between two bodies (m)."""
    horizon_s: float = 4.0
    """Collisions further ahead than this (s) are not penalised."""
    collision_weight_m: float = 1.0
    """Penalty (m/s) of a collision 1 s away; it scales as 1 / time to collision."""
    right_bias_mps: float = 0.02
    """Cost (m/s) added to candidates that swerve left of the preferred velocity."""
    directions: int = 32
    speeds: int = 4


@dataclass(frozen=True)
class Neighbour:
    """Another body: position (m), velocity (m/s), and whether it avoids us in turn."""

    x: float
    y: float
    vx: float
    vy: float
    reciprocal: bool = True


def time_to_collision(
    offset: np.ndarray, relative_velocity: np.ndarray, distance_m: float
) -> np.ndarray:
    """Seconds until two discs ``distance_m`` apart (centre to centre) touch; inf if never.

    ``offset`` (2,) is the other's position minus ours, ``relative_velocity`` (N, 2) our
    velocity minus the other's. Discs that already overlap collide now (0) unless the
    velocity takes them apart.
    """
    a = np.einsum("ij,ij->i", relative_velocity, relative_velocity)
    b = relative_velocity @ offset
    if offset @ offset <= distance_m**2:
        return np.where(b > 0, 0.0, np.inf)
    discriminant = b**2 - a * (offset @ offset - distance_m**2)
    hit = (a > 1e-12) & (b > 0) & (discriminant >= 0)
    ttc = np.full(len(relative_velocity), np.inf)
    ttc[hit] = (b[hit] - np.sqrt(discriminant[hit])) / a[hit]
    return ttc


def candidate_velocities(max_speed_mps: float, config: AvoidanceConfig) -> np.ndarray:
    """Zero plus rings of ``config.speeds`` speeds in ``config.directions`` directions, (N, 2)."""
    angles = np.arange(config.directions) * 2 * math.pi / config.directions
    speeds = max_speed_mps * np.arange(1, config.speeds + 1) / config.speeds
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    return np.concatenate([np.zeros((1, 2)), (speeds[:, None, None] * ring).reshape(-1, 2)])


def avoiding_velocity(
    position: tuple[float, float],
    velocity: tuple[float, float],
    preferred: tuple[float, float],
    neighbours: Sequence[Neighbour],
    max_speed_mps: float,
    config: AvoidanceConfig = AvoidanceConfig(),
) -> tuple[float, float]:
    """The velocity (m/s) to move at now: near ``preferred``, away from predicted collisions."""
    own, current = np.asarray(position, float), np.asarray(velocity, float)
    wanted = np.asarray(preferred, float)
    if np.linalg.norm(wanted) > max_speed_mps:
        wanted *= max_speed_mps / np.linalg.norm(wanted)
    candidates = np.concatenate([wanted[None], candidate_velocities(max_speed_mps, config)])
    cost = np.linalg.norm(candidates - wanted, axis=1)
    swerves_left = wanted[0] * candidates[:, 1] - wanted[1] * candidates[:, 0] > 1e-9
    cost += config.right_bias_mps * swerves_left
    distance = 2 * config.radius_m + config.margin_m
    for other in neighbours:
        other_velocity = np.array([other.vx, other.vy])
        tested = 2 * candidates - current if other.reciprocal else candidates
        ttc = time_to_collision(
            np.array([other.x, other.y]) - own, tested - other_velocity, distance
        )
        soon = ttc <= config.horizon_s
        cost[soon] += config.collision_weight_m / np.maximum(ttc[soon], 1e-3)
    best = candidates[int(np.argmin(cost))]
    return float(best[0]), float(best[1])
