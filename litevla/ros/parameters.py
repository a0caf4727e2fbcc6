"""The ROS parameters of every LiteVLA node, and the policy the inference node loads.

Importable without rclpy (tests, launch checks and tools read them on any machine): each node
declares the fields of its frozen dataclass as ROS parameters with these defaults, builds the
dataclass from the values given (so ``__post_init__`` validates them at start), and passes
later ``set_parameters`` calls through :func:`apply_changes`, which applies a change only to a
field named in ``RUNTIME`` and only if the new dataclass validates; everything else is refused
as read-only. A parameter is never accepted and then ignored.
"""

from __future__ import annotations

import importlib
import math
import os
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, ClassVar, TypeVar

from litevla.actions import SafetyLimits, check_max_actions
from litevla.control import EXECUTION_POLICIES, ExecutionPolicy, ExecutorConfig
from litevla.model.prompt import DEFAULT_INSTRUCTION
from litevla.policy import Policy
from litevla.policy_spec import default_execution
from litevla.ros.convert import MAX_FRAME_PIXELS
from litevla.runs import EDGE_EXPORT, ROBOT_DATASET
from litevla.runtime import BACKENDS, PolicyConfig, load_policy

TIMING_TOPIC = "/litevla/timing"
"""JSON per query: frame stamp and age, when the action was decided, latency, parsed, whether
the executor took it, and the execution policy in use."""
DIAGNOSTICS_TOPIC = "/litevla/diagnostics"
"""JSON once a second and whenever the command's reason changes: counters of rejected frames,
refused stamps and discarded predictions, the operator's enable state, the execution policy and
the last command's reason."""
ENABLE_TOPIC = "/litevla/enable"
"""``std_msgs/Bool``, transient local: the operator's override (false: zero velocity)."""
INSTRUCTION_TOPIC = "/litevla/instruction"
"""``std_msgs/String``, transient local: the task every query from now on asks (an operator's or
a mission planner's); it replaces the ``instruction`` parameter while the node runs."""
MAX_INSTRUCTION_CHARS = 200
"""Longest instruction accepted: a prompt that long already crowds the image out of a small
model's context."""
STATUS_TOPIC = "/litevla/sim_status"
"""JSON from the sim bridge: pose, distance to the target, reached, collisions, and the judged
episode's state (its trajectory too, once it has ended)."""


def check_instruction(text: str) -> str:
    """``text`` if a policy may be asked it; else ValueError saying why: empty, longer than
    :data:`MAX_INSTRUCTION_CHARS`, or holding a control character."""
    if not text.strip():
        raise ValueError("the instruction is empty")
    if len(text) > MAX_INSTRUCTION_CHARS:
        raise ValueError(
            f"the instruction has {len(text)} characters, more than {MAX_INSTRUCTION_CHARS}"
        )
    if control := sorted({repr(c) for c in text if not c.isprintable()}):
        raise ValueError(f"the instruction holds control characters ({', '.join(control)})")
    return text


