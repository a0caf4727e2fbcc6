"""Loading names the missing weights and how to get them; nothing falls back silently."""

import os
import subprocess
import sys

import pytest

from litevla.model.loading import ModelNotAvailableError, load_model


def test_missing_local_folder_says_how_to_get_weights(tmp_path):
    with pytest.raises(ModelNotAvailableError, match="neither a model folder nor a hub id"):
        load_model(tmp_path / "no-such-model")


def test_unreachable_hub_id_fails_loudly_with_the_download_command():
    code = (
        "from litevla.model.loading import load_model\n"
        "try:\n    load_model('HuggingFaceTB/SmolVLM-256M-Instruct')\n"
        "except OSError as error:\n    print(type(error).__name__, error)\n"
    )
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert result.stdout.startswith("ModelNotAvailableError"), result.stdout + result.stderr
    assert "hf download HuggingFaceTB/SmolVLM-256M-Instruct" in result.stdout


def test_read_tensors_gives_what_safetensors_loads_one_tensor_at_a_time(tiny_policy):
    import torch
    from safetensors.torch import load_file

    from litevla.model.loading import read_tensors

    expected = load_file(tiny_policy / "model.safetensors")
    found = dict(read_tensors(tiny_policy))
    assert sorted(found) == sorted(expected)
    for name, tensor in expected.items():
        assert found[name].dtype == tensor.dtype and torch.equal(found[name], tensor), name
    without_tower = dict(read_tensors(tiny_policy, without="model.vision_model"))
    kept = [name for name in expected if not name.startswith("model.vision_model.")]
    assert sorted(without_tower) == sorted(kept) and len(kept) < len(expected)
