"""Closed-loop evaluation of a policy in the simulator, with the query latency on sim time.

The loop runs at the executor's control rate on sim time. When the
:class:`~litevla.control.ChunkExecutor` wants a frame, the forward camera is rendered and the
policy queried; its answer *arrives* ``latency_s`` sim seconds later, while the physics runs on
and the executor keeps executing the chunk it has. So the same executor as on the robot decides
what an answer means over time, and a slow model is evaluated as it would drive, deterministically
and independently of how fast this machine is. The policy's own speed is reported separately, as
queries per wall second. ``latency_s`` may hold several values: each query then draws one (a
measured distribution, e.g. the per-query times of ``litevla bench latency --json``).

Success rule: the episode succeeds once the executor holds a predicted ``stop`` (a parsed stop,
not a parse failure) with the robot within the success radius for ``success_hold_s`` of
consecutive control ticks. Reaching the target without stopping, or stopping short, is a timeout
(or, with ``stall_s``, ends early as stalled).

Policies are built per episode by a ``PolicyFactory`` that receives the episode's sim. A learned
policy ignores it (``lambda sim: policy``); the privileged ``OraclePolicy`` needs it to plan.
A factory also gives a policy with memory a fresh state in every episode.
"""

import json
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from litevla.actions import format_action, label_from_velocity
from litevla.config import to_json
from litevla.control import ChunkExecutor, ExecutorConfig
from litevla.policy import Policy, Prediction, prediction_from_text
from litevla.sim.operator import Operator, OperatorConfig
from litevla.sim.plot import plot_trajectories
from litevla.sim.record import OPERATOR_STREAM
from litevla.sim.robot import TurtleBotSim
from litevla.sim.world import Arena, SimConfig, make_arena

PolicyFactory = Callable[[TurtleBotSim], Policy]
"""Builds the policy for one episode from its sim (learned policies ignore the argument)."""


LATENCY_STREAM = 7
"""Random stream (beside the arena seed) from which per-query latencies are drawn."""


@dataclass(frozen=True)
class EvalConfig:
    """How an episode is run and judged."""

    sim: SimConfig = field(default_factory=SimConfig)
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    """Control rate, execution policy and watchdog: what the ROS node runs with."""
    latency_s: tuple[float, ...] = (0.0,)
    """Sim seconds from taking a frame to its answer's arrival; each query draws one of these
    uniformly (one value: a fixed latency)."""
    time_limit_s: float = 60.0
    """Sim seconds after which an episode ends as a timeout; a running action is cut short."""
    success_hold_s: float = 0.5
    """Sim seconds the robot must stay within the success radius under a predicted ``stop``."""
    stall_s: float = 0.0
    """End an episode as a failure once the robot has stood still under a predicted ``stop``
    for this many sim seconds outside the success radius; 0 never does. The frame no longer
    changes, so a deterministic policy answering at once would only repeat its ``stop`` until
    the time limit (at the cost of a query per control period)."""

    def __post_init__(self) -> None:
        steps = 1.0 / (self.executor.control_rate_hz * self.sim.timestep_s)
        if abs(steps - round(steps)) > 1e-9 or steps < 1:
            raise ValueError(
                f"control period 1/{self.executor.control_rate_hz} s must be a whole number of "
                f"{self.sim.timestep_s} s physics timesteps; pick e.g. control_rate_hz=20"
            )
        if not self.latency_s or min(self.latency_s) < 0:
            raise ValueError(f"latency_s needs one or more values >= 0, got {self.latency_s}")
        self.executor.check_latency(max(self.latency_s))

    def ticks(self, seconds: float) -> int:
        """Whole control periods in ``seconds``, at least one."""
        return max(1, round(seconds * self.executor.control_rate_hz))


