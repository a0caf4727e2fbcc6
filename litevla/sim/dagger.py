"""Recovery episodes: one round of DAgger (Ross et al. 2011) on a simulated dataset.

A policy trained on the operator's own episodes never sees the states its mistakes lead to
(beside the target but facing away, close to a wall), so it does not know what to do there,
least of all when each answer comes seconds late and a plan runs open loop. A round drives the
policy in the dataset's training arenas, each answer arriving after a latency it will meet,
draws states from where it went, and records the scripted operator driving from each: its
labels for the policy's own states. Preparing the dataset again and training on it closes the
round; the next round drives the policy trained so.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from litevla.config import check_choices
from litevla.control import ExecutionPolicy, ExecutorConfig
from litevla.data.recorder import EpisodeRecorder
from litevla.policy import Policy
from litevla.sim.evaluate import EvalConfig, EvalReport, evaluate
from litevla.sim.record import (
    EpisodeResult,
    RecordConfig,
    RecordSummary,
    drive_episode,
    episode_meta,
    recorded_config,
)
from litevla.sim.robot import Pose, TurtleBotSim
from litevla.sim.world import Arena, SimConfig, visible

RECOVERY_INDEX = 1000
"""The first recovery episode's number, clear of a recorded dataset's own episodes."""


@dataclass(frozen=True)
class RecoveryConfig:
    """Where the policy is driven, which of its states the operator starts from, how long."""

    count: int = 150
    """Recovery episodes to record."""
    execution: ExecutionPolicy = "latency_aware"
    """How the policy's answers are executed while it is driven (``ExecutorConfig``)."""
    latencies_s: tuple[float, ...] = (0.0,)
    """Sim seconds from frame to answer, one drawn per query: those the policy will meet."""
    every_s: float = 1.0
    """A candidate state every this many sim seconds of each drive."""
    duration_s: float = 3.0
    """Sim seconds of the operator's frames from each state."""
    label_window_s: float = 0.5
    """Sim seconds of the operator's commands after its last frame: the dataset's chunk
    horizon plus lookahead (``PrepareConfig``), so that no frame's label is a plan cut short."""
    seed: int = 0
    """Seed of the draw of states."""

    def __post_init__(self) -> None:
        check_choices(self)


class Origin(NamedTuple):
    """Where an episode was recorded: its seed and, for a benchmark-family episode, its family
    (whose rule drew the room from the seed: :func:`litevla.sim.suite.make_episode`) and the
    colour it named, which a ``suite_every_colour`` dataset varies in each room."""

    seed: int
    family: str | None = None
    colour: str | None = None

    def arena(self) -> Arena | int:
        """The room to drive: drawn again by the family's rule, or the arena of the seed."""
        if self.family is None:
            return self.seed
        from litevla.sim.suite import make_episode

        episode = make_episode(self.family, self.seed)  # type: ignore[arg-type]
        return episode.named(self.colour or episode.colour).arena


class TrainingArenas(NamedTuple):
    """Where a prepared dataset's training episodes were recorded, and how."""

    origins: list[Origin]
    """Each arena once: recovery episodes are recorded in arenas that are there already."""
    record: RecordConfig
    """The settings they were recorded with (sim, camera rate, operator): recovery episodes
    are recorded alike, or their frames would not be the dataset's."""


