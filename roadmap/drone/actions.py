"""The drone action language: the ground grammar of ``litevla.actions``, lifted to 3-D.

::

    action    := "hover" | verb "_" speed "_" duration "s"
    verb      := "forward" | "backward" | "left" | "right" | "ascend" | "descend"
               | "yaw_left" | "yaw_right"
    speed     := decimal with 1 or 2 fractional digits, > 0 (m/s, or rad/s for yaw)
    duration  := decimal with exactly 1 fractional digit, > 0 (seconds)

Examples: ``ascend_0.5_2.0s``, ``yaw_left_0.3_1.5s``, ``left_0.25_1.0s``, ``hover``.

Velocities are in the body frame, REP 103 (x forward, y left, z up, yaw counter-clockwise
positive): ``forward``/``backward`` set ``linear.x``, ``left``/``right`` ``linear.y``,
``ascend``/``descend`` ``linear.z``, ``yaw_left``/``yaw_right`` ``angular.z``. Roll and pitch
rates are always 0: tilting is the attitude controller's business, not the language's.

``hover`` is the drone's ``stop``: zero velocity until the next action, not motors off (a
velocity loop without position hold, so wind makes it creep). The canonical form, decimals
and the out-of-range policy are the ground language's: values beyond :class:`DroneLimits`
are rejected, never clamped, and any :class:`~litevla.actions.ActionParseError` means the
caller commands ``hover``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Literal, get_args

from litevla.actions import (
    DURATION_DECIMALS,
    NUMBER_PATTERN,
    SPEED_DECIMALS,
    ActionParseError,
    check_within,
    format_decimal,
    grid_strings,
    on_grammar_grid,
)

DroneVerb = Literal[
    "forward", "backward", "left", "right", "ascend", "descend", "yaw_left", "yaw_right", "hover"
]
DRONE_VERBS: tuple[DroneVerb, ...] = get_args(DroneVerb)
VERTICAL_VERBS: tuple[DroneVerb, ...] = ("ascend", "descend")
YAW_VERBS: tuple[DroneVerb, ...] = ("yaw_left", "yaw_right")

_AXIS_SIGN: dict[DroneVerb, tuple[int, float]] = {
    "forward": (0, 1.0),
    "backward": (0, -1.0),
    "left": (1, 1.0),
    "right": (1, -1.0),
    "ascend": (2, 1.0),
    "descend": (2, -1.0),
    "yaw_left": (5, 1.0),
    "yaw_right": (5, -1.0),
}
"""Which of the twist's six components (linear x, y, z, angular x, y, z) a verb drives."""

_MOVING = "|".join(_AXIS_SIGN)
_DRONE_RE = re.compile(
    rf"hover|({_MOVING})_({NUMBER_PATTERN}{{1,{SPEED_DECIMALS}}})_({NUMBER_PATTERN}{{{DURATION_DECIMALS}}})s",
    re.ASCII,
)


@dataclass(frozen=True)
class Twist6:
    """A 6-DoF velocity in the body frame: linear (m/s) and angular (rad/s) x, y, z."""

    linear: tuple[float, float, float]
    angular: tuple[float, float, float]


@dataclass(frozen=True)
class DroneAction:
    """One aerial command: a verb, a speed (m/s or rad/s, >= 0) and a duration (s)."""

    verb: DroneVerb
    speed: float = 0.0
    duration_s: float = 0.0

    def __post_init__(self) -> None:
        if self.verb not in DRONE_VERBS:
            raise ValueError(f"unknown verb {self.verb!r}; expected one of {DRONE_VERBS}")
        if self.verb == "hover":
            if self.speed != 0.0 or self.duration_s != 0.0:
                raise ValueError("'hover' is bare: speed and duration_s must be 0")
            return
        speed, duration_s = on_grammar_grid(self.speed, self.duration_s)
        object.__setattr__(self, "speed", speed)
        object.__setattr__(self, "duration_s", duration_s)

    def twist(self) -> Twist6:
        """The body-frame velocity this action holds for its duration."""
        c = [0.0] * 6
        if self.verb != "hover":
            axis, sign = _AXIS_SIGN[self.verb]
            c[axis] = sign * self.speed
        return Twist6(linear=(c[0], c[1], c[2]), angular=(c[3], c[4], c[5]))


