"""Record teleoperation episodes in simulation, as two timestamped streams like a real robot.

The operator's commands arrive at teleop rate and the camera's frames at their own, slower
rate, each with its own slightly jittered stamp and the odd dropped frame, so the dataset
pipeline meets the same synchronisation problem as with a ROS 2 bag. All randomness is drawn
from generators seeded by the episode seed: a seed records the same episode every time.
"""

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from tqdm import tqdm

from litevla.config import from_mapping, to_json
from litevla.data.recorder import EpisodeRecorder
from litevla.sim.operator import Operator, OperatorConfig
from litevla.sim.robot import TurtleBotSim
from litevla.sim.world import Arena, SimConfig

OPERATOR_STREAM, STAMP_STREAM = 1, 2
"""Second entries of the seed sequences, so the operator's and the stamps' noise differ."""


@dataclass(frozen=True)
class RecordConfig:
    """How episodes are recorded: the sim and operator settings and the two streams' timing."""

    sim: SimConfig = field(default_factory=SimConfig)
    operator: OperatorConfig = field(default_factory=OperatorConfig)
    camera_hz: float = 10.0
    """Camera frame rate in Hz; the teleop rate (operator.control_rate_hz) must be a multiple."""
    stamp_jitter_ms: float = 3.0
    """Standard deviation (ms) of the Gaussian noise on every frame and command stamp."""
    frame_drop_prob: float = 0.02
    """Chance that a camera frame is lost, as over a congested link."""
    time_limit_s: float = 60.0
    """Sim seconds after which an episode ends as a timeout."""
    show_progress: bool = True
    """Whether to show a tqdm progress bar (frames/s) on stderr."""

    def __post_init__(self) -> None:
        ratio = self.operator.control_rate_hz / self.camera_hz
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise ValueError(
                f"operator.control_rate_hz={self.operator.control_rate_hz} must be a whole "
                f"multiple of camera_hz={self.camera_hz}; pick e.g. camera_hz=10 with "
                "control_rate_hz=20"
            )


@dataclass(frozen=True)
class RecordSummary:
    """What `record_dataset` or `record_recoveries` wrote and how fast (seconds are wall-clock)."""

    episodes: int
    frames: int
    commands: int
    seconds: float
    frames_per_second: float
    successes: int

    @classmethod
    def of(cls, results: list["EpisodeResult"], seconds: float) -> "RecordSummary":
        """The totals of ``results``, recorded in ``seconds``."""
        frames = sum(result.frames for result in results)
        return cls(
            episodes=len(results),
            frames=frames,
            commands=sum(result.commands for result in results),
            seconds=seconds,
            frames_per_second=frames / seconds if seconds > 0 else 0.0,
            successes=sum(result.success for result in results),
        )


@dataclass(frozen=True)
class EpisodeResult:
    """How one driven episode ended."""

    success: bool
    """The operator held its stop within the success radius before the time limit."""
    sim_time_s: float
    frames: int
    commands: int
    collision_ticks: int
    """Teleop ticks that ended with the robot touching a wall, box or cylinder."""
    final_distance_m: float
    """Robot centre to target surface at the end, in metres."""
    trajectory: tuple[tuple[float, float, float], ...] = ()
    """Ground-truth pose (x m, y m, yaw rad) at every camera tick, for plots and evaluation."""
    searched_until_s: float = 0.0
    """Sim time (s) halfway between the operator's last command while searching for a target
    it had not yet seen and its next; 0 if it never searched. A frame labelled from a command
    stamped before it shows a search turn, which no mirror image of the frame can reverse."""

    def final_meta(self) -> dict[str, Any]:
        """The keys added to the episode's meta.json on close (the recorder counts the rest)."""
        return {
            "success": self.success,
            "outcome": "success" if self.success else "timeout",
            "sim_time_s": self.sim_time_s,
            "collision_ticks": self.collision_ticks,
            "final_distance_m": self.final_distance_m,
            "searched_until_s": self.searched_until_s,
            "trajectory": [[round(value, 4) for value in pose] for pose in self.trajectory],
        }


class Recorder(Protocol):
    """The part of `litevla.data.recorder.EpisodeRecorder` that an episode feeds."""

    def add_frame(self, image: np.ndarray, stamp_ns: int) -> None: ...

    def add_command(self, linear: float, angular: float, stamp_ns: int) -> None: ...


def episode_meta(sim: TurtleBotSim, seed: int, config: RecordConfig) -> dict[str, Any]:
    """JSON-able description of an episode, known before it is driven."""
    target = sim.arena.target
    return {
        "source": "sim",
        "seed": seed,
        "instruction": sim.instruction,
        "target": {"colour": target.colour, "x": target.x, "y": target.y, "radius": target.radius},
        "start_pose": list(sim.arena.start_pose),
        "camera_hz": config.camera_hz,
        "control_rate_hz": config.operator.control_rate_hz,
        "frame_shape": [config.sim.image_height, config.sim.image_width],
        "record": recording_settings(config),
    }


