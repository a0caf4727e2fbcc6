"""The action language: the one grammar between model text and robot motion.

Every string the policy emits, every dataset label and the token trie every backend decodes
over (``litevla.runtime.constrained``) derive from the definitions in this module::

    plan      := action (" " action){0,3}      (``stop`` only as the last action)
    action    := "stop" | verb "_" speed "_" duration "s"
    verb      := "forward" | "backward" | "turn_left" | "turn_right"
    speed     := decimal with 1 or 2 fractional digits, > 0
    duration  := decimal with exactly 1 fractional digit, > 0 (seconds)

Examples: ``forward_0.2_3.0s``, ``turn_left_0.1_2.5s``, ``backward_0.05_1.0s``, ``stop``.

A policy answers a *plan*: one action, as in the paper, or a short sequence executed one after
the other (``turn_left_0.5_1.0s forward_0.2_2.5s stop``). A model that needs seconds per query
must say what to do for longer than one constant motion lasts, or the robot stands still while
it reasons; one action per answer is the plan of length one. Actions are separated by one
space, which every byte-level pre-tokenizer splits at, so a plan's tokens are its actions'
tokens in a row (see ``litevla.runtime.constrained``).

Units and signs follow REP 103 (x forward, z up, yaw counter-clockwise positive): ``forward``
and ``backward`` speeds are m/s along +x and -x (``linear.x``); ``turn_left`` and ``turn_right``
speeds are rad/s about +z and -z (``angular.z``), so ``turn_left`` is a positive yaw rate.

``stop`` is always bare: it means zero velocity, held until the next action arrives, so its
speed and duration are both 0.

Strings are ASCII, canonical and whole: no whitespace but the single spaces between a plan's
actions, no leading zeros (``0.2``, not
``00.2``), no redundant trailing zero (``0.2``, not ``0.20``; ``1.0`` is fine), nothing before
or after. Canonical form makes ``format_action(parse_action(s)) == s`` for every accepted ``s``.

Out-of-range policy: values beyond :class:`SafetyLimits` are **rejected, never clamped**. A
parse failure or a limit violation raises :class:`ActionParseError`, and the caller commands
zero velocity instead; a model output that does not parse never moves the robot.
"""

from __future__ import annotations

import itertools
import math
import re
import unicodedata
from dataclasses import dataclass
from typing import Literal, get_args

Verb = Literal["forward", "backward", "turn_left", "turn_right", "stop"]
VERBS: tuple[Verb, ...] = get_args(Verb)
LINEAR_VERBS: tuple[Verb, ...] = ("forward", "backward")
ANGULAR_VERBS: tuple[Verb, ...] = ("turn_left", "turn_right")

MAX_PLAN_ACTIONS = 4
"""Most actions in one answer: at up to 5 s each, more than the 11 s a Raspberry Pi 4 query
takes, and few enough that a token-level decoder bounds the answer's length."""
PLAN_SEPARATOR = " "
SPEED_DECIMALS = 2
"""Speeds resolve to 0.01 m/s or 0.01 rad/s."""
DURATION_DECIMALS = 1
"""Durations resolve to 0.1 s."""

NUMBER_PATTERN = r"(?:0|[1-9][0-9]*)\.[0-9]"
"""A canonical decimal's integer part and first digit; other action languages reuse it."""
_ACTION_RE = re.compile(
    rf"stop|(forward|backward|turn_left|turn_right)_({NUMBER_PATTERN}{{1,{SPEED_DECIMALS}}})"
    rf"_({NUMBER_PATTERN}{{{DURATION_DECIMALS}}})s",
    re.ASCII,
)


class ActionParseError(ValueError):
    """Text that is not a valid action within the safety limits; it must not move the robot."""


def format_decimal(value: float, decimals: int) -> str:
    """Canonical decimal: at least one and at most ``decimals`` fractional digits."""
    text = f"{value:.{decimals}f}"
    while text.endswith("0") and not text.endswith(".0"):
        text = text[:-1]
    return text


def on_grammar_grid(speed: float, duration_s: float) -> tuple[float, float]:
    """``(speed, duration_s)`` rounded onto the grammar's grid; ValueError unless both are
    > 0 and already on it (at most SPEED_DECIMALS and DURATION_DECIMALS digits)."""
    if not (on_grid(speed, SPEED_DECIMALS) and round(speed, SPEED_DECIMALS) > 0):
        raise ValueError(f"speed {speed!r} must be > 0 with at most {SPEED_DECIMALS} decimals")
    if not (on_grid(duration_s, DURATION_DECIMALS) and round(duration_s, DURATION_DECIMALS) > 0):
        raise ValueError(f"duration_s {duration_s!r} must be > 0 with {DURATION_DECIMALS} decimal")
    return round(speed, SPEED_DECIMALS), round(duration_s, DURATION_DECIMALS)


