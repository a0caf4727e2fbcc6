"""The scripted teleoperator: a privileged expert that drives to the episode's target.

It plays the human with the joystick in the paper's data collection. It knows the room (the
`Arena`) and the robot's pose, plans a path on a grid around walls and obstacles, then
issues "pure" commands at teleop rate: turn in place until the next path corner is nearly
dead ahead, drive straight until it drifts well off, back up when something is close in front
or when the bumper almost touches the target, and hold a stop at the target so that stop frames
exist. Small Gaussian noise on the commands makes it look like a person rather than a controller.
Turn overshoot and hesitation pauses can make it more human still, but they are off by default:
a choice the camera frame cannot foresee is label noise to a policy that sees one frame.
"""

import heapq
import itertools
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from litevla.config import check_choices
from litevla.sim.robot import TurtleBotSim
from litevla.sim.world import Arena, in_field_of_view, obstacle_distance, wrap_angle


@dataclass(frozen=True)
class OperatorConfig:
    """Speeds, thresholds and noise of the scripted teleoperator."""

    control_rate_hz: float = 20.0
    """Teleop command rate in Hz; `Operator.command` is called once per 1/control_rate_hz s."""
    forward_mps: float = 0.2
    """Cruise speed in m/s."""
    approach_mps: float = 0.1
    """Speed in m/s once within `approach_within_m` of the target."""
    approach_within_m: float = 0.45
    """Distance (robot centre to target surface, m) below which the operator slows down."""
    backward_mps: float = 0.05
    """Reversing speed in m/s (cautious: the camera cannot see behind)."""
    fast_turn_radps: float = 0.5
    """Turn-in-place rate in rad/s for bearing errors above `fast_turn_above_rad`."""
    slow_turn_radps: float = 0.25
    """Turn-in-place rate in rad/s for smaller bearing errors."""
    fast_turn_above_rad: float = 1.0
    """Bearing error (rad) above which the operator turns fast."""
    turn_above_rad: float = 0.15
    """Bearing error (rad) at which driving gives way to turning in place."""
    aligned_below_rad: float = 0.07
    """Bearing error (rad) at which turning in place gives way to driving. Below
    `turn_above_rad`, so a drive starts well inside the band in which the operator keeps
    driving. With the two equal, every drive after a turn ran along the bearing of the switch
    and the last turn frames looked like the drive's, so a policy confused turn and forward
    there (docs/training.md has the comparison). One 0.5 s turn chunk at `slow_turn_radps`
    (0.125 rad) is less than twice this value, so a policy that turns in whole chunks settles
    inside the band instead of swinging across it."""
    turn_overshoot_rad: float = 0.0
    """Scale (rad) of how far a turn goes past alignment (half-normal), as a person's would."""
    steer_gain: float = 1.0
    """Steering correction while driving, rad/s per rad of bearing error."""
    max_steer_radps: float = 0.0
    """Largest steering correction in rad/s. 0 by default: the operator drives straight or
    turns in place, the two motions an action string describes, so every label is the
    motion that was executed (a 'forward' label of a curving drive teaches a policy to
    drift off the target)."""
    stop_within_m: float = 0.32
    """Distance (robot centre to target surface, m) at which the operator stops: the bumper
    is then 15 cm from the target, inside the 0.35 m success radius."""
    back_off_target_within_m: float = 0.24
    """Distance (robot centre to target surface, m) below which the operator backs off the
    target: the bumper is then within 7 cm of it."""
    back_off_target_until_m: float = 0.24
    """Distance (m) at which backing off the target ends. Equal to the start distance by
    default, so the 8 cm between it and `stop_within_m` is all stop, whatever came before."""
    stop_hold_s: float = 2.0
    """How long (s) the operator holds the stop at the target before ending the episode."""
    backup_within_m: float = 0.12
    """Free distance (m) ahead of the bumper below which the operator backs up."""
    backup_until_m: float = 0.4
    """Free distance (m) ahead of the bumper at which backing up ends."""
    rear_clearance_m: float = 0.08
    """Backing up also ends when the free distance behind falls below this (m)."""
    planner_cell_m: float = 0.05
    """Cell size (m) of the planning grid."""
    planner_margin_m: float = 0.1
    """Clearance (m) kept between the robot's rim and obstacles by the planned path."""
    linear_noise_mps: float = 0.005
    """Standard deviation (m/s) of the noise on the linear command while moving."""
    angular_noise_radps: float = 0.006
    """Standard deviation (rad/s) of the noise on the angular command while moving."""
    hesitations_per_s: float = 0.0
    """Rate (1/s) of hesitation pauses while driving."""
    hesitation_s: tuple[float, float] = (0.4, 1.2)
    """Range (s) of a hesitation pause's length, drawn uniformly."""
    search_turn: Literal["shorter", "left"] = "shorter"
    """How the operator turns before it has first seen the target. ``shorter``: towards it,
    the shorter way, as its privileged state allows (the benchmark's upper bound). ``left``:
    to the left until the target is within the camera's field of view, as a person at the
    camera would search. Only ``left`` can be imitated from the camera: under ``shorter``, a
    frame without the target says left or right by where the target is, which it cannot
    show."""

    def __post_init__(self) -> None:
        check_choices(self)


