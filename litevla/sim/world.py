"""The randomised indoor arena and the TurtleBot-4-like robot, written as MJCF.

Everything the simulator and the scripted operator know about a room comes from one
`Arena`, drawn from a seed by `make_arena`; `arena_xml` turns it into the MuJoCo model.
Layout, colours, textures and lighting all vary with the seed (domain randomisation), so
held-out seeds test generalisation to unseen rooms.
"""

from dataclasses import dataclass, replace

import numpy as np

from litevla.data.transforms import FRAME_SHAPE

TARGET_COLOURS: dict[str, tuple[float, float, float]] = {
    "red": (0.85, 0.10, 0.10),
    "green": (0.10, 0.65, 0.15),
    "blue": (0.10, 0.25, 0.85),
    "yellow": (0.90, 0.80, 0.10),
}
"""Nominal RGB of the coloured target cylinders; each arena jitters them slightly."""

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class SimConfig:
    """Robot geometry, physics and camera settings, and how arenas are drawn."""

    timestep_s: float = 0.002
    """Physics timestep in seconds (sim time; nothing here reads the wall clock)."""
    image_height: int = FRAME_SHAPE[0]
    """Camera image height in pixels: the training frames' by default, so none is resized."""
    image_width: int = FRAME_SHAPE[1]
    """Camera image width in pixels."""
    camera_fovy_deg: float = 75.0
    """Vertical field of view of the forward camera in degrees."""
    camera_height_m: float = 0.24
    """Camera height above the floor in metres (the TurtleBot 4's OAK-D sits about here)."""
    camera_pitch_deg: float = 10.0
    """Downward tilt of the camera in degrees, so the floor in front is in view."""
    base_radius_m: float = 0.17
    """Radius of the round chassis in metres."""
    wheel_radius_m: float = 0.036
    """Drive wheel radius in metres."""
    wheel_separation_m: float = 0.233
    """Distance between the two drive wheels' contact points in metres."""
    base_mass_kg: float = 3.3
    """Chassis mass in kilograms."""
    arena_size_m: float = 4.0
    """Inner side length of the square room in metres."""
    num_obstacles: int = 3
    """Grey boxes placed in the room besides the four coloured cylinders."""
    target_radius_m: float = 0.10
    """Radius of the coloured target cylinders in metres."""
    success_radius_m: float = 0.35
    """The target counts as reached when the robot centre is this close to its surface (m)."""
    target_colours: tuple[str, ...] = ("red",)
    """Colours the episode's target is drawn from; the other cylinders are distractors.

    The default task always seeks the red cylinder, like the paper's single-task robot: the
    frame alone then fixes the expert's action. Add colours for instruction-conditioned tasks.
    """
    start_facing_obstacle_prob: float = 0.0
    """Chance that an episode starts close up facing a wall or box, so the operator backs up.

    Off by default: where the target is out of view after backing up, the way the operator
    turns depends on the map, not on the frame, and a single-frame policy cannot learn it.
    """
    start_close_to_target_prob: float = 0.25
    """Chance that an episode starts near the target (see ``start_close_gap_m``), where the
    operator backs off or stops at once: the close, off-centre views a policy drifts into."""
    start_close_gap_m: tuple[float, float] = (0.005, 0.15)
    """Range (m) of the gap between bumper and target in close starts: below 0.07 m the
    operator backs off, above it the robot is already where the operator stops."""
    start_close_bearing_rad: tuple[float, float] = (0.0, 0.5)
    """Range of |bearing| (rad) to the target in close starts."""
    start_distance_m: tuple[float, float] = (0.6, 1.3)
    """Range (m) of the start distance between the robot and target centres."""
    start_bearing_rad: tuple[float, float] = (0.25, 0.62)
    """Range of |bearing| (rad) from the start heading to the target: in view (the camera sees
    +-0.65 rad) yet off-centre enough that the operator often turns first."""

    def __post_init__(self) -> None:
        unknown = set(self.target_colours) - set(TARGET_COLOURS)
        if not self.target_colours or unknown:
            raise ValueError(
                f"SimConfig.target_colours must be a non-empty subset of {list(TARGET_COLOURS)}, "
                f"got {self.target_colours!r}"
            )
        if self.start_close_to_target_prob + self.start_facing_obstacle_prob > 1:
            raise ValueError(
                "SimConfig.start_close_to_target_prob + start_facing_obstacle_prob must be <= 1"
            )
        low, high = self.start_close_gap_m
        if not 0 < low <= high:
            raise ValueError(
                f"SimConfig.start_close_gap_m must be 0 < low <= high, got {low, high}"
            )
        low, high = self.start_close_bearing_rad
        if not 0 <= low <= high:
            raise ValueError(
                f"SimConfig.start_close_bearing_rad must be 0 <= low <= high, got {low, high}"
            )