@dataclass(frozen=True)
class EpisodeEval:
    """What happened in one evaluated episode (times are sim seconds unless named wall)."""

    seed: int
    instruction: str
    success: bool
    time_to_target_s: float | None
    """Sim time at which the success rule was met (the stop hold included); None on timeout."""
    sim_time_s: float
    collision_ticks: int
    """Control ticks that ended with the robot touching a wall, box or cylinder."""
    queries: int
    parse_failures: int
    """Queries whose text did not parse; each was executed as a stop."""
    discarded: int
    """Answers the executor threw away because their frame had grown too old."""
    actions: tuple[str, ...]
    """The policy's raw output text, one per query."""
    trajectory: tuple[tuple[float, float, float], ...]
    """Pose (x m, y m, yaw rad) at the start and after every control tick."""
    final_distance_m: float
    """Robot centre to target surface at the end, in metres."""
    stopped_at: str | None
    """Colour of the cylinder whose success zone the robot last held a predicted stop in for
    ``success_hold_s`` (the target's on success); None if it held no stop at any."""
    policy_wall_s: float
    """Wall-clock seconds spent inside ``policy.predict``."""
    stalled: bool = False
    """Ended early, stopped short of the target (:attr:`EvalConfig.stall_s`)."""

    @property
    def collided(self) -> bool:
        return self.collision_ticks > 0

    @property
    def outcome(self) -> str:
        return "success" if self.success else "stalled" if self.stalled else "timeout"

    def to_dict(self) -> dict[str, Any]:
        return {
            **asdict(self),
            "collided": self.collided,
            "outcome": self.outcome,
            "trajectory": [[round(value, 4) for value in pose] for pose in self.trajectory],
        }


@dataclass(frozen=True)
class EvalReport:
    """Per-episode results over many seeds and the rates reported beside them."""

    config: EvalConfig
    episodes: tuple[EpisodeEval, ...]

    @property
    def success_rate(self) -> float:
        return float(np.mean([e.success for e in self.episodes]))

    @property
    def collision_rate(self) -> float:
        """Fraction of episodes with at least one collision tick."""
        return float(np.mean([e.collided for e in self.episodes]))

    @property
    def mean_time_to_target_s(self) -> float | None:
        """Mean over successful episodes; None when there were none."""
        times = [e.time_to_target_s for e in self.episodes if e.time_to_target_s is not None]
        return float(np.mean(times)) if times else None

    @property
    def mean_queries(self) -> float:
        return float(np.mean([e.queries for e in self.episodes]))

    @property
    def parse_failure_rate(self) -> float:
        """Fraction of all queries whose output did not parse."""
        queries = sum(e.queries for e in self.episodes)
        return sum(e.parse_failures for e in self.episodes) / queries if queries else 0.0

    @property
    def queries_per_policy_second(self) -> float:
        """Policy throughput: queries per wall second spent inside ``policy.predict``."""
        seconds = sum(e.policy_wall_s for e in self.episodes)
        return sum(e.queries for e in self.episodes) / seconds if seconds > 0 else 0.0

    def summary(self) -> str:
        mean_time = self.mean_time_to_target_s
        time_text = "n/a" if mean_time is None else f"{mean_time:.1f} s"
        latency = self.config.latency_s
        latency_text = f"{np.mean(latency):.3g} s" + ("" if len(latency) == 1 else " mean")
        return (
            f"{self.config.executor.execution}, latency {latency_text}: "
            f"{len(self.episodes)} episodes: success {self.success_rate:.0%}, "
            f"collision {self.collision_rate:.0%}, time to target {time_text}, "
            f"{self.mean_queries:.1f} queries/episode, parse failures "
            f"{self.parse_failure_rate:.1%}, {self.queries_per_policy_second:.1f} queries/s"
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "config": to_json(self.config),
            "summary": self.summary(),
            "success_rate": self.success_rate,
            "collision_rate": self.collision_rate,
            "mean_time_to_target_s": self.mean_time_to_target_s,
            "mean_queries": self.mean_queries,
            "parse_failure_rate": self.parse_failure_rate,
            "queries_per_policy_second": self.queries_per_policy_second,
            "episodes": [episode.to_dict() for episode in self.episodes],
        }


def measured_latency_s(bench_json: Path, backend: str) -> tuple[float, ...]:
    """Per-query seconds of ``backend`` in a ``litevla bench latency --json`` file."""
    rows = {row["backend"]: row for row in json.loads(Path(bench_json).read_text())["rows"]}
    if backend not in rows:
        raise ValueError(f"{bench_json} has no row for backend {backend!r}; it has {sorted(rows)}")
    if "totals_s" not in rows[backend]:
        raise ValueError(f"{bench_json} keeps no per-query times; re-run litevla bench latency")
    return tuple(float(t) for t in rows[backend]["totals_s"])