def clearance_grid(
    arena: Arena, robot_radius_m: float, config: OperatorConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres (m, one axis) of the planning grid and each cell's gap (m) beyond the
    robot's radius plus the planner's margin to walls, boxes and the distractors; a cell
    with a gap above 0 is free."""
    n = round(arena.size_m / config.planner_cell_m)
    centres = -arena.size_m / 2 + (np.arange(n) + 0.5) * config.planner_cell_m
    xs, ys = np.meshgrid(centres, centres, indexing="ij")
    radius = robot_radius_m + config.planner_margin_m
    return centres, obstacle_distance(arena, xs, ys, include_target=False) - radius


def grid_index(coordinate: np.ndarray, size_m: float, cell_m: float, cells: int) -> np.ndarray:
    """Grid index of x or y coordinates (m) in a room ``size_m`` wide, clipped into it."""
    return np.clip((coordinate + size_m / 2) // cell_m, 0, cells - 1).astype(int)


def reachable(arena: Arena, x: float, y: float, robot_radius_m: float) -> bool:
    """Whether the operator's planner finds a way from (x, y) to the target: the start's cell
    is free and connected to the target's through free cells (8-neighbour flood fill)."""
    config = OperatorConfig()
    free = clearance_grid(arena, robot_radius_m, config)[1] > 0

    def cell(value: float) -> int:
        return int(grid_index(np.asarray(value), arena.size_m, config.planner_cell_m, len(free)))

    start = cell(x), cell(y)
    if not free[start]:
        return False
    seen = np.zeros_like(free)
    seen[start] = True
    while True:
        grown = seen.copy()
        grown[1:] |= seen[:-1]
        grown[:-1] |= seen[1:]
        grown[:, 1:] |= grown[:, :-1].copy()
        grown[:, :-1] |= grown[:, 1:].copy()
        grown &= free
        if grown[cell(arena.target.x), cell(arena.target.y)]:
            return True
        if (grown == seen).all():
            return False
        seen = grown


class PathPlanner:
    """Cost-to-go over a grid of the room, computed once towards the target (Dijkstra).

    Cells closer to obstacles than the robot radius plus a margin are blocked, and cells near
    that boundary cost extra, so paths keep a comfortable distance instead of grazing corners.
    """

    def __init__(self, arena: Arena, robot_radius_m: float, config: OperatorConfig) -> None:
        self.cell = config.planner_cell_m
        self.half = arena.size_m / 2
        self.centres, gap = clearance_grid(arena, robot_radius_m, config)
        self.free = gap > 0
        penalty = 1.0 + 4.0 * np.clip(1.0 - gap / 0.3, 0.0, 1.0)  # up to 5x within 0.3 m
        self.target = (arena.target.x, arena.target.y)
        self.cost_to_go = self._dijkstra(self._cell_of(arena.target.x, arena.target.y), penalty)

    def _index(self, coordinate: np.ndarray) -> np.ndarray:
        return grid_index(coordinate, 2 * self.half, self.cell, len(self.free))

    def _cell_of(self, x: float, y: float) -> tuple[int, int]:
        return int(self._index(np.asarray(x))), int(self._index(np.asarray(y)))

    def _dijkstra(self, goal: tuple[int, int], penalty: np.ndarray) -> np.ndarray:
        n = len(self.free)
        cost = np.full((n, n), np.inf)
        cost[goal] = 0.0
        queue = [(0.0, goal)]
        steps = [(di, dj, float(np.hypot(di, dj))) for di in (-1, 0, 1) for dj in (-1, 0, 1)]
        while queue:
            c, (i, j) = heapq.heappop(queue)
            if c > cost[i, j]:
                continue
            for di, dj, length in steps:
                a, b = i + di, j + dj
                if 0 <= a < n and 0 <= b < n and self.free[a, b] and (di or dj):
                    new = c + length * penalty[a, b]
                    if new < cost[a, b]:
                        cost[a, b] = new
                        heapq.heappush(queue, (new, (a, b)))
        return cost

    def path(self, x: float, y: float) -> list[tuple[float, float]]:
        """Corner points from (x, y) to the target, after string-pulling the grid path.

        The last point is the target's centre, not its grid cell's: aiming at a cell centre up
        to half a cell off would put the bearing the operator steers by up to 0.06 rad away
        from the one the camera shows at close range.
        """
        reachable = np.isfinite(self.cost_to_go)
        start = self._cell_of(x, y)
        if not reachable[start]:  # e.g. starting closer to a wall than the planning margin
            i, j = np.nonzero(reachable)
            nearest = np.argmin((self.centres[i] - x) ** 2 + (self.centres[j] - y) ** 2)
            start = (int(i[nearest]), int(j[nearest]))
        cells = [start]
        while self.cost_to_go[cells[-1]] > 0:
            i, j = cells[-1]
            neighbours = [
                (a, b)
                for a in range(max(i - 1, 0), min(i + 2, len(self.free)))
                for b in range(max(j - 1, 0), min(j + 2, len(self.free)))
            ]
            cells.append(min(neighbours, key=lambda cell: self.cost_to_go[cell]))
        points = [(float(self.centres[i]), float(self.centres[j])) for i, j in cells]
        corners = [points[0]]
        for previous, point in itertools.pairwise(points):
            if not self.visible(corners[-1], point):
                corners.append(previous)
        return [*corners[1:], self.target]

    def visible(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """Whether the straight segment a-b crosses free cells only."""
        samples = max(2, int(np.hypot(b[0] - a[0], b[1] - a[1]) / (self.cell / 2)))
        t = np.linspace(0.0, 1.0, samples)
        i, j = self._index(a[0] + t * (b[0] - a[0])), self._index(a[1] + t * (b[1] - a[1]))
        return bool(self.free[i, j].all())


class Operator:
    """Issues (linear m/s, angular rad/s) teleop commands for one episode of `sim`."""

    def __init__(
        self,
        sim: TurtleBotSim,
        config: OperatorConfig,
        rng: np.random.Generator,
        target_index: int | None = None,
    ) -> None:
        """``target_index``: the cylinder to drive to, the episode's target by default (another
        one makes the operator a privileged baseline that ignores the instruction)."""
        self.sim = sim
        self.config = config
        self.rng = rng
        index = sim.arena.target_index if target_index is None else target_index
        self.arena = replace(sim.arena, target_index=index)
        self.planner = PathPlanner(self.arena, sim.config.base_radius_m, config)
        pose = sim.pose()
        self.waypoints = self.planner.path(pose.x, pose.y)
        self.turn_direction = 0  # +1 or -1 while turning in place (left or right), 0 driving
        self.turn_until_rad = 0.0
        self.backing = False
        self.backing_off_target = False
        self.pause_until_s = 0.0
        self.hold_until_s: float | None = None
        self.sighted = config.search_turn == "shorter"  # whether it has seen the target yet

    @property
    def searching(self) -> bool:
        """Whether it is still turning to find a target it has not yet seen (``left`` only)."""
        return not self.sighted

    @property
    def done(self) -> bool:
        """Whether the operator has held its stop at the target for `stop_hold_s`."""
        return self.hold_until_s is not None and self.sim.time_s >= self.hold_until_s

    def command(self) -> tuple[float, float]:
        """The next teleop command, from the current privileged state."""
        cfg, sim, now = self.config, self.sim, self.sim.time_s
        if self.hold_until_s is not None or now < self.pause_until_s:
            return 0.0, 0.0
        distance = self._distance_to_target()
        if distance < cfg.back_off_target_within_m:
            self.backing_off_target = True
        if self.backing_off_target and distance < cfg.back_off_target_until_m:
            return self._noisy(-cfg.backward_mps, 0.0)
        self.backing_off_target = False
        if distance <= cfg.stop_within_m:
            self.hold_until_s = now + cfg.stop_hold_s
            return 0.0, 0.0
        front = min(sim.clearance(bearing) for bearing in (-0.4, 0.0, 0.4))
        rear = min(sim.clearance(np.pi + bearing) for bearing in (-0.6, 0.0, 0.6))
        if self.backing and (front >= cfg.backup_until_m or rear < cfg.rear_clearance_m):
            self.backing = False
            pose = sim.pose()
            self.waypoints = self.planner.path(pose.x, pose.y)
        elif not self.backing and front < cfg.backup_within_m and rear >= cfg.rear_clearance_m:
            self.backing = True
        if self.backing:
            return self._noisy(-cfg.backward_mps, 0.0)
        linear, angular = self._follow_path()
        if linear > 0 and self.rng.random() < cfg.hesitations_per_s / cfg.control_rate_hz:
            self.pause_until_s = now + self.rng.uniform(*cfg.hesitation_s)
            return 0.0, 0.0
        return self._noisy(linear, angular)

    def _follow_path(self) -> tuple[float, float]:
        """Turn in place towards the next path corner, or drive at it with small corrections."""
        cfg, pose = self.config, self.sim.pose()
        here = (pose.x, pose.y)
        seen = [k for k, point in enumerate(self.waypoints) if self.planner.visible(here, point)]
        if seen:  # head for the farthest corner in sight, which also recovers from drifting
            del self.waypoints[: seen[-1]]
        goal_x, goal_y = self.waypoints[0]
        error = wrap_angle(np.arctan2(goal_y - pose.y, goal_x - pose.x) - pose.yaw)
        if not self.sighted:
            view = (pose.x, pose.y, pose.yaw)
            index = self.arena.target_index
            self.sighted = in_field_of_view(self.arena, view, index, self.sim.config)
            if not self.sighted:
                self.turn_direction = 0
                return 0.0, cfg.fast_turn_radps
        if self.turn_direction == 0:
            if abs(error) > cfg.turn_above_rad:
                self.turn_direction = 1 if error > 0 else -1
                overshoot = abs(self.rng.normal(0.0, cfg.turn_overshoot_rad))
                self.turn_until_rad = cfg.aligned_below_rad - overshoot
        elif self.turn_direction * error < self.turn_until_rad:
            self.turn_direction = 0
        if self.turn_direction:
            fast = abs(error) > cfg.fast_turn_above_rad
            rate = cfg.fast_turn_radps if fast else cfg.slow_turn_radps
            return 0.0, float(self.turn_direction * rate)
        near = self._distance_to_target() < cfg.approach_within_m
        steer = np.clip(cfg.steer_gain * error, -cfg.max_steer_radps, cfg.max_steer_radps)
        return (cfg.approach_mps if near else cfg.forward_mps), float(steer)

    def _distance_to_target(self) -> float:
        """Metres from the robot centre to the surface of the cylinder it drives to."""
        pose, target = self.sim.pose(), self.arena.target
        return float(np.hypot(target.x - pose.x, target.y - pose.y)) - target.radius

    def _noisy(self, linear: float, angular: float) -> tuple[float, float]:
        return (
            linear + float(self.rng.normal(0.0, self.config.linear_noise_mps)),
            angular + float(self.rng.normal(0.0, self.config.angular_noise_radps)),
        )
