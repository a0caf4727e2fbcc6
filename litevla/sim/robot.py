"""The simulated robot: a differential-drive base in a randomised room, stepped on sim time.

Physics advances only through `TurtleBotSim.step`, by a fixed timestep, and nothing reads the
wall clock, so one seed and one command sequence give the same frames and poses bit for bit.
"""

import os
from dataclasses import dataclass
from types import TracebackType
from typing import Self

os.environ.setdefault("MUJOCO_GL", "egl")  # headless; must precede the first mujoco import

import mujoco
import numpy as np

from litevla.sim.world import (
    OBSTACLE_GROUP,
    TARGET_GROUP,
    Arena,
    SimConfig,
    arena_xml,
    make_arena,
    zone_gaps,
)


@dataclass(frozen=True)
class Pose:
    """Planar pose of the base: x and y in metres, yaw in radians (REP 103, CCW positive)."""

    x: float
    y: float
    yaw: float


class TurtleBotSim:
    """One episode's room and robot, commanded like a TurtleBot 4 with (v, omega) twists."""

    def __init__(self, arena: Arena | int, config: SimConfig) -> None:
        """``arena``: a room (e.g. a benchmark episode's), or the seed that draws one."""
        self.config = config
        self.arena = arena if isinstance(arena, Arena) else make_arena(arena, config)
        self.model = mujoco.MjModel.from_xml_string(arena_xml(self.arena, config))
        self.data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, self.data)
        base = self.model.body("base").id
        self._robot_geoms = {
            g
            for g in range(self.model.ngeom)
            if self.model.body_rootid[self.model.geom_bodyid[g]] == base
        }
        self._obstacle_geoms = {
            g
            for g in range(self.model.ngeom)
            if self.model.geom_group[g] in (OBSTACLE_GROUP, TARGET_GROUP)
        }
        self._wheels = (self.model.actuator("wheel_left").id, self.model.actuator("wheel_right").id)
        self._steps = 0
        self._renderer: mujoco.Renderer | None = None

    @property
    def instruction(self) -> str:
        return self.arena.instruction

    @property
    def time_ns(self) -> int:
        """Sim time in integer nanoseconds, counted in steps so it never drifts."""
        return round(self._steps * self.config.timestep_s * 1e9)

    @property
    def time_s(self) -> float:
        return self.time_ns / 1e9

    def step(self, linear: float, angular: float, duration_s: float) -> None:
        """Drive at `linear` m/s and `angular` rad/s (CCW positive) for `duration_s` of sim time."""
        r, half_track = self.config.wheel_radius_m, self.config.wheel_separation_m / 2
        self.data.ctrl[self._wheels[0]] = (linear - angular * half_track) / r
        self.data.ctrl[self._wheels[1]] = (linear + angular * half_track) / r
        for _ in range(round(duration_s / self.config.timestep_s)):
            mujoco.mj_step(self.model, self.data)
            self._steps += 1

    def place(self, x: float, y: float, yaw: float) -> None:
        """Put the robot at rest at (x m, y m, yaw rad), e.g. to evaluate from a chosen start."""
        self.data.qpos[0:3] = (x, y, 0.0)
        self.data.qpos[3:7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def pose(self) -> Pose:
        x, y = self.data.qpos[0:2]
        w, qx, qy, qz = self.data.qpos[3:7]
        yaw = np.arctan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        return Pose(float(x), float(y), float(yaw))

    def velocity(self) -> tuple[float, float]:
        """Measured base twist: forward speed (m/s) and yaw rate (rad/s)."""
        yaw = self.pose().yaw
        vx, vy = self.data.qvel[0:2]  # free joint: world-frame linear, body-frame angular
        return float(vx * np.cos(yaw) + vy * np.sin(yaw)), float(self.data.qvel[5])

    def distance_to_target(self) -> float:
        """Metres from the robot centre to the target cylinder's surface."""
        pose, target = self.pose(), self.arena.target
        return float(np.hypot(target.x - pose.x, target.y - pose.y)) - target.radius

    def reached_target(self) -> bool:
        return self.distance_to_target() <= self.config.success_radius_m

    def zone_colour(self) -> str | None:
        """Colour of the cylinder whose success zone holds the robot centre (the target's
        first, where zones overlap); None outside every zone."""
        if self.reached_target():
            return self.arena.target.colour
        pose = self.pose()
        inside = np.flatnonzero(zone_gaps(self.arena, pose.x, pose.y, self.config) <= 0)
        return self.arena.cylinders[inside[0]].colour if inside.size else None

    def in_collision(self) -> bool:
        """Whether the robot touches a wall, box or cylinder (MuJoCo contacts of the last step)."""
        for contact in self.data.contact[: self.data.ncon]:
            pair = {int(contact.geom1), int(contact.geom2)}
            if pair & self._robot_geoms and pair & self._obstacle_geoms:
                return True
        return False

    def clearance(self, bearing_rad: float = 0.0) -> float:
        """Free distance (m) from the robot's rim to the nearest wall, box or cylinder along a
        horizontal ray at `bearing_rad` from the heading; inf when nothing is hit.

        The episode's own target is not an obstacle: reaching it is the task.
        """
        pose = self.pose()
        heading = pose.yaw + bearing_rad
        groups = np.zeros(6, dtype=np.uint8)
        groups[OBSTACLE_GROUP] = 1
        hit = mujoco.mj_ray(
            self.model,
            self.data,
            np.array([pose.x, pose.y, 0.08]),
            np.array([np.cos(heading), np.sin(heading), 0.0]),
            groups,
            1,
            -1,
            np.zeros(1, dtype=np.int32),
        )
        return float("inf") if hit < 0 else hit - self.config.base_radius_m

    def render(self) -> np.ndarray:
        """The forward camera image, HxWx3 uint8 RGB."""
        if self._renderer is None:
            self._renderer = mujoco.Renderer(
                self.model, self.config.image_height, self.config.image_width
            )
        self._renderer.update_scene(self.data, camera="front")
        return self._renderer.render()

    def close(self) -> None:
        """Free the OpenGL context; rendering afterwards opens a new one."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