class ConstantPolicy:
    """Says the same text at every query: a baseline and a probe for the harness."""

    def __init__(self, text: str) -> None:
        self.text = text

    def predict(self, image: np.ndarray, instruction: str) -> Prediction:
        return prediction_from_text(self.text, {})


class OraclePolicy:
    """The scripted operator that labelled the dataset, speaking the action language.

    At each query it takes the operator's (v, omega) command for the current privileged state and
    labels it like the dataset does, held for ``duration_s``: the score of a policy that imitates
    the labels perfectly at this query rate. Its operator noise is seeded by the arena's seed.
    ``target_index`` drives it to another cylinder than the instruction's (a baseline).
    """

    def __init__(
        self, sim: TurtleBotSim, duration_s: float = 0.5, target_index: int | None = None
    ) -> None:
        rng = np.random.default_rng([sim.arena.seed, OPERATOR_STREAM])
        self.operator = Operator(sim, OperatorConfig(), rng, target_index)
        self.duration_s = duration_s

    def predict(self, image: np.ndarray, instruction: str) -> Prediction:
        linear, angular = self.operator.command()
        action = label_from_velocity(linear, angular, self.duration_s)
        return prediction_from_text(format_action(action), {})


class EpisodeJudge:
    """The success rule, tick by tick: one home for it, run by this harness and by the ROS
    sim bridge (``litevla-sim-bridge``) alike.

    Each control tick it is told whether the command is a predicted ``stop``, which cylinder's
    success zone holds the robot (None: none), whether that is the target's, and how far the
    robot moved. It answers ``success`` once a stop has been held in the target's zone for
    ``hold_ticks``, ``stalled`` once the robot has stood still under a stop outside it for
    ``stall_ticks`` (None: never), else None.
    """

    def __init__(self, hold_ticks: int, stall_ticks: int | None = None) -> None:
        self.hold_ticks, self.stall_ticks = hold_ticks, stall_ticks
        self.holding: str | None = None  # the colour whose zone the robot stands in under a stop
        self.held = self.still = 0
        self.stopped_at: str | None = None
        """Colour of the zone where a stop was last held for ``hold_ticks``."""

    def tick(self, stopped: bool, zone: str | None, at_target: bool, moved: float) -> str | None:
        zone = zone if stopped else None
        self.held = self.held + 1 if zone is not None and zone == self.holding else int(bool(zone))
        self.holding = zone
        if self.held >= self.hold_ticks:
            self.stopped_at = zone
            if at_target:
                return "success"
        self.still = self.still + 1 if stopped and not at_target and moved < 1e-4 else 0
        if self.stall_ticks is not None and self.still >= self.stall_ticks:
            return "stalled"
        return None