@dataclass(frozen=True)
class Cylinder:
    """An upright coloured cylinder: the targets (one per episode, the rest distractors)."""

    colour: str
    x: float
    y: float
    radius: float
    height: float
    rgb: RGB


@dataclass(frozen=True)
class Box:
    """A box obstacle on the floor, rotated by `yaw` (rad) about the vertical."""

    x: float
    y: float
    half_x: float
    half_y: float
    half_z: float
    yaw: float
    rgb: RGB


@dataclass(frozen=True)
class Arena:
    """One randomised room: what is where, what it looks like, and the episode's task."""

    seed: int
    size_m: float
    cylinders: tuple[Cylinder, ...]
    boxes: tuple[Box, ...]
    target_index: int
    start_pose: tuple[float, float, float]
    """Robot start (x m, y m, yaw rad)."""
    floor_rgb: tuple[RGB, RGB]
    """The two colours of the floor's checker texture."""
    floor_tile_m: float
    wall_rgb: RGB
    light_dir: tuple[float, float, float]
    light_diffuse: float
    ambient: float

    @property
    def target(self) -> Cylinder:
        return self.cylinders[self.target_index]

    @property
    def instruction(self) -> str:
        return f"drive to the {self.target.colour} cylinder"


def box_distance(box: Box, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Distance (m) from floor points to the box's footprint (0 inside it)."""
    c, s = np.cos(box.yaw), np.sin(box.yaw)
    dx, dy = x - box.x, y - box.y
    local_x, local_y = c * dx + s * dy, -s * dx + c * dy
    return np.hypot(
        np.maximum(np.abs(local_x) - box.half_x, 0.0), np.maximum(np.abs(local_y) - box.half_y, 0.0)
    )


def obstacle_distance(
    arena: Arena, x: np.ndarray | float, y: np.ndarray | float, include_target: bool
) -> np.ndarray:
    """Distance (m) from floor points to the nearest wall, box or cylinder footprint."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    half = arena.size_m / 2
    nearest = np.minimum(half - np.abs(x), half - np.abs(y))
    for box in arena.boxes:
        nearest = np.minimum(nearest, box_distance(box, x, y))
    for i, c in enumerate(arena.cylinders):
        if include_target or i != arena.target_index:
            nearest = np.minimum(nearest, np.hypot(x - c.x, y - c.y) - c.radius)
    return nearest


def zone_gaps(arena: Arena, x: float, y: float, sim: SimConfig) -> np.ndarray:
    """Distance (m) from (x, y) to the edge of each cylinder's success zone (< 0: inside)."""
    return np.array(
        [np.hypot(c.x - x, c.y - y) - c.radius - sim.success_radius_m for c in arena.cylinders]
    )


def _jitter(rgb: RGB, amount: float, rng: np.random.Generator) -> RGB:
    jittered = np.clip(np.asarray(rgb) + rng.uniform(-amount, amount, 3), 0.0, 1.0)
    return (float(jittered[0]), float(jittered[1]), float(jittered[2]))


def _muted(low: float, high: float, tint: float, rng: np.random.Generator) -> RGB:
    """A low-saturation colour (grey with a slight tint) that cannot be mistaken for a target."""
    return _jitter((rng.uniform(low, high),) * 3, tint, rng)


def _scatter(
    radii: list[float], half: float, rng: np.random.Generator
) -> list[tuple[float, float]]:
    """Place circles of `radii` in the room, leaving robot-sized corridors between all of them.

    Sequential rejection sampling can paint itself into a corner, so it restarts from scratch.
    """
    wall_gap, object_gap = 0.45, 0.6
    for _ in range(1000):
        placed: list[tuple[float, float, float]] = []
        for radius in radii:
            for _ in range(200):
                x, y = rng.uniform(-half + radius + wall_gap, half - radius - wall_gap, 2)
                if all(
                    np.hypot(x - px, y - py) >= radius + pr + object_gap for px, py, pr in placed
                ):
                    placed.append((float(x), float(y), radius))
                    break
            else:
                break
        if len(placed) == len(radii):
            return [(x, y) for x, y, _ in placed]
    raise RuntimeError(
        f"cannot fit {len(radii)} objects into a {2 * half} m room; "
        "use fewer num_obstacles or a larger arena_size_m"
    )


def _place_objects(
    config: SimConfig, rng: np.random.Generator
) -> tuple[tuple[Cylinder, ...], tuple[Box, ...]]:
    half_sizes = rng.uniform(0.12, 0.28, (config.num_obstacles, 2))
    radii = [float(np.hypot(*h)) for h in half_sizes] + [config.target_radius_m] * len(
        TARGET_COLOURS
    )
    spots = _scatter(radii, config.arena_size_m / 2, rng)
    boxes = tuple(
        Box(
            x=x,
            y=y,
            half_x=float(half_x),
            half_y=float(half_y),
            half_z=float(rng.uniform(0.15, 0.4)),
            yaw=float(rng.uniform(-np.pi, np.pi)),
            rgb=_muted(0.3, 0.6, 0.06, rng),
        )
        for (x, y), (half_x, half_y) in zip(spots, half_sizes, strict=False)
    )
    cylinders = tuple(
        Cylinder(
            colour=colour,
            x=x,
            y=y,
            radius=config.target_radius_m,
            height=float(rng.uniform(0.4, 0.5)),
            rgb=_jitter(rgb, 0.05, rng),
        )
        for (x, y), (colour, rgb) in zip(
            spots[config.num_obstacles :], TARGET_COLOURS.items(), strict=True
        )
    )
    return cylinders, boxes


_PROBE_X, _PROBE_Y = np.array([-1.0, 1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0, 1.0])
"""Finite-difference stencil for the direction towards the nearest obstacle."""


def _line_of_sight(arena: Arena, x: np.ndarray, y: np.ndarray, clearance_m: float) -> np.ndarray:
    """Whether the straight drive from each (x, y) to the target keeps ``clearance_m`` from
    every wall, box and distractor, so the operator can head straight for what it sees."""
    t = np.linspace(0.0, 1.0, 24)[:, None]
    xs, ys = x + t * (arena.target.x - x), y + t * (arena.target.y - y)
    return (obstacle_distance(arena, xs, ys, include_target=False) >= clearance_m).all(axis=0)


def _sample_start(
    arena: Arena, config: SimConfig, rng: np.random.Generator
) -> tuple[float, float, float]:
    """Start pose: the target in view with a clear way to it, near the target, or
    close up facing a wall or box.

    Off-centre starts make the operator turn and the close-up ones make it back up, so the
    recorded action classes come out balanced instead of mostly `forward`.
    """
    half = arena.size_m / 2
    radius = config.base_radius_m
    mode = rng.choice(
        ["free", "close", "facing"],
        p=[
            1 - config.start_close_to_target_prob - config.start_facing_obstacle_prob,
            config.start_close_to_target_prob,
            config.start_facing_obstacle_prob,
        ],
    )
    for _ in range(1000):
        distance = rng.uniform(*config.start_distance_m, 256)
        if mode == "close":
            distance = arena.target.radius + radius + rng.uniform(*config.start_close_gap_m, 256)
        angle = rng.uniform(-np.pi, np.pi, 256)
        x = arena.target.x + distance * np.cos(angle)
        y = arena.target.y + distance * np.sin(angle)
        gap = obstacle_distance(arena, x, y, include_target=mode != "close") - radius
        inside = np.maximum(np.abs(x), np.abs(y)) < half - radius
        if mode == "facing":
            ok = inside & (gap >= 0.03) & (gap <= 0.08)
        elif mode == "close":
            ok = inside & (gap >= 0.3)
        else:
            ok = inside & (gap >= 0.3) & _line_of_sight(arena, x, y, radius + 0.13)
        if not ok.any():
            continue
        k = int(np.argmax(ok))
        if mode == "facing":
            probe = 1e-4
            around = obstacle_distance(
                arena, x[k] + probe * _PROBE_X, y[k] + probe * _PROBE_Y, True
            )
            yaw = np.arctan2(around[3] - around[2], around[1] - around[0]) + np.pi
            yaw += rng.uniform(-0.25, 0.25)
        else:  # angle[k] points from the target to the robot, so angle[k] + pi faces it
            close = mode == "close"
            low, high = config.start_close_bearing_rad if close else config.start_bearing_rad
            yaw = angle[k] + np.pi + rng.choice([-1, 1]) * rng.uniform(low, high)
        return float(x[k]), float(y[k]), wrap_angle(float(yaw))
    raise RuntimeError(
        f"no {mode} start pose {config.start_distance_m} m from the target in arena seed "
        f"{arena.seed}; widen start_distance_m or use fewer num_obstacles"
    )


def wrap_angle(angle: float) -> float:
    """Angle wrapped into [-pi, pi)."""
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def half_view_rad(sim: SimConfig) -> float:
    """Half the forward camera's horizontal field of view, in radians."""
    half_fovy = np.deg2rad(sim.camera_fovy_deg) / 2
    return float(np.arctan(np.tan(half_fovy) * sim.image_width / sim.image_height))


CAMERA_AHEAD_M = 0.1
"""The camera's distance ahead of the base centre (``arena_xml``)."""


def sight(arena: Arena, pose: tuple[float, float, float], index: int) -> tuple[float, float, bool]:
    """Cylinder ``index`` as the camera at ``pose`` sees it: bearing of its centre (rad, left
    positive), its angular half-width (rad) and whether the line to it is clear of every box
    and other cylinder (boxes are taller than the camera, so a box on the line hides it)."""
    x, y, yaw = pose
    cx, cy = x + CAMERA_AHEAD_M * np.cos(yaw), y + CAMERA_AHEAD_M * np.sin(yaw)
    cylinder = arena.cylinders[index]
    distance = float(np.hypot(cylinder.x - cx, cylinder.y - cy))
    bearing = wrap_angle(float(np.arctan2(cylinder.y - cy, cylinder.x - cx)) - yaw)
    half_width = float(np.arcsin(min(1.0, cylinder.radius / max(distance, 1e-9))))
    t = np.linspace(0.0, 1.0 - cylinder.radius / max(distance, 1e-9), 32)
    xs, ys = cx + t * (cylinder.x - cx), cy + t * (cylinder.y - cy)
    blocked = any((box_distance(box, xs, ys) <= 0).any() for box in arena.boxes) or any(
        (np.hypot(xs - other.x, ys - other.y) <= other.radius).any()
        for k, other in enumerate(arena.cylinders)
        if k != index
    )
    return bearing, half_width, not blocked


def in_field_of_view(
    arena: Arena, pose: tuple[float, float, float], index: int, sim: SimConfig
) -> bool:
    """Whether cylinder ``index`` lies wholly inside the camera's field of view, hidden or not."""
    bearing, half_width, _ = sight(arena, pose, index)
    return abs(bearing) + half_width <= half_view_rad(sim)


def in_view(arena: Arena, pose: tuple[float, float, float], index: int, sim: SimConfig) -> bool:
    """Whether cylinder ``index`` is wholly inside the camera's view and not hidden."""
    return sight(arena, pose, index)[2] and in_field_of_view(arena, pose, index, sim)


def visible(arena: Arena, pose: tuple[float, float, float], sim: SimConfig) -> list[int]:
    """Indices of the cylinders :func:`in_view`, nearest first."""
    x, y, _ = pose
    seen = [k for k in range(len(arena.cylinders)) if in_view(arena, pose, k, sim)]
    return sorted(seen, key=lambda k: np.hypot(arena.cylinders[k].x - x, arena.cylinders[k].y - y))


def make_arena(seed: int, config: SimConfig) -> Arena:
    """Draw a room, its episode target and the robot's start pose from `seed`."""
    arena, rng = _draw_room(seed, config)
    return replace(arena, start_pose=_sample_start(arena, config, rng))


def make_room(seed: int, config: SimConfig) -> Arena:
    """The room and target of :func:`make_arena`, with the start pose left at the origin for
    the caller to choose (the benchmark's families do)."""
    return _draw_room(seed, config)[0]


def _draw_room(seed: int, config: SimConfig) -> tuple[Arena, np.random.Generator]:
    """The room and target drawn from `seed`, and the generator to draw the start from."""
    rng = np.random.default_rng(seed)
    cylinders, boxes = _place_objects(config, rng)
    floor = _muted(0.35, 0.75, 0.08, rng)
    contrast = rng.uniform(0.75, 0.95)
    light = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), -1.0])
    light /= np.linalg.norm(light)
    arena = Arena(
        seed=seed,
        size_m=config.arena_size_m,
        cylinders=cylinders,
        boxes=boxes,
        target_index=[c.colour for c in cylinders].index(str(rng.choice(config.target_colours))),
        start_pose=(0.0, 0.0, 0.0),
        floor_rgb=(floor, (floor[0] * contrast, floor[1] * contrast, floor[2] * contrast)),
        floor_tile_m=float(rng.uniform(0.25, 0.6)),
        wall_rgb=_muted(0.55, 0.9, 0.06, rng),
        light_dir=(float(light[0]), float(light[1]), float(light[2])),
        light_diffuse=float(rng.uniform(0.4, 0.8)),
        ambient=float(rng.uniform(0.2, 0.4)),
    )
    return arena, rng