@dataclass(frozen=True)
class InferParameters:
    """``litevla-infer``: which policy, which topics, how its chunks are executed."""

    backend: str = "gguf"
    """A LiteVLA backend, or ``package.module:factory`` taking a PolicyConfig."""
    checkpoint: str = str(EDGE_EXPORT)
    instruction: str = DEFAULT_INSTRUCTION
    image_topic: str = "/camera/image_raw"
    compressed: bool = False
    """Subscribe to ``sensor_msgs/CompressedImage`` (JPEG or PNG) instead of ``Image``."""
    cmd_topic: str = "/cmd_vel"
    """Where velocity goes. Behind twist_mux, a topic of its own at a priority below teleop."""
    stamped: bool = False
    """Publish ``TwistStamped``, as the TurtleBot 4 expects on Jazzy."""
    action_topic: str = "/litevla/action"
    enabled_at_start: bool = True
    """Whether the robot may move before anything is received on ``/litevla/enable``. A
    latched ``false`` published before the node starts is received at start and wins."""
    control_rate_hz: float = ExecutorConfig.control_rate_hz
    execution: str = ""
    """``stop_and_wait``, ``replace_on_arrival`` or ``latency_aware`` (see litevla.control);
    empty takes the policy's recommendation from its ``policy.json`` (``stop_and_wait`` for a
    checkpoint without one)."""
    stale_timeout_s: float = 0.0
    """Watchdog: stop when no prediction arrived for this long. 0 takes the executor's default
    raised to cover the warm-up query's latency; a value at or below that latency is refused
    at start, naming both."""
    max_frame_age_s: float = 0.0
    """Oldest frame (s, by its header stamp) a prediction may have been computed on; older
    frames are refused on arrival and older predictions discarded. 0 derives it as above."""
    max_linear_mps: float = SafetyLimits.max_linear_mps
    max_angular_radps: float = SafetyLimits.max_angular_radps
    max_duration_s: float = SafetyLimits.max_duration_s
    max_frame_pixels: int = MAX_FRAME_PIXELS
    """Largest decoded frame (width x height) accepted; larger ones are rejected before they
    are decoded (a 100-byte JPEG header can claim 30000x30000)."""
    threads: int = 0
    """Inference threads; 0 takes every core but one. llama.cpp's and OpenMP's threads spin
    while they wait for each other, so on every core they fight the control timer, DDS and
    the camera driver (or the simulator) for it; docs/ros.md has the measured difference."""
    image_side_px: int = 0
    max_actions: int = 0
    """Most actions one answer may list; 0 takes the policy's plan length (``policy.json``),
    and another value that contradicts it is refused at start."""

    RUNTIME: ClassVar[frozenset[str]] = frozenset(
        {"instruction", "max_linear_mps", "max_angular_radps", "max_duration_s"}
    )
    """Applied while running: the instruction of the next query, and limits that the
    executor checks every prediction against."""

    def __post_init__(self) -> None:
        if self.execution and self.execution not in EXECUTION_POLICIES:
            raise ValueError(
                f"execution {self.execution!r}: choose from {', '.join(EXECUTION_POLICIES)}"
            )
        positive = ("control_rate_hz", "max_frame_pixels")
        not_negative = ("stale_timeout_s", "max_frame_age_s", "threads", "image_side_px")
        for name in positive + not_negative:
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0 or (name in positive and value == 0):
                bound = "> 0" if name in positive else ">= 0"
                raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")
        self.limits()  # validates the three limits
        if self.max_actions:
            check_max_actions(self.max_actions)
        check_instruction(self.instruction)

    def limits(self) -> SafetyLimits:
        return SafetyLimits(self.max_linear_mps, self.max_angular_radps, self.max_duration_s)

    def executor_config(self, latency_s: float) -> ExecutorConfig:
        """The executor's config for a policy measured at ``latency_s`` per query.

        A limit left at 0 becomes the executor's default raised to cover ``latency_s``; one
        set too small raises ValueError naming it and ``latency_s``.
        """
        chosen = {"stale_timeout_s": self.stale_timeout_s, "max_frame_age_s": self.max_frame_age_s}
        base = ExecutorConfig(
            control_rate_hz=self.control_rate_hz,
            limits=self.limits(),
            execution=self.execution_policy(),
        )
        covering = base.covering(latency_s)
        config = replace(
            base,
            **{name: value or getattr(covering, name) for name, value in chosen.items()},
        )
        config.check_latency(latency_s)
        return config

    def execution_policy(self) -> ExecutionPolicy:
        """The execution policy given, else the checkpoint's recommendation (policy.json)."""
        if self.execution:
            return self.execution  # type: ignore[return-value]  # validated at start
        return default_execution(Path(self.checkpoint))

    def policy_config(self) -> PolicyConfig:
        return PolicyConfig(
            checkpoint=Path(self.checkpoint),
            threads=self.threads or max(1, (os.cpu_count() or 1) - 1),
            image_side_px=self.image_side_px,
            limits=self.limits(),
            max_actions=self.max_actions,
        )