def on_grid(value: float, decimals: int) -> bool:
    """Whether ``value`` is finite and has at most ``decimals`` fractional digits."""
    scaled = value * 10**decimals
    return math.isfinite(value) and abs(scaled - round(scaled)) < 1e-6


@dataclass(frozen=True)
class Action:
    """One motion command: a verb, a speed (m/s or rad/s, always >= 0) and a duration (s).

    ``stop`` has speed 0 and duration 0 (hold zero velocity until replaced). Construction
    checks that the values are representable in the grammar, so every ``Action`` formats.
    """

    verb: Verb
    speed: float = 0.0
    duration_s: float = 0.0

    def __post_init__(self) -> None:
        if self.verb not in VERBS:
            raise ValueError(f"unknown verb {self.verb!r}; expected one of {VERBS}")
        if self.verb == "stop":
            if self.speed != 0.0 or self.duration_s != 0.0:
                raise ValueError("'stop' is bare: speed and duration_s must be 0")
            return
        speed, duration_s = on_grammar_grid(self.speed, self.duration_s)
        object.__setattr__(self, "speed", speed)
        object.__setattr__(self, "duration_s", duration_s)

    @property
    def linear_x(self) -> float:
        """Forward velocity in m/s (REP 103: +x forward)."""
        return {"forward": self.speed, "backward": -self.speed}.get(self.verb, 0.0)

    @property
    def angular_z(self) -> float:
        """Yaw rate in rad/s (REP 103: counter-clockwise positive, so turn_left > 0)."""
        return {"turn_left": self.speed, "turn_right": -self.speed}.get(self.verb, 0.0)

    def mirrored(self) -> Action:
        """The action seen in a horizontally flipped image: left and right swap."""
        swap: dict[Verb, Verb] = {"turn_left": "turn_right", "turn_right": "turn_left"}
        return Action(swap.get(self.verb, self.verb), self.speed, self.duration_s)


STOP = Action("stop")


