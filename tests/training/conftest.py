"""A small prepared simulated dataset and a random tiny base, shared by the training tests."""

import pytest

from litevla.data.prepare import prepare_dataset
from litevla.sim.record import RecordConfig, record_dataset
from litevla.training.tiny_base import init_tiny


@pytest.fixture(scope="session")
def sim_dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("sim_dataset")
    record_dataset(root, episodes=3, seed=0, config=RecordConfig(show_progress=False))
    prepare_dataset(root)
    return root


@pytest.fixture(scope="session")
def tiny_base(tmp_path_factory):
    return init_tiny(tmp_path_factory.mktemp("tiny_base"))