@dataclass(frozen=True)
class CaptureParameters:
    """``litevla-capture``: where the episode goes and which topics it records."""

    dataset: str = str(ROBOT_DATASET)
    """Root folder; each run adds ``episodes/episode_NNNNNN``."""
    instruction: str = DEFAULT_INSTRUCTION
    image_topic: str = "/camera/image_raw"
    compressed: bool = False
    cmd_topic: str = "/cmd_vel"
    stamped: bool = False
    max_frame_pixels: int = MAX_FRAME_PIXELS
    silence_warning_s: float = 5.0
    """Warn (naming topic, type and QoS) when a topic has been silent this long."""

    RUNTIME: ClassVar[frozenset[str]] = frozenset()

    def __post_init__(self) -> None:
        if not self.max_frame_pixels > 0 or not self.silence_warning_s > 0:
            raise ValueError("max_frame_pixels and silence_warning_s must be > 0")


@dataclass(frozen=True)
class SimBridgeParameters:
    """``litevla-sim-bridge``: arena, topics and rates of the simulated TurtleBot."""

    seed: int = 1000
    """The room: a benchmark episode's seed (its room, start and named cylinder), or a smaller
    seed for a single-task arena (:func:`~litevla.sim.suite.seed_arena`)."""
    image_topic: str = "/camera/image_raw"
    odom_topic: str = "/odom"
    cmd_topic: str = "/cmd_vel"
    stamped: bool = False
    camera_rate_hz: float = 10.0
    odom_rate_hz: float = 20.0
    physics_rate_hz: float = 100.0
    cmd_timeout_s: float = 0.5
    operator: bool = False
    operator_rate_hz: float = 20.0
    publish_clock: bool = False
    """Publish sim time on ``/clock`` and stamp everything with it, so that nodes started
    with ``use_sim_time:=true`` run on the simulator's clock."""
    time_limit_s: float = 0.0
    """Run one judged episode: from the first command on ``cmd_topic``, the benchmark's success
    rule is applied each control tick, and the episode ends (the base stops and ignores
    commands) at success, at a stall or after this many sim seconds. 0: no episode, the robot
    runs until the bridge stops."""
    success_hold_s: float = 0.5
    """The success rule: a predicted ``stop`` (the inference node's command reason) held this
    long with the robot in the target's success zone."""
    stall_s: float = 0.0
    """End the episode as stalled after standing still this long under a stop outside the
    target's zone; 0 never does."""

    RUNTIME: ClassVar[frozenset[str]] = frozenset()

    def __post_init__(self) -> None:
        for name in ("camera_rate_hz", "odom_rate_hz", "physics_rate_hz", "operator_rate_hz"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        for name in ("time_limit_s", "success_hold_s", "stall_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0")


P = TypeVar("P", InferParameters, CaptureParameters, SimBridgeParameters)


def defaults(kind: type[P]) -> dict[str, Any]:
    """ROS parameter names and default values of ``kind``."""
    return {f.name: f.default for f in fields(kind)}


def apply_changes(current: P, changes: dict[str, Any]) -> tuple[P, str]:
    """``current`` with ``changes`` applied, and ``""``; or ``current`` and why not.

    A change to a field outside ``RUNTIME`` is refused as read-only (it takes a restart);
    one that fails validation is refused with the validation's message.
    """
    read_only = sorted(name for name in changes if name not in current.RUNTIME)
    if read_only:
        return current, (
            f"{', '.join(read_only)} cannot change while the node runs; restart it with "
            f"-p {read_only[0]}:=VALUE (settable at runtime: {', '.join(sorted(current.RUNTIME))})"
        )
    try:
        return replace(current, **changes), ""
    except ValueError as error:
        return current, str(error)


def make_policy(backend: str, config: PolicyConfig) -> Policy:
    """A LiteVLA backend by name, or any factory given as ``package.module:callable``."""
    if backend in BACKENDS:
        return load_policy(replace(config, backend=backend))
    module, separator, name = backend.partition(":")
    if not separator:
        raise ValueError(f"backend {backend!r} is neither one of {BACKENDS} nor module:callable")
    return getattr(importlib.import_module(module), name)(config)