@dataclass(frozen=True)
class SafetyLimits:
    """Largest commands the robot may execute; beyond them an action is rejected.

    Defaults suit a TurtleBot 4 indoors (its base tops out near 0.31 m/s).
    """

    max_linear_mps: float = 0.3
    max_angular_radps: float = 1.0
    max_duration_s: float = 5.0

    def __post_init__(self) -> None:
        for name in ("max_linear_mps", "max_angular_radps", "max_duration_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"SafetyLimits.{name} must be a finite number > 0, got {value!r}")

    def max_speed(self, verb: Verb) -> float:
        """The speed limit that applies to ``verb`` (m/s or rad/s)."""
        return self.max_angular_radps if verb in ANGULAR_VERBS else self.max_linear_mps

    def check(self, action: Action) -> Action:
        """Return ``action`` unchanged if it is within the limits, else raise ActionParseError."""
        if action.verb == "stop":
            return action
        unit = "rad/s" if action.verb in ANGULAR_VERBS else "m/s"
        check_within(
            format_action(action),
            (action.speed, self.max_speed(action.verb), unit),
            (action.duration_s, self.max_duration_s),
        )
        return action


def check_within(text: str, speed: tuple[float, float, str], duration: tuple[float, float]) -> None:
    """Raise ActionParseError naming ``text`` when (speed, limit, unit) or (duration s, limit s)
    is beyond its limit; shared by every action language built on this grammar."""
    value, limit, unit = speed
    if value > limit + 1e-9:
        raise ActionParseError(f"{text!r}: speed {value} {unit} exceeds the limit {limit} {unit}")
    value, limit = duration
    if value > limit + 1e-9:
        raise ActionParseError(f"{text!r}: duration {value} s exceeds the limit {limit} s")


DEFAULT_LIMITS = SafetyLimits()


def format_action(action: Action) -> str:
    """The canonical string for ``action``; ``parse_action`` inverts it."""
    if action.verb == "stop":
        return "stop"
    speed = format_decimal(action.speed, SPEED_DECIMALS)
    duration = format_decimal(action.duration_s, DURATION_DECIMALS)
    return f"{action.verb}_{speed}_{duration}s"


def _diagnose(text: str) -> str:
    """Say what is wrong with a string that does not match the grammar."""
    if not text:
        return "empty output"
    for position, char in enumerate(text):
        if char.isspace():
            return f"whitespace {char!r} at position {position}"
        if not char.isascii():
            name = unicodedata.name(char, "unnamed")
            return f"non-ASCII character U+{ord(char):04X} ({name}) at position {position}"
    prefix = _ACTION_RE.match(text)
    if prefix:
        return f"trailing text {text[prefix.end() :]!r} after the action {prefix.group(0)!r}"
    return "does not match '<verb>_<speed>_<duration>s' or 'stop'"


def parse_action(text: str, limits: SafetyLimits = DEFAULT_LIMITS) -> Action:
    """Parse one canonical action string, rejecting anything else (see the module docstring)."""
    if not isinstance(text, str):
        raise ActionParseError(f"expected a string, got {type(text).__name__}")
    match = _ACTION_RE.fullmatch(text)
    shown = repr(text if len(text) <= 80 else text[:77] + "...")
    if match is None:
        raise ActionParseError(f"invalid action {shown}: {_diagnose(text)}")
    if text == "stop":
        return STOP
    verb, speed_text, duration_text = match.groups()
    if speed_text.endswith("0") and not speed_text.endswith(".0"):
        raise ActionParseError(
            f"invalid action {shown}: speed is not canonical; write {speed_text[:-1]!r}"
        )
    try:
        action = Action(verb, float(speed_text), float(duration_text))
    except ValueError as error:
        raise ActionParseError(
            f"invalid action {shown}: {error}; use 'stop' for no motion"
        ) from error
    return limits.check(action)


Plan = tuple[Action, ...]
"""A policy's answer: actions executed one after the other (``stop`` only last)."""


def format_plan(plan: Plan) -> str:
    """The canonical string for ``plan``; ``parse_plan`` inverts it."""
    check_plan(plan)
    return PLAN_SEPARATOR.join(format_action(action) for action in plan)


def check_max_actions(max_actions: int) -> int:
    """``max_actions`` unchanged if a plan may have that many actions, else ValueError."""
    if isinstance(max_actions, bool) or not isinstance(max_actions, int):
        raise ValueError(f"max_actions must be a whole number, got {max_actions!r}")
    if not 1 <= max_actions <= MAX_PLAN_ACTIONS:
        raise ValueError(
            f"a plan has 1 to {MAX_PLAN_ACTIONS} actions; got max_actions={max_actions}"
        )
    return max_actions


def check_plan(plan: Plan) -> Plan:
    """``plan`` unchanged if it has 1 to MAX_PLAN_ACTIONS actions and ``stop`` only last."""
    if not 1 <= len(plan) <= MAX_PLAN_ACTIONS:
        raise ActionParseError(f"a plan has 1 to {MAX_PLAN_ACTIONS} actions, not {len(plan)}")
    if any(action.verb == "stop" for action in plan[:-1]):
        raise ActionParseError("'stop' ends a plan: nothing may follow it")
    return plan


def parse_plan(text: str, limits: SafetyLimits = DEFAULT_LIMITS) -> Plan:
    """Parse a canonical plan (actions separated by single spaces), rejecting anything else.

    The error names the action that failed and its position in the plan."""
    if not isinstance(text, str):
        raise ActionParseError(f"expected a string, got {type(text).__name__}")
    parts = text.split(PLAN_SEPARATOR)
    if len(parts) > MAX_PLAN_ACTIONS:
        raise ActionParseError(
            f"invalid plan {text[:80]!r}: {len(parts)} actions, at most {MAX_PLAN_ACTIONS}"
        )
    plan = []
    for position, part in enumerate(parts, 1):
        try:
            plan.append(parse_action(part, limits))
        except ActionParseError as error:
            if len(parts) == 1:
                raise
            raise ActionParseError(f"action {position} of {len(parts)}: {error}") from error
    try:
        return check_plan(tuple(plan))
    except ActionParseError as error:
        raise ActionParseError(f"invalid plan {text[:80]!r}: {error}") from error


def mirrored_plan(plan: Plan) -> Plan:
    """``plan`` seen in a horizontally flipped image: each action mirrored."""
    return tuple(action.mirrored() for action in plan)


def grid_strings(maximum: float, decimals: int) -> list[str]:
    """Every canonical decimal string in (0, maximum] on the grammar's grid."""
    steps = math.floor(maximum * 10**decimals + 1e-6)
    return [format_decimal(k / 10**decimals, decimals) for k in range(1, steps + 1)]


def action_language(limits: SafetyLimits = DEFAULT_LIMITS) -> list[str]:
    """Every string ``parse_action`` accepts within ``limits`` (13 001 with the defaults).

    The language is finite, so a token-level decoder can hold all of it; see
    ``litevla.runtime.constrained``.
    """
    durations = grid_strings(limits.max_duration_s, DURATION_DECIMALS)
    strings = ["stop"]
    for verb in (*LINEAR_VERBS, *ANGULAR_VERBS):
        for speed in grid_strings(limits.max_speed(verb), SPEED_DECIMALS):
            strings += [f"{verb}_{speed}_{duration}s" for duration in durations]
    return strings


@dataclass(frozen=True)
class LabelThresholds:
    """How a continuous teleop command ``(v, omega)`` becomes a discrete dataset label.

    - ``stop`` when ``|v| < stop_linear_mps`` and ``|omega| < stop_angular_radps``;
    - otherwise a turn when rotation dominates, ``|omega| * turn_radius_m > |v|`` (the wheel
      travel of a turn at ``turn_radius_m`` exceeds the forward travel), its sign giving
      left (+) or right (-);
    - otherwise ``forward`` or ``backward`` by the sign of ``v``.

    The speed rounds to a multiple of ``speed_step`` (at least one step) and the duration to a
    multiple of ``duration_step_s`` within ``[duration_step_s, limits.max_duration_s]``.
    """

    stop_linear_mps: float = 0.02
    stop_angular_radps: float = 0.05
    turn_radius_m: float = 0.5
    speed_step: float = 0.05
    duration_step_s: float = 0.5


def _quantize(value: float, step: float, decimals: int) -> float:
    return round(max(step, round(value / step) * step), decimals)


def label_from_velocity(
    linear: float,
    angular: float,
    duration_s: float,
    *,
    thresholds: LabelThresholds = LabelThresholds(),
    limits: SafetyLimits = DEFAULT_LIMITS,
) -> Action:
    """The discrete label for a teleop command ``(linear m/s, angular rad/s)`` held ``duration_s``.

    Raises ValueError for non-finite input or a command beyond ``limits`` in either component:
    such a recording is reported as bad data rather than silently clipped. The limits apply to
    the command as recorded, before the speed is rounded to ``speed_step``, so 0.32 m/s with a
    0.3 m/s limit is rejected rather than labelled ``forward_0.3``.
    """
    for name, value in (
        ("linear", linear),
        ("angular", angular),
        ("duration_s", duration_s),
    ):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
    for value, limit, unit in (
        (linear, limits.max_linear_mps, "m/s"),
        (angular, limits.max_angular_radps, "rad/s"),
    ):
        if abs(value) > limit + 1e-9:
            raise ValueError(
                f"command (linear={linear} m/s, angular={angular} rad/s) is beyond the safety "
                f"limit {limit} {unit}; check the teleop units or raise SafetyLimits"
            )
    if abs(linear) < thresholds.stop_linear_mps and abs(angular) < thresholds.stop_angular_radps:
        return STOP
    if abs(angular) * thresholds.turn_radius_m > abs(linear):
        verb: Verb = "turn_left" if angular > 0 else "turn_right"
        raw_speed = abs(angular)
    else:
        verb = "forward" if linear > 0 else "backward"
        raw_speed = abs(linear)
    speed = _quantize(raw_speed, thresholds.speed_step, SPEED_DECIMALS)
    if speed > limits.max_speed(verb) + 1e-9:  # only when a limit is not a multiple of the step
        raise ValueError(
            f"command (linear={linear}, angular={angular}) rounds to {verb} at {speed}, beyond "
            f"the safety limit {limits.max_speed(verb)}; make the limit a multiple of speed_step"
        )
    duration = _quantize(duration_s, thresholds.duration_step_s, DURATION_DECIMALS)
    duration = min(
        duration,
        math.floor(limits.max_duration_s * 10**DURATION_DECIMALS) / 10**DURATION_DECIMALS,
    )
    return Action(verb, speed, duration)


def label_strings() -> list[str]:
    """Every action a dataset label can be with the default thresholds and limits: speeds in
    ``speed_step`` (0.05) steps, durations in ``duration_step_s`` (0.5 s) steps, and ``stop``."""
    actions = {"stop"}
    for verb, speed, duration in itertools.product(
        (*LINEAR_VERBS, *ANGULAR_VERBS),
        [k / 20 for k in range(1, 21)],
        [k / 2 for k in range(1, 11)],
    ):
        try:
            actions.add(format_action(parse_action(f"{verb}_{speed:g}_{duration:.1f}s")))
        except ActionParseError:
            continue
    return sorted(actions)
