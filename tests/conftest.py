"""Fixtures shared across test packages: a tiny policy overfit to three synthetic scenes."""

import pytest
import torch
from PIL import Image

from litevla.model.build import init_tiny
from litevla.model.loading import load_model
from litevla.model.prompt import action_question
from litevla.training.config import OptimConfig
from litevla.training.data import Sample
from litevla.training.train import fit

from .overfit import INSTRUCTION, SCENES, scene


@pytest.fixture(scope="session")
def tiny_policy(tmp_path_factory):
    """Merged checkpoint folder of the overfit policy."""
    root = tmp_path_factory.mktemp("tiny_policy")
    torch.manual_seed(0)
    model, processor = load_model(init_tiny(root / "base"))
    samples = []
    for name, (_, action) in SCENES.items():
        for seed in range(4):
            path = root / f"{name}_{seed}.png"
            Image.fromarray(scene(name, seed)).save(path)
            samples.append(Sample(path, action_question(INSTRUCTION), action, False))
    fit(
        model,
        processor,
        samples,
        OptimConfig(epochs=60, batch_size=12, lr=1e-3, warmup_steps=5),
        seed=0,
        flip_prob=0.0,
        desc="overfit tiny policy",
        evaluate=lambda epoch: {},
    )
    model.eval()
    model.save_pretrained(root / "merged")
    processor.save_pretrained(root / "merged")
    return root / "merged"
