"""Fixtures shared across test packages: a tiny policy overfit to three synthetic scenes."""

import pytest
from PIL import Image

from litevla.model.prompt import action_question
from litevla.training.config import OptimConfig
from litevla.training.data import Sample

from .overfit import INSTRUCTION, SCENES, scene, train_tiny_policy


@pytest.fixture(scope="session")
def tiny_policy(tmp_path_factory):
    """Merged checkpoint folder of the overfit policy."""
    root = tmp_path_factory.mktemp("tiny_policy")
    samples = []
    for name, (_, action) in SCENES.items():
        for seed in range(4):
            path = root / f"{name}_{seed}.png"
            Image.fromarray(scene(name, seed)).save(path)
            samples.append(Sample(path, action_question(INSTRUCTION), action, False))
    optim = OptimConfig(epochs=60, batch_size=12, lr=1e-3, warmup_steps=5)
    return train_tiny_policy(root, samples, optim, "overfit tiny policy")


@pytest.fixture(scope="session")
def smolvlm_smollm2(tmp_path_factory):
    """SmolVLM-256M with the released SmolLM2 language model and a random vision tower."""
    from litevla.model.smolvlm import init_smolvlm_256m_smollm2

    return init_smolvlm_256m_smollm2(tmp_path_factory.mktemp("smolvlm_smollm2") / "model")