def training_arenas(dataset: Path) -> TrainingArenas:
    """The arenas and recording settings of a prepared dataset's training episodes (its
    ``manifest.json``), from their meta.json files."""
    manifest = dataset / "manifest.json"
    if not manifest.exists():
        raise FileNotFoundError(
            f"{manifest} is missing: prepare the dataset first (litevla data prepare {dataset})"
        )
    origins, settings = set(), {}
    for name in json.loads(manifest.read_text())["split"]["train"]:
        meta_path = dataset / "episodes" / name / "meta.json"
        meta = json.loads(meta_path.read_text())
        if meta.get("source") != "sim" or "seed" not in meta:
            raise ValueError(
                f"{meta_path} names no simulated arena (source {meta.get('source')!r}): "
                "recovery episodes are recorded in the simulator's arenas only"
            )
        if "record" not in meta:
            raise ValueError(
                f"{meta_path} does not say how it was recorded (no 'record' settings): "
                "record the dataset again with this version (litevla sim record)"
            )
        family = meta.get("family")
        origins.add(Origin(meta["seed"], family, family and meta["target"]["colour"]))
        settings.setdefault(json.dumps(meta["record"], sort_keys=True), []).append(name)
    if len(settings) > 1:
        groups = "; ".join(", ".join(names[:3]) for names in settings.values())
        raise ValueError(
            f"{dataset}'s training episodes were recorded with {len(settings)} different "
            f"settings ({groups}): recovery episodes could match only one of them"
        )
    (recorded,) = settings
    return TrainingArenas(
        sorted(origins, key=lambda o: (o.family or "", o.seed, o.colour or "")),
        recorded_config(json.loads(recorded)),
    )


def drive_config(config: RecoveryConfig, record: RecordConfig) -> EvalConfig:
    """How the policy is driven, in ``record``'s sim: each answer arriving after one of
    ``config.latencies_s``."""
    executor = ExecutorConfig(execution=config.execution).covering(max(config.latencies_s))
    return EvalConfig(sim=record.sim, executor=executor, latency_s=config.latencies_s)


def visited_states(
    report: EvalReport, origins: Sequence[Origin], every_ticks: int, config: RecoveryConfig
) -> list[tuple[Origin, Pose]]:
    """``config.count`` (origin, pose) pairs from the drives of ``report`` in ``origins``
    (:func:`draw_states`, a candidate every ``every_ticks`` control ticks)."""
    drives = [(o, e.trajectory) for o, e in zip(origins, report.episodes, strict=True)]
    return draw_states(drives, every_ticks, config.count, config.seed)


def draw_states(
    drives: list[tuple[Origin, Sequence[tuple[float, float, float]]]],
    every: int,
    count: int,
    seed: int,
) -> list[tuple[Origin, Pose]]:
    """``count`` (origin, pose) pairs at random, in drive order, from the poses every
    ``every`` ticks of each (origin, trajectory) drive, leaving out those still at the
    drive's start (where a slow policy waits for its first answer): the operator's own
    episodes start there already."""
    visited = []
    for origin, trajectory in drives:
        start = np.asarray(trajectory[0])
        for pose in trajectory[every::every]:
            if not np.allclose(pose, start, atol=1e-3):
                visited.append((origin, Pose(*pose)))
    if len(visited) < count:
        raise ValueError(
            f"the drives passed {len(visited)} states away from their start (one every {every} "
            f"ticks) in {len(drives)} arenas, fewer than the {count} recoveries asked for; "
            "lower the count or every_s"
        )
    rng = np.random.default_rng(seed)
    return [visited[i] for i in sorted(rng.choice(len(visited), count, replace=False))]