def evaluate_episode(
    make_policy: PolicyFactory, arena: Arena | int, config: EvalConfig
) -> EpisodeEval:
    """Run one arena (or the arena of a seed) until the success rule is met or the time limit
    passes."""
    period_s = 1.0 / config.executor.control_rate_hz
    limit_ticks = config.ticks(config.time_limit_s)
    with TurtleBotSim(arena, config.sim) as sim:
        latencies = np.random.default_rng([sim.arena.seed, LATENCY_STREAM])
        policy = make_policy(sim)
        executor = ChunkExecutor(config.executor, clock=lambda: sim.time_s)
        start = sim.pose()
        trajectory = [(start.x, start.y, start.yaw)]
        texts: list[str] = []
        in_flight: tuple[float, float, Prediction] | None = None  # arrival, frame time, answer
        collision_ticks = parse_failures = 0
        stall_ticks = config.ticks(config.stall_s) if config.stall_s > 0 else None
        judge = EpisodeJudge(config.ticks(config.success_hold_s), stall_ticks)
        policy_wall_s = 0.0
        outcome: str | None = None
        for _ in range(limit_ticks):
            now = sim.time_s
            if in_flight is not None and in_flight[0] <= now + 1e-9:
                executor.submit(in_flight[2], in_flight[1])
                in_flight = None
            if in_flight is None and executor.wants_frame(now):
                image = sim.render()
                began = time.perf_counter()
                prediction = policy.predict(image, sim.instruction)
                policy_wall_s += time.perf_counter() - began
                texts.append(prediction.text)
                parse_failures += not prediction.parsed
                latency = float(latencies.choice(config.latency_s))
                if latency > 0:
                    in_flight = (now + latency, now, prediction)
                else:
                    executor.submit(prediction, now)
            command = executor.command()
            sim.step(command.linear_x, command.angular_z, period_s)
            pose = sim.pose()
            moved = np.abs(np.subtract((pose.x, pose.y, pose.yaw), trajectory[-1])).max()
            trajectory.append((pose.x, pose.y, pose.yaw))
            collision_ticks += sim.in_collision()
            stopped = command.reason == "stop"
            zone = sim.zone_colour() if stopped else None
            outcome = judge.tick(stopped, zone, sim.reached_target(), moved)
            if outcome is not None:
                break
        success = outcome == "success"
        return EpisodeEval(
            seed=sim.arena.seed,
            instruction=sim.instruction,
            success=success,
            time_to_target_s=sim.time_s if success else None,
            sim_time_s=sim.time_s,
            collision_ticks=collision_ticks,
            queries=len(texts),
            parse_failures=parse_failures,
            discarded=executor.discarded,
            actions=tuple(texts),
            trajectory=tuple(trajectory),
            final_distance_m=sim.distance_to_target(),
            stopped_at=judge.stopped_at,
            policy_wall_s=policy_wall_s,
            stalled=outcome == "stalled",
        )


def evaluate(
    make_policy: PolicyFactory,
    seeds: Iterable[Arena | int],
    config: EvalConfig = EvalConfig(),
    progress: bool = True,
) -> EvalReport:
    """Evaluate a policy in every room given (or the arena of every seed), one fresh policy
    per episode."""
    episodes = []
    with tqdm(list(seeds), unit="episode", desc="evaluating", disable=not progress) as bar:
        for seed in bar:
            episodes.append(evaluate_episode(make_policy, seed, config))
            bar.set_postfix(successes=sum(e.success for e in episodes))
    return EvalReport(config, tuple(episodes))


def plot_eval(report: EvalReport, path: Path) -> None:
    """Top-down trajectory of every episode, titled with its seed and outcome."""
    panels = [
        (
            make_arena(episode.seed, report.config.sim),
            episode.trajectory,
            f"seed {episode.seed}: {episode.outcome}" + (", collided" if episode.collided else ""),
        )
        for episode in report.episodes
    ]
    plot_trajectories(panels, path)


def main_eval_sim(
    make_policy: PolicyFactory,
    seeds: Iterable[int],
    out_dir: Path,
    config: EvalConfig = EvalConfig(),
) -> EvalReport:
    """Evaluate; write ``eval.json`` and ``trajectories.png`` into ``out_dir``; print a summary."""
    report = evaluate(make_policy, seeds, config)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "eval.json").write_text(json.dumps(report.to_dict(), indent=2) + "\n")
    plot_eval(report, out_dir / "trajectories.png")
    print(report.summary())
    return report


def compare_with_operator(
    policy: Policy, seeds: Iterable[int], out_dir: Path, config: EvalConfig = EvalConfig()
) -> tuple[EvalReport, EvalReport]:
    """Evaluate ``policy`` and, on the same arenas, the scripted operator as the baseline.

    The operator answers at once (latency 0): it stands for the human who drove the dataset.
    Writes ``out_dir/eval.json`` (+ plot) and ``out_dir/operator/eval.json`` (+ plot).
    """
    seeds = list(seeds)
    print("policy:")
    learned = main_eval_sim(lambda sim: policy, seeds, out_dir, config)
    print("scripted operator on the same arenas (baseline):")
    operator_config = replace(config, latency_s=(0.0,))
    operator = main_eval_sim(OraclePolicy, seeds, out_dir / "operator", operator_config)
    return learned, operator
