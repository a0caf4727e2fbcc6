"""Shipped checkpoints: taken by short name, and refused by name when one byte changed."""

import json
from pathlib import Path

import pytest

from litevla.runtime.config import PolicyConfig, resolve
from litevla.shipped import (
    MANIFEST,
    SHIPPED,
    ShippedCheckpointError,
    checkpoint_path,
    folder_sha256,
    read_manifest,
    ship,
    verify,
)


@pytest.fixture
def shipped(tmp_path: Path, monkeypatch) -> Path:
    """A checkout with one shipped checkpoint, ``tiny``, made from a fake training run."""
    monkeypatch.chdir(tmp_path)
    merged = tmp_path / "runs/train/tiny/merged"
    merged.mkdir(parents=True)
    (merged / "config.json").write_text("{}")
    (merged / "model.safetensors").write_bytes(bytes(range(256)))
    metadata = {
        "config": {"out": "runs/train/tiny"},
        "dataset_samples_sha256": "ab" * 32,
        "git_revision": "c0ffee",
        "torch_threads": 2,
        "train_seconds": 90.0,
    }
    (merged.parent / "metadata.json").write_text(json.dumps(metadata))
    ship("tiny", merged, "make train")
    return SHIPPED / "tiny"


def test_the_manifest_records_hashes_size_provenance_and_the_rebuild_command(shipped):
    entry = read_manifest()["tiny"]
    assert entry["sha256"] == folder_sha256(shipped)
    assert entry["size_bytes"] == 258 and set(entry["files"]) == {
        "config.json",
        "model.safetensors",
    }
    assert (entry["commit"], entry["torch_threads"], entry["train_minutes"]) == ("c0ffee", 2, 1.5)
    assert entry["rebuild"] == "make train" and entry["dataset_samples_sha256"] == "ab" * 32


def test_an_export_of_a_shipped_checkpoint_takes_its_training_facts(shipped, tmp_path):
    export = tmp_path / "runs/edge/tiny_q8_0"
    export.mkdir(parents=True)
    (export / "model.gguf").write_bytes(b"gguf")
    (export / "export.json").write_text(json.dumps({"quant": "Q8_0", "checkpoint": str(shipped)}))
    entry = ship("tiny-gguf", export, "litevla export-gguf tiny")
    trained = read_manifest()["tiny"]
    assert (entry["commit"], entry["trained_from"]) == ("c0ffee", trained["trained_from"])
    assert entry["export"]["quant"] == "Q8_0"


def test_a_short_name_is_the_shipped_folder_and_a_path_stays_a_path(shipped, tmp_path):
    assert checkpoint_path("tiny") == shipped
    assert checkpoint_path(tmp_path / "elsewhere") == tmp_path / "elsewhere"
    assert resolve(PolicyConfig(checkpoint=Path("tiny"))).checkpoint == shipped


def test_one_changed_byte_is_refused_naming_the_file(shipped):
    verify(shipped)
    weights = shipped / "model.safetensors"
    weights.write_bytes(bytes(range(255)) + b"\0")
    with pytest.raises(ShippedCheckpointError, match=f"{weights} has sha256 .* as {MANIFEST}"):
        verify(shipped)
    with pytest.raises(ShippedCheckpointError, match="was changed"):
        resolve(PolicyConfig(checkpoint=shipped))


def test_a_missing_file_is_refused_too(shipped):
    (shipped / "config.json").unlink()
    with pytest.raises(ShippedCheckpointError, match="has sha256 missing"):
        verify(shipped)


def test_folders_outside_the_shipped_ones_are_not_checked(tmp_path, shipped):
    other = tmp_path / "mine"
    other.mkdir()
    verify(other)


@pytest.mark.slow
def test_a_policy_shipped_without_smollm2_is_assembled_to_the_merged_weights(tmp_path, monkeypatch):
    """The SmolLM2 policy ships as its adapter; on the wheel's weights it merges back to the
    run's merged model, and a changed byte of the adapter is refused before any assembly."""
    import numpy as np
    import torch
    from safetensors.torch import load_file

    from litevla.model.loading import load_model
    from litevla.model.smolvlm import init_smollm2_sim
    from litevla.training.config import LoraConfig
    from litevla.training.tiny_base import init_tiny
    from litevla.training.train import add_lora

    monkeypatch.chdir(tmp_path)
    frame = np.zeros((224, 224, 3), dtype=np.uint8)
    base = init_smollm2_sim(tmp_path / "base", init_tiny(tmp_path / "tiny"), [frame, frame + 90])
    model, processor = load_model(base)
    peft = add_lora(model, LoraConfig(train_added_tokens=True), processor.tokenizer)
    torch.manual_seed(1)
    with torch.no_grad():  # as if trained: LoRA's B starts at zero, which merges to nothing
        for parameter in peft.parameters():
            if parameter.requires_grad:
                parameter.add_(0.01 * torch.randn_like(parameter))
    run = tmp_path / "runs/train/smollm2"
    peft.save_pretrained(run / "adapter")
    peft.merge_and_unload().save_pretrained(run / "merged")
    processor.save_pretrained(run / "merged")
    metadata = {
        "config": {"out": str(run)},
        "dataset_samples_sha256": "cd" * 32,
        "git_revision": "c0ffee",
        "torch_threads": 2,
        "train_seconds": 60.0,
    }
    (run / "metadata.json").write_text(json.dumps(metadata))
    entry = ship("smollm2", run / "merged", "make train-smollm2", without_smollm2=True)
    assert (
        "model.safetensors" not in entry["files"] and "adapter_model.safetensors" in entry["files"]
    )

    assembled = checkpoint_path("smollm2")
    assert (
        assembled.parent == Path("runs/models/shipped") and checkpoint_path("smollm2") == assembled
    )
    expected = load_file(run / "merged" / "model.safetensors")
    weights = load_file(assembled / "model.safetensors")
    assert weights.keys() == expected.keys()
    for name, tensor in expected.items():
        torch.testing.assert_close(weights[name], tensor, msg=name)
    adapter = SHIPPED / "smollm2" / "adapter_model.safetensors"
    adapter.write_bytes(adapter.read_bytes()[:-1] + b"\0")
    with pytest.raises(ShippedCheckpointError, match=r"adapter_model\.safetensors"):
        checkpoint_path("smollm2")
