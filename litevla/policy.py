"""The one policy interface every backend implements: camera frame + instruction -> plan.

A backend returns the raw text it generated; :func:`prediction_from_text` is the single place
where model text becomes a :data:`~litevla.actions.Plan` of actions. Text that does not parse
becomes ``stop`` with ``parsed=False``, so it is counted and never executed as motion.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from litevla.actions import STOP, ActionParseError, Plan, SafetyLimits, parse_plan


@dataclass(frozen=True)
class Prediction:
    """One policy query: the plan to execute, the text behind it and where the time went."""

    plan: Plan
    """The actions to execute one after the other (one, for a single-action policy)."""
    text: str
    parsed: bool
    """False when ``text`` was not a valid plan; ``plan`` is then ``(stop,)``."""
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
        plan = parse_plan(text) if limits is None else parse_plan(text, limits)
    except ActionParseError as error:
        return Prediction((STOP,), text, parsed=False, error=str(error), latency_s=latency_s)
    return Prediction(plan, text, parsed=True, latency_s=latency_s)


class Policy(Protocol):
    """Anything that maps an RGB frame (HxWx3 uint8) and an instruction to a Prediction."""

    def predict(self, image: np.ndarray, instruction: str) -> Prediction: ...
