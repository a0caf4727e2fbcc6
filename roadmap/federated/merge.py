"""Weighted merging of adapters (FedAvg) and rollback when the merge does worse locally.

FedAvg here averages the A and B matrices separately, weighted by training samples, as it
would any weights. That is not the average of the deltas themselves (``mean(B) @ mean(A)``
differs from ``mean(B @ A)``); it is close when adapters start from one initialisation and
drift little, and the local validation gate catches the rounds where it is not.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from roadmap.federated.gossip import AdapterDelta

Tensors = Mapping[str, np.ndarray]


def fedavg(deltas: Sequence[AdapterDelta]) -> dict[str, np.ndarray]:
    """The sample-weighted mean of each adapter tensor over ``deltas``."""
    if not deltas:
        raise ValueError("fedavg needs at least one delta")
    first = deltas[0]
    for delta in deltas[1:]:
        if delta.base != first.base:
            raise ValueError(
                f"{delta.origin!r} adapts base {delta.base[:12]}, {first.origin!r} base "
                f"{first.base[:12]}; adapters of different base models cannot be merged"
            )
        if set(delta.tensors) != set(first.tensors):
            differing = sorted(set(delta.tensors) ^ set(first.tensors))
            raise ValueError(
                f"{delta.origin!r} and {first.origin!r} adapt different modules: {differing[:3]}"
            )
        for key, value in delta.tensors.items():
            if value.shape != first.tensors[key].shape:
                raise ValueError(
                    f"{key} is {value.shape} in {delta.origin!r} but "
                    f"{first.tensors[key].shape} in {first.origin!r}; LoRA ranks must match"
                )
    total = sum(delta.num_samples for delta in deltas)
    return {
        key: (
            sum(delta.num_samples * delta.tensors[key].astype(np.float64) for delta in deltas)
            / total
        ).astype(np.float32)
        for key in first.tensors
    }


@dataclass(frozen=True)
class MergeDecision:
    """Whether the merged adapter was kept, and the validation scores behind the call."""

    accepted: bool
    local_score: float
    merged_score: float


def merge_or_rollback(
    current: Tensors,
    merged: Tensors,
    load: Callable[[Tensors], None],
    score: Callable[[], float],
    tolerance: float = 0.0,
) -> MergeDecision:
    """Try ``merged``; keep it unless it scores worse than ``current`` by more than
    ``tolerance`` on the robot's own validation set, else load ``current`` back.

    ``current`` is the adapter loaded now; ``score`` evaluates whatever is loaded (higher is
    better) on data that never leaves the robot.
    """
    local_score = score()
    load(merged)
    merged_score = score()
    if merged_score + tolerance < local_score:
        load(current)
        return MergeDecision(False, local_score, merged_score)
    return MergeDecision(True, local_score, merged_score)
