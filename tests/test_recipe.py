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