def _f(*values: float) -> str:
    return " ".join(f"{v:.6g}" for v in values)


OBSTACLE_GROUP = 1
"""Geom group of walls, boxes and distractor cylinders: what the operator steers around."""
TARGET_GROUP = 2
"""Geom group of the episode's target cylinder, so ray casts can skip it."""
ROBOT_GROUP = 3
"""Geom group of the robot; MuJoCo hides group 3 by default, and the camera never sees it."""


def arena_xml(arena: Arena, config: SimConfig) -> str:
    """The MJCF of the room with the robot at its start pose."""
    half = arena.size_m / 2
    wall_half_t, wall_half_h = 0.05, 1.25
    x0, y0, yaw0 = arena.start_pose
    pitch = np.deg2rad(config.camera_pitch_deg)
    r, h = config.wheel_radius_m, config.wheel_separation_m / 2
    caster_r = 0.012
    actuators = "\n".join(
        f'    <velocity name="wheel_{side}" joint="wheel_{side}" kv="1.0" forcelimited="true"'
        ' forcerange="-1 1"/>'
        for side in ("left", "right")
    )
    walls = "\n".join(
        f'    <geom name="wall_{i}" type="box" group="{OBSTACLE_GROUP}"'
        f' rgba="{_f(*arena.wall_rgb)} 1"'
        f' pos="{_f(px, py, wall_half_h)}" size="{_f(sx, sy, wall_half_h)}"/>'
        for i, (px, py, sx, sy) in enumerate(
            [
                (half + wall_half_t, 0, wall_half_t, half + 2 * wall_half_t),
                (-half - wall_half_t, 0, wall_half_t, half + 2 * wall_half_t),
                (0, half + wall_half_t, half + 2 * wall_half_t, wall_half_t),
                (0, -half - wall_half_t, half + 2 * wall_half_t, wall_half_t),
            ]
        )
    )
    boxes = "\n".join(
        f'    <geom name="box_{i}" type="box" group="{OBSTACLE_GROUP}" rgba="{_f(*b.rgb)} 1"'
        f' pos="{_f(b.x, b.y, b.half_z)}" size="{_f(b.half_x, b.half_y, b.half_z)}"'
        f' euler="0 0 {b.yaw:.6g}"/>'
        for i, b in enumerate(arena.boxes)
    )
    cylinders = "\n".join(
        f'    <geom name="cylinder_{c.colour}" type="cylinder"'
        f' group="{TARGET_GROUP if c is arena.target else OBSTACLE_GROUP}"'
        f' rgba="{_f(*c.rgb)} 1" pos="{_f(c.x, c.y, c.height / 2)}"'
        f' size="{_f(c.radius, c.height / 2)}"/>'
        for c in arena.cylinders
    )
    wheels = "\n".join(
        f"""      <body name="wheel_{side}" pos="0 {sign * h:.6g} {r:.6g}">
        <joint name="wheel_{side}" type="hinge" axis="0 1 0" armature="0.0005" damping="0.001"/>
        <geom name="wheel_{side}" type="sphere" size="{r:.6g}" mass="0.15" group="{ROBOT_GROUP}"
          friction="1.0 0.005 0.0001" rgba="0.1 0.1 0.1 1"/>
      </body>"""
        for side, sign in (("left", 1), ("right", -1))
    )
    casters = "\n".join(
        f'      <geom name="caster_{name}" type="sphere" size="{caster_r}"'
        f' pos="{x:.6g} 0 {caster_r}"'
        f' mass="0.01" condim="1" priority="1" friction="0 0 0" group="{ROBOT_GROUP}"/>'
        for name, x in (("front", 0.12), ("rear", -0.12))
    )
    return f"""<mujoco model="litevla_arena_{arena.seed}">
  <compiler angle="radian"/>
  <option timestep="{config.timestep_s:.6g}" integrator="implicitfast"/>
  <visual>
    <global offwidth="{config.image_width}" offheight="{config.image_height}"/>
    <quality shadowsize="0"/>
    <headlight ambient="{_f(*(arena.ambient,) * 3)}" diffuse="0.2 0.2 0.2" specular="0 0 0"/>
  </visual>
  <asset>
    <texture name="floor" type="2d" builtin="checker" width="64" height="64"
      rgb1="{_f(*arena.floor_rgb[0])}" rgb2="{_f(*arena.floor_rgb[1])}"/>
    <material name="floor" texture="floor" texuniform="true"
      texrepeat="{_f(*(1 / (2 * arena.floor_tile_m),) * 2)}" specular="0.1"/>
  </asset>
  <worldbody>
    <light directional="true" castshadow="false" pos="0 0 3" dir="{_f(*arena.light_dir)}"
      diffuse="{_f(*(arena.light_diffuse,) * 3)}" specular="0.1 0.1 0.1"/>
    <geom name="floor" type="plane" size="{_f(half + 0.2, half + 0.2)} 0.1" material="floor"/>
{walls}
{boxes}
{cylinders}
    <body name="base" pos="{_f(x0, y0)} 0" quat="{_f(np.cos(yaw0 / 2), 0, 0, np.sin(yaw0 / 2))}">
      <freejoint name="base"/>
      <geom name="chassis" type="cylinder" size="{config.base_radius_m:.6g} 0.045" pos="0 0 0.06"
        mass="{config.base_mass_kg:.6g}" group="{ROBOT_GROUP}" rgba="0.2 0.2 0.22 1"/>
{casters}
      <camera name="front" pos="{CAMERA_AHEAD_M:.6g} 0 {config.camera_height_m:.6g}"
        fovy="{config.camera_fovy_deg:.6g}" xyaxes="0 -1 0 {_f(np.sin(pitch), 0, np.cos(pitch))}"/>
{wheels}
    </body>
  </worldbody>
  <actuator>
{actuators}
  </actuator>
</mujoco>
"""
