"""Online LoRA updates from the replay buffer: only the adapters learn, the base stays frozen.

Keeping the base frozen is what makes learning on a deployed robot reversible: the adapter is
a few hundred kilobytes that can be saved, compared, shared (phase 6) or thrown away, and the
base model the robot shipped with is always one ``disable_adapter`` away. The update is
reward-weighted behaviour cloning on replayed steps; a safe-PPO learner would replace the loss
(``roadmap.continual.safety.SafePolicyLearner``), not the adapter plumbing.
"""

from __future__ import annotations

import torch
from torch import nn

from roadmap.continual.replay import ReplayBuffer


def check_adapters_only(model: nn.Module) -> None:
    """Raise unless the trainable parameters are LoRA adapters and nothing else."""
    trainable = [name for name, p in model.named_parameters() if p.requires_grad]
    if not trainable:
        raise ValueError("nothing is trainable; wrap the model with peft.get_peft_model first")
    stray = [name for name in trainable if "lora_" not in name]
    if stray:
        raise ValueError(
            f"online updates may only change LoRA adapters, but {stray[:3]} are trainable; "
            "freeze the base model (peft.get_peft_model does)"
        )


def online_lora_update(
    model: nn.Module,
    optimizer: torch.optim.Optimizer,
    buffer: ReplayBuffer,
    steps: int,
    batch_size: int,
) -> float:
    """``steps`` optimiser steps on replayed experience; returns the mean loss.

    ``model`` maps (B, D) float32 observations to (B, actions) logits. The loss is the
    cross-entropy of the replayed action, weighted by the step's reward (clipped at 0).
    """
    check_adapters_only(model)
    model.train()
    losses = []
    for _ in range(steps):
        batch = buffer.sample(batch_size)
        logits = model(torch.from_numpy(batch.observations))
        per_step = nn.functional.cross_entropy(
            logits, torch.from_numpy(batch.actions), reduction="none"
        )
        weights = torch.from_numpy(batch.rewards).clamp(min=0.0)
        loss = (weights * per_step).sum() / weights.sum().clamp(min=1e-8)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    model.eval()
    return sum(losses) / len(losses)