HOVER = DroneAction("hover")


@dataclass(frozen=True)
class DroneLimits:
    """Largest commands the drone may execute; beyond them an action is rejected.

    Defaults suit a small indoor multirotor flown near people.
    """

    max_horizontal_mps: float = 1.0
    max_vertical_mps: float = 0.5
    max_yaw_radps: float = 1.0
    max_duration_s: float = 5.0

    def __post_init__(self) -> None:
        for name in ("max_horizontal_mps", "max_vertical_mps", "max_yaw_radps", "max_duration_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"DroneLimits.{name} must be a finite number > 0, got {value!r}")

    def max_speed(self, verb: DroneVerb) -> float:
        """The speed limit that applies to ``verb`` (m/s or rad/s)."""
        if verb in VERTICAL_VERBS:
            return self.max_vertical_mps
        return self.max_yaw_radps if verb in YAW_VERBS else self.max_horizontal_mps

    def check(self, action: DroneAction) -> DroneAction:
        """Return ``action`` unchanged if it is within the limits, else raise ActionParseError."""
        if action.verb == "hover":
            return action
        unit = "rad/s" if action.verb in YAW_VERBS else "m/s"
        check_within(
            format_drone_action(action),
            (action.speed, self.max_speed(action.verb), unit),
            (action.duration_s, self.max_duration_s),
        )
        return action


DEFAULT_DRONE_LIMITS = DroneLimits()


def format_drone_action(action: DroneAction) -> str:
    """The canonical string for ``action``; ``parse_drone_action`` inverts it."""
    if action.verb == "hover":
        return "hover"
    speed = format_decimal(action.speed, SPEED_DECIMALS)
    duration = format_decimal(action.duration_s, DURATION_DECIMALS)
    return f"{action.verb}_{speed}_{duration}s"


def parse_drone_action(text: str, limits: DroneLimits = DEFAULT_DRONE_LIMITS) -> DroneAction:
    """Parse one canonical drone action string, rejecting anything else."""
    if not isinstance(text, str):
        raise ActionParseError(f"expected a string, got {type(text).__name__}")
    shown = repr(text if len(text) <= 80 else text[:77] + "...")
    match = _DRONE_RE.fullmatch(text)
    if match is None:
        raise ActionParseError(
            f"invalid drone action {shown}: does not match '<verb>_<speed>_<duration>s' or "
            f"'hover' (verbs: {', '.join(DRONE_VERBS[:-1])})"
        )
    if text == "hover":
        return HOVER
    verb, speed_text, duration_text = match.groups()
    if speed_text.endswith("0") and not speed_text.endswith(".0"):
        raise ActionParseError(
            f"invalid drone action {shown}: speed is not canonical; write {speed_text[:-1]!r}"
        )
    try:
        action = DroneAction(verb, float(speed_text), float(duration_text))
    except ValueError as error:
        raise ActionParseError(
            f"invalid drone action {shown}: {error}; use 'hover' for no motion"
        ) from error
    return limits.check(action)


def drone_action_language(limits: DroneLimits = DEFAULT_DRONE_LIMITS) -> list[str]:
    """Every string ``parse_drone_action`` accepts within ``limits``.

    Finite like the ground language, so ``litevla.runtime.constrained.TokenTrie`` can hold it
    for constrained decoding.
    """
    durations = grid_strings(limits.max_duration_s, DURATION_DECIMALS)
    strings = ["hover"]
    for verb in _AXIS_SIGN:
        for speed in grid_strings(limits.max_speed(verb), SPEED_DECIMALS):
            strings += [f"{verb}_{speed}_{duration}s" for duration in durations]
    return strings
