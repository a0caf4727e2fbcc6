"""On-device experience replay: fixed memory, and old experience is not crowded out.

A robot on a Raspberry Pi cannot keep every step it lives through. The buffer preallocates
``capacity`` slots and fills them by reservoir sampling: after ``n`` additions each one is
held with probability ``capacity / n``, so the buffer stays a uniform sample of the whole
deployment, yesterday's rooms included. A first-in-first-out buffer would hold only the last
few minutes, and updates from it would forget the rest (catastrophic forgetting).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Experience:
    """One step to learn from: what the policy saw, the action index taken, its reward."""

    observation: np.ndarray
    """Policy input features (float32), e.g. the backbone's pooled image embedding."""
    action: int
    """Index into the policy head's action vocabulary."""
    reward: float
    """Weight (>= 0) of this step in the reward-weighted update of `roadmap.continual.lora`."""


@dataclass(frozen=True)
class Batch:
    observations: np.ndarray
    """(B, D) float32."""
    actions: np.ndarray
    """(B,) int64."""
    rewards: np.ndarray
    """(B,) float32."""


class ReplayBuffer:
    """A reservoir of at most ``capacity`` experiences in preallocated arrays."""

    def __init__(self, capacity: int, observation_size: int, seed: int = 0) -> None:
        if capacity < 1 or observation_size < 1:
            raise ValueError("capacity and observation_size must be >= 1")
        self.capacity = capacity
        self.observations = np.zeros((capacity, observation_size), dtype=np.float32)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.seen = 0
        """Experiences ever added; ``len(self)`` is how many are held."""
        self._rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return min(self.seen, self.capacity)

    @property
    def nbytes(self) -> int:
        """Memory held by the buffer (bytes); fixed at construction."""
        return self.observations.nbytes + self.actions.nbytes + self.rewards.nbytes

    def add(self, experience: Experience) -> None:
        if experience.observation.shape != self.observations.shape[1:]:
            raise ValueError(
                f"observation of shape {experience.observation.shape}, but the buffer holds "
                f"{self.observations.shape[1:]}"
            )
        slot = self.seen if self.seen < self.capacity else int(self._rng.integers(self.seen + 1))
        self.seen += 1
        if slot < self.capacity:
            self.observations[slot] = experience.observation
            self.actions[slot] = experience.action
            self.rewards[slot] = experience.reward

    def sample(self, batch_size: int) -> Batch:
        """``batch_size`` held experiences, drawn uniformly with replacement."""
        if len(self) == 0:
            raise ValueError("the replay buffer is empty; add experience before sampling")
        rows = self._rng.integers(len(self), size=batch_size)
        return Batch(self.observations[rows], self.actions[rows], self.rewards[rows])