def recording_settings(config: RecordConfig) -> dict[str, Any]:
    """``config`` as an episode's meta.json keeps it, so that episodes recorded for its dataset
    later (DAgger's recoveries) are recorded alike; the progress bar is not a setting."""
    settings = to_json(config)
    del settings["show_progress"]
    return settings


def recorded_config(settings: dict[str, Any]) -> RecordConfig:
    """The :class:`RecordConfig` of :func:`recording_settings`' ``settings``, unshown."""
    return from_mapping(RecordConfig(show_progress=False), settings)


def drive_episode(
    sim: TurtleBotSim,
    recorder: Recorder,
    seed: int,
    config: RecordConfig,
    on_frame: Callable[[], object] | None = None,
    frames_until_s: float = math.inf,
) -> EpisodeResult:
    """Let the operator drive `sim` and feed both streams to `recorder` until it is done.

    Each teleop tick first takes the camera frame (when one is due), then the operator's
    command for what it sees, then advances the physics by one teleop period.
    `on_frame`, if given, is called after every stored frame (progress reporting).
    No frame is stored from sim time `frames_until_s` on, while the commands go on until the
    operator is done or `config.time_limit_s`: they label the last frames' future.
    """
    operator = Operator(sim, config.operator, np.random.default_rng([seed, OPERATOR_STREAM]))
    stamps = np.random.default_rng([seed, STAMP_STREAM])
    jitter_ns = config.stamp_jitter_ms * 1e6
    period_s = 1.0 / config.operator.control_rate_hz
    frame_every = round(config.operator.control_rate_hz / config.camera_hz)

    def stamp() -> int:
        return max(0, sim.time_ns + round(stamps.normal(0.0, jitter_ns)))

    tick = frames = collision_ticks = 0
    searched_until_s = 0.0
    trajectory: list[tuple[float, float, float]] = []
    while not operator.done and sim.time_s < config.time_limit_s:
        if tick % frame_every == 0:
            pose = sim.pose()
            trajectory.append((pose.x, pose.y, pose.yaw))
        if (
            tick % frame_every == 0
            and stamps.random() >= config.frame_drop_prob
            and sim.time_s < frames_until_s
        ):
            recorder.add_frame(sim.render(), stamp())
            frames += 1
            if on_frame is not None:
                on_frame()
        linear, angular = operator.command()
        if operator.searching:
            searched_until_s = sim.time_s + period_s / 2
        recorder.add_command(linear, angular, stamp())
        sim.step(linear, angular, period_s)
        collision_ticks += sim.in_collision()
        tick += 1
    return EpisodeResult(
        success=operator.done and sim.reached_target(),
        sim_time_s=sim.time_s,
        frames=frames,
        commands=tick,
        collision_ticks=collision_ticks,
        final_distance_m=sim.distance_to_target(),
        trajectory=tuple(trajectory),
        searched_until_s=searched_until_s,
    )


def record_dataset(
    out: Path, episodes: int, seed: int, config: RecordConfig = RecordConfig()
) -> RecordSummary:
    """Record `episodes` episodes into `out/episodes/episode_XXXXXX`; episode i uses seed+i."""
    return record_arenas(out, [(seed + i, seed + i) for i in range(episodes)], config)


def record_arenas(
    out: Path,
    arenas: Sequence[tuple[int, Arena | int]],
    config: RecordConfig = RecordConfig(),
    meta_of: Callable[[int], dict[str, Any]] = lambda seed: {},
) -> RecordSummary:
    """Record one episode per (seed, arena) of `arenas` into `out/episodes/episode_XXXXXX`, in
    order: an arena given by its seed is drawn from it, a given room (a benchmark episode's)
    is driven as it is, and the seed draws the operator's and the stamps' noise. `meta_of`
    gives the meta.json fields an episode's seed adds: the benchmark family, so that its room
    can be drawn again (:func:`litevla.sim.suite.make_episode`), or a split the caller fixed."""
    start = time.perf_counter()
    results: list[EpisodeResult] = []
    with tqdm(
        total=None, unit="frame", desc="recording", disable=not config.show_progress
    ) as progress:
        for i, (episode_seed, arena) in enumerate(arenas):
            with TurtleBotSim(arena, config.sim) as sim:
                meta = episode_meta(sim, episode_seed, config) | meta_of(episode_seed)
                with EpisodeRecorder(Path(out) / "episodes" / f"episode_{i:06d}", meta) as rec:
                    results.append(drive_episode(sim, rec, episode_seed, config, progress.update))
                    rec.close(**results[-1].final_meta())
            successes = sum(result.success for result in results)
            progress.set_postfix(episodes=f"{i + 1}/{len(arenas)}", successes=successes)
    return RecordSummary.of(results, time.perf_counter() - start)
