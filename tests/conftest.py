"""Fixtures shared across test packages (a tiny policy overfit to three synthetic scenes), and
the ``slow`` and ``ros`` markers, set by what a test needs rather than where it lives:
``pytest -m "not slow and not ros"`` is the quick pass, ``pytest`` (``make test``) runs
everything.
"""

import ast
import functools
import itertools
import os
from pathlib import Path
from typing import IO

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
ROS_FIXTURES = {"ros", "ros_context"}
"""Fixtures that start ROS 2 processes on loopback."""
ROS_PACKAGES = {
    "rclpy",
    "geometry_msgs",
    "std_msgs",
    "sensor_msgs",
    "nav_msgs",
    "rosgraph_msgs",
    "builtin_interfaces",
    "catkin_pkg",
}
"""Packages that come only with a ROS 2 install (the PyPI wheels here)."""


@functools.cache
def imports_ros(module: Path) -> bool:
    """Whether the test module imports a ROS 2 package anywhere (at the top or in a test)."""
    for node in ast.walk(ast.parse(module.read_text())):
        names = (
            [alias.name for alias in node.names]
            if isinstance(node, ast.Import)
            else [node.module or ""]
            if isinstance(node, ast.ImportFrom) and node.level == 0
            else []
        )
        if any(name.split(".")[0] in ROS_PACKAGES for name in names):
            return True
    return False


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """``ros`` (and ``slow``) for a test that starts ROS 2 or imports it, ``slow`` for one that
    uses a slow fixture; rclpy-free tests of the ROS nodes' parts run in the quick pass."""
    for item in items:
        fixtures = set(getattr(item, "fixturenames", ()))
        if ROS_FIXTURES & fixtures or imports_ros(Path(item.path)):
            item.add_marker(pytest.mark.ros)
            item.add_marker(pytest.mark.slow)
        if SLOW_FIXTURES.keys() & fixtures:
            item.add_marker(pytest.mark.slow)


DOMAINS = (100 + n % 133 for n in itertools.count(os.getpid()))
"""Candidate ROS_DOMAIN_IDs (Fast DDS allows 0-232 on Linux), one per test, offset by pid."""


def claim_domain() -> tuple[int, IO[str]]:
    """The next domain no other test process on this host holds, and the lock that holds it.

    Two test runs side by side (several sessions share a host) otherwise hear each other's
    nodes: a listener then counts another run's commands or timing messages."""
    import fcntl

    for domain in DOMAINS:
        lock = open(f"/tmp/litevla-ros-domain-{domain}.lock", "w")  # noqa: SIM115
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        return domain, lock
    raise AssertionError("unreachable: DOMAINS is endless")


def claim_loopback_domain(monkeypatch: pytest.MonkeyPatch) -> tuple[int, IO[str]]:
    """:func:`claim_domain`, with this process's environment put on loopback in it (before
    rclpy.init reads it)."""
    from litevla.ros import OFF_LOOPBACK_VARIABLES, loopback_environment

    domain, lock = claim_domain()
    for name in OFF_LOOPBACK_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    for name, value in loopback_environment(domain, {}).items():
        monkeypatch.setenv(name, value)
    return domain, lock


@pytest.fixture
def ros_context(monkeypatch):
    """An rclpy context of this process on loopback, in a domain no other test holds."""
    import rclpy

    domain, lock = claim_loopback_domain(monkeypatch)
    context = rclpy.Context()
    try:
        rclpy.init(context=context, domain_id=domain)
        yield context
    finally:
        context.try_shutdown()
        lock.close()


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
