"""Three synthetic scenes and the action a tiny policy learns for each (see ``tiny_policy``),
and the one way tests train a tiny policy from scratch."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the tests import torch-side modules only where they train
    from litevla.runtime import PolicyConfig
    from litevla.training.config import OptimConfig
    from litevla.training.data import Sample

SCENES = {
    "red": ((200, 40, 40), "turn_left_0.5_1.0s"),
    "green": ((40, 200, 40), "forward_0.2_3.0s"),
    "blue": ((40, 40, 200), "stop"),
}


def scene(name: str, seed: int = 0) -> np.ndarray:
    """A noisy frame of one colour; the policy learned one action per colour."""
    noise = np.random.default_rng(seed).integers(-25, 25, (224, 224, 3))
    return np.clip(np.array(SCENES[name][0]) + noise, 0, 255).astype(np.uint8)


def train_tiny_policy(root: Path, samples: list[Sample], optim: OptimConfig, desc: str) -> Path:
    """Train a fresh tiny SmolVLM on ``samples`` (no flips); return its merged folder."""
    import torch

    from litevla.model.loading import load_model
    from litevla.training.tiny_base import init_tiny
    from litevla.training.train import fit

    torch.manual_seed(0)
    model, processor = load_model(init_tiny(root / "base"))
    fit(model, processor, samples, optim, seed=0, flip_prob=0.0, desc=desc, evaluate=lambda e: {})
    model.eval()
    model.save_pretrained(root / "merged")
    processor.save_pretrained(root / "merged")
    return root / "merged"


def rambling_base(root: Path) -> Path:
    """An untrained tiny model that answers plans on noise frames: its word embeddings at
    transformers' 0.02 (the tiny base's 1.0 makes it stop after one action)."""
    from litevla.training.tiny_base import init_tiny

    return init_tiny(root, word_embedding_std=0.02)


def assert_max_actions_hold(config: PolicyConfig) -> None:
    """On a noise frame where the untrained policy of ``config`` answers a plan, it answers
    the plan's first action alone with ``max_actions=1``."""
    from dataclasses import replace

    from litevla.model.prompt import DEFAULT_INSTRUCTION
    from litevla.runtime import load_policy

    rambling, one = load_policy(config), load_policy(replace(config, max_actions=1))
    for seed in range(16):
        frame = np.random.default_rng(seed).integers(0, 256, (64, 64, 3), np.uint8)
        plan = rambling.predict(frame, DEFAULT_INSTRUCTION).plan
        if len(plan) > 1:
            assert one.predict(frame, DEFAULT_INSTRUCTION).plan == plan[:1]
            return
    raise AssertionError("the untrained model never went on past one action")
