"""Fixtures shared across test packages (a tiny policy overfit to three synthetic scenes), and
the ``slow`` and ``ros`` markers: ``pytest -m "not slow and not ros"`` is the quick pass,
``pytest`` (``make test``) runs everything.
"""

from pathlib import Path

import pytest
from PIL import Image

from litevla.model.prompt import DEFAULT_INSTRUCTION, action_question

from .overfit import SCENES, scene, train_tiny_policy

TESTS = Path(__file__).resolve().parent
SLOW_FIXTURES = {
    "tiny_policy": "trains a tiny policy",
    "sim_dataset": "records and prepares simulated episodes",
    "exports": "exports GGUF models with llama.cpp's converter",
    "drives": "drives thirty simulated episodes",
}
"""A test that uses one of these session or module fixtures is ``slow``."""
ROS_TESTS = ("ros/", "roadmap/test_multi_agent_ros.py")
"""Tests (under ``tests/``) that start ROS 2 processes: ``ros``, and ``slow`` too."""


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark ``slow`` and ``ros`` by fixture and by path, so no test module needs to repeat it."""
    for item in items:
        path = Path(item.path).resolve().relative_to(TESTS).as_posix()
        if path.startswith(ROS_TESTS):
            item.add_marker(pytest.mark.ros)
            item.add_marker(pytest.mark.slow)
        if SLOW_FIXTURES.keys() & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def tiny_policy(tmp_path_factory):
    """Merged checkpoint folder of the overfit policy (imports torch: the ROS tests also run in
    the torch-free Jazzy venv, where only the tests that use this fixture need it)."""
    from litevla.training.config import OptimConfig
    from litevla.training.data import Sample

    root = tmp_path_factory.mktemp("tiny_policy")
    samples = []
    for name, (_, action) in SCENES.items():
        for seed in range(4):
            path = root / f"{name}_{seed}.png"
            Image.fromarray(scene(name, seed)).save(path)
            samples.append(Sample(path, action_question(DEFAULT_INSTRUCTION), action, False))
    optim = OptimConfig(epochs=60, batch_size=12, lr=1e-3, warmup_steps=5)
    return train_tiny_policy(root, samples, optim, "overfit tiny policy")


@pytest.fixture(scope="session")
def smolvlm_smollm2(tmp_path_factory):
    """SmolVLM-256M with the released SmolLM2 language model and a random vision tower."""
    from litevla.model.smolvlm import init_smolvlm_256m_smollm2

    return init_smolvlm_256m_smollm2(tmp_path_factory.mktemp("smolvlm_smollm2") / "model")