def other_colour_starts(
    episodes: Path, count: int, seed: int, sim: SimConfig
) -> list[tuple[Origin, Pose]]:
    """``count`` states that the operator passed in the training episodes under ``episodes``
    (:func:`draw_states`, every camera tick a candidate), each with a colour its episode did not
    name: the operator recorded from there labels the view it saw for another instruction.
    Only the instruction then tells the two labels of one view apart, which the operator's own
    episodes teach on their first frames alone; every later frame can be answered without
    reading the colour. The colour is drawn from the other cylinders in view (``sim``'s camera)
    where there are any, so that most such pairs choose between two cylinders in sight rather
    than add one more search turn; from all three otherwise. The episodes are benchmark-family
    episodes whose split was fixed at recording (``suite_every_colour``), so that no state is
    in a validation room; recovery episodes are not drawn from."""
    from litevla.sim.suite import COLOURS

    drives = []
    for meta_path in sorted(Path(episodes).glob("episode_*/meta.json")):
        meta = json.loads(meta_path.read_text())
        if "family" not in meta or "split" not in meta:
            raise ValueError(
                f"{meta_path} is not a benchmark-family episode with its split fixed at "
                "recording: other-colour states are drawn from a suite_every_colour dataset"
            )
        if meta["split"] == "train" and "recovery" not in meta:
            origin = Origin(meta["seed"], meta["family"], meta["target"]["colour"])
            drives.append((origin, meta["trajectory"]))
    rng = np.random.default_rng([seed, len(COLOURS)])
    rooms: dict[Origin, Arena] = {}
    starts = []
    for origin, pose in draw_states(drives, every=1, count=count, seed=seed):
        room = rooms.setdefault(origin, origin.arena())  # type: ignore[arg-type]
        others = [c for c in COLOURS if c != origin.colour]
        seen = [room.cylinders[k].colour for k in visible(room, (pose.x, pose.y, pose.yaw), sim)]
        choices = [c for c in others if c in seen] or others
        starts.append((origin._replace(colour=str(rng.choice(choices))), pose))
    return starts


def record_recoveries(
    out: Path,
    starts: Iterable[tuple[Origin, Pose]],
    duration_s: float,
    label_window_s: float,
    config: RecordConfig,
) -> RecordSummary:
    """Record the operator driving from each (origin, pose) of ``starts`` into
    ``out/episodes``: frames for ``duration_s``, commands for ``label_window_s`` longer, so
    that the last frame's label is as whole as any frame's of an operator episode. They are
    training episodes (``split: train`` in their meta.json), so no validation frame is one of
    them, numbered from :data:`RECOVERY_INDEX` or after the last episode there, whichever is
    later: an earlier round's episodes stay."""
    start = time.perf_counter()
    episodes = Path(out) / "episodes"
    numbers = [int(path.name.removeprefix("episode_")) for path in episodes.glob("episode_*")]
    first_index = max([RECOVERY_INDEX - 1, *numbers]) + 1
    drive = replace(config, time_limit_s=duration_s + label_window_s)
    results: list[EpisodeResult] = []
    for index, (origin, pose) in enumerate(starts, start=first_index):
        operator_seed = origin.seed * 1000 + index  # its own noise, not the arena's episode's
        with TurtleBotSim(origin.arena(), config.sim) as sim:
            sim.place(pose.x, pose.y, pose.yaw)
            family = {"family": origin.family} if origin.family is not None else {}
            meta = {
                **episode_meta(sim, origin.seed, config),
                **family,
                "start_pose": [pose.x, pose.y, pose.yaw],
                "split": "train",
                "recovery": {
                    "operator_seed": operator_seed,
                    "frames_s": duration_s,
                    "label_window_s": label_window_s,
                },
            }
            with EpisodeRecorder(episodes / f"episode_{index:06d}", meta) as recorder:
                results.append(
                    drive_episode(sim, recorder, operator_seed, drive, frames_until_s=duration_s)
                )
                recorder.close(**results[-1].final_meta())
    return RecordSummary.of(results, time.perf_counter() - start)


def record_round(
    dataset: Path, policy: Policy, config: RecoveryConfig, source: Path | None = None
) -> tuple[EvalReport, RecordSummary]:
    """One round on ``dataset``: ``policy`` driven in the training arenas of ``source`` (a
    prepared dataset, default ``dataset`` itself), then ``config.count`` recovery episodes
    recorded beside ``dataset``'s episodes, with the settings ``source``'s were recorded with.
    The dataset must be prepared again before training on them."""
    origins, record = training_arenas(source or dataset)
    rooms = [origin.arena() for origin in origins]
    drive = drive_config(config, record)
    report = evaluate(lambda sim: policy, rooms, drive, progress=False)
    starts = visited_states(report, origins, drive.ticks(config.every_s), config)
    summary = record_recoveries(dataset, starts, config.duration_s, config.label_window_s, record)
    return report, summary
