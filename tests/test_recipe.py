"""The recipe reuses what an earlier run made with the same settings."""

import json

import pytest

import litevla.recipe as recipe


@pytest.mark.slow  # records and prepares the default episodes three times
def test_the_default_dataset_is_rebuilt_only_when_its_recipe_changes(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(recipe, "DEFAULT_EPISODES", 1)
    recipe.ensure_default_dataset(recipe.DEFAULT_DATASET)
    samples = recipe.DEFAULT_DATASET / "samples.parquet"
    first = samples.stat().st_mtime_ns
    recipe.ensure_default_dataset(recipe.DEFAULT_DATASET)
    assert samples.stat().st_mtime_ns == first, "same recipe: reused"
    monkeypatch.setattr(recipe, "DEFAULT_SEED", 7)
    recipe.ensure_default_dataset(recipe.DEFAULT_DATASET)
    written = json.loads((recipe.DEFAULT_DATASET / "recipe.json").read_text())
    assert written["seed"] == 7 and samples.stat().st_mtime_ns != first


def test_the_smollm2_base_is_rebuilt_only_when_the_tiny_base_changes(tmp_path, monkeypatch):
    from dataclasses import replace

    from litevla.training.config import PretrainStageConfig, TrainConfig

    monkeypatch.chdir(tmp_path)
    built = []

    def build(out, tiny_base, seed):
        built.append((out, tiny_base, seed))
        out.mkdir(parents=True, exist_ok=True)

    monkeypatch.setattr("litevla.model.smolvlm.init_smollm2_sim", build)
    monkeypatch.setattr(recipe, "ensure_tiny_base", lambda config, accelerator: tmp_path / "tiny")
    accelerator = type("Single", (), {"num_processes": 1})()
    config = TrainConfig(base="smollm2-sim")
    assert recipe.ensure_smollm2_sim_base(config, accelerator) == recipe.SMOLLM2_SIM_BASE_DIR
    recipe.ensure_smollm2_sim_base(config, accelerator)
    assert built == [(recipe.SMOLLM2_SIM_BASE_DIR, tmp_path / "tiny", 0)], "same tiny base: reused"
    other = replace(config, pretrain=replace(PretrainStageConfig(), vision_steps=10))
    recipe.ensure_smollm2_sim_base(other, accelerator)
    assert len(built) == 2
    with pytest.raises(RuntimeError, match="single process"):
        recipe.ensure_smollm2_sim_base(config, type("Two", (), {"num_processes": 2})())
