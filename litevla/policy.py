"""The one policy interface every backend implements: camera frame + instruction -> action.

A backend returns the raw text it generated; :func:`prediction_from_text` is the single place
where model text becomes an :class:`~litevla.actions.Action`. Text that does not parse becomes
``stop`` with ``parsed=False``, so it is counted and never executed as motion.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from litevla.actions import STOP, Action, ActionParseError, SafetyLimits, parse_action


@dataclass(frozen=True)
class Prediction:
    """One policy query: the action to execute, the text behind it and where the time went."""

    action: Action
    text: str
    parsed: bool
    """False when ``text`` was not a valid action; ``action`` is then ``stop``."""
    error: str = ""
    """Why ``text`` did not parse (empty when it did)."""
    latency_s: dict[str, float] = field(default_factory=dict)
    """Seconds per phase as the backend measures them (e.g. preprocess, vision, prefill,
    decode) plus ``total``."""


def prediction_from_text(
    text: str, latency_s: dict[str, float], limits: SafetyLimits | None = None
) -> Prediction:
    """Parse a backend's output; anything invalid becomes a counted ``stop``."""
    try:
        action = parse_action(text) if limits is None else parse_action(text, limits)
    except ActionParseError as error:
        return Prediction(STOP, text, parsed=False, error=str(error), latency_s=latency_s)
    return Prediction(action, text, parsed=True, latency_s=latency_s)


class Policy(Protocol):
    """Anything that maps an RGB frame (HxWx3 uint8) and an instruction to a Prediction."""

    def predict(self, image: np.ndarray, instruction: str) -> Prediction: ...
