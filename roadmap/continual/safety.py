"""Safety while learning: a shield that vetoes actions, and what a safe-PPO learner provides.

The shield sits between whatever proposes an action (the VLA, a learner exploring) and the
base. It knows nothing about learning; it only asks whether the commanded travel fits in the
measured free space, and replaces an action that does not with ``stop`` (the ground
language's rule: rejected, never clamped). Because it runs on every step, exploration can
try anything and the robot still does not drive into walls; each veto is also a lesson, which
`shielded_experience` stores in the replay buffer.

`SafePolicyLearner` is the interface a constrained RL learner (PPO-Lagrangian) implements;
only its multiplier update and advantage are implemented here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from litevla.actions import STOP, Action, format_action
from roadmap.continual.replay import Experience


@dataclass(frozen=True)
class Clearance:
    """Free distance (m) from the chassis rim to the nearest obstacle ahead and behind."""

    front_m: float
    rear_m: float


@dataclass(frozen=True)
class Verdict:
    """What the shield lets through, and what it replaced."""

    action: Action
    vetoed: Action | None = None
    reason: str = ""


class SafetyShield(Protocol):
    def filter(self, proposal: Action, clearance: Clearance) -> Verdict: ...


@dataclass(frozen=True)
class ClearanceShield:
    """Vetoes a straight move whose full travel (speed x duration) would not leave
    ``margin_m`` of free space. Turns in place pass: the base is round."""

    margin_m: float = 0.05

    def filter(self, proposal: Action, clearance: Clearance) -> Verdict:
        free = {"forward": clearance.front_m, "backward": clearance.rear_m}.get(proposal.verb)
        if free is None:
            return Verdict(proposal)
        travel = proposal.speed * proposal.duration_s
        if travel + self.margin_m <= free:
            return Verdict(proposal)
        return Verdict(
            STOP,
            vetoed=proposal,
            reason=f"{format_action(proposal)} travels {travel:.2f} m with {free:.2f} m free "
            f"({self.margin_m} m margin)",
        )


def shielded_experience(
    observation: np.ndarray, verdict: Verdict, vocabulary: tuple[Action, ...], reward: float = 1.0
) -> Experience:
    """The step as the shield let it happen, for the replay buffer.

    Learning to propose what the shield executes makes vetoes rarer as the policy learns: each
    veto is stored as "here, ``stop``". ``vocabulary`` is the policy head's action list.
    """
    if verdict.action not in vocabulary:
        raise ValueError(
            f"{format_action(verdict.action)} is not in the policy's action vocabulary "
            f"{[format_action(a) for a in vocabulary]}; add it (the shield's stop included)"
        )
    return Experience(observation, vocabulary.index(verdict.action), reward)


class SafePolicyLearner(Protocol):
    """What an on-device safe-PPO learner implements; the shield still filters its actions."""

    def act(self, observation: np.ndarray) -> tuple[int, float]:
        """An action index and its log-probability under the current policy."""
        ...

    def record(
        self,
        observation: np.ndarray,
        action: int,
        log_prob: float,
        reward: float,
        cost: float,
        done: bool,
    ) -> None:
        """One step; ``cost`` is 1 when the shield vetoed or a bumper fired, else 0."""
        ...

    def update(self) -> dict[str, float]:
        """A PPO-Lagrangian update from the recorded steps; its losses and multiplier."""
        ...


class LagrangeMultiplier:
    """The multiplier of the constraint ``E[cost] <= cost_limit`` (projected gradient ascent).

    It grows while the policy breaks the constraint and decays to 0 once it keeps it, so the
    penalty on cost is only as strong as it needs to be.
    """

    def __init__(self, cost_limit: float, lr: float = 0.05) -> None:
        self.cost_limit = cost_limit
        self.lr = lr
        self.value = 0.0

    def update(self, mean_cost: float) -> float:
        self.value = max(0.0, self.value + self.lr * (mean_cost - self.cost_limit))
        return self.value


def lagrangian_advantage(
    reward_advantage: np.ndarray, cost_advantage: np.ndarray, multiplier: float
) -> np.ndarray:
    """PPO-Lagrangian's advantage, ``(A_r - lambda A_c) / (1 + lambda)``, kept on one scale."""
    return (reward_advantage - multiplier * cost_advantage) / (1.0 + multiplier)
