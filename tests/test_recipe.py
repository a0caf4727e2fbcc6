"""Recipes build each step once and again only when its inputs change."""

import json
from dataclasses import replace
from pathlib import Path

import pytest

import litevla.recipe as recipe
from litevla.config import to_json
from litevla.recipe import MADE_FROM, RECIPES, DatasetRecipe, Recipe, built


def test_a_folder_is_reused_for_the_same_inputs_and_made_again_for_others(tmp_path):
    folder, builds = tmp_path / "thing", []

    def build():
        builds.append(1)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "stale.txt").write_text("from an earlier build")

    built(folder, {"a": 1}, build, "thing")
    built(folder, {"a": 1}, build, "thing")
    assert len(builds) == 1
    (folder / "stale.txt").unlink()
    built(folder, {"a": 2}, build, "thing")
    assert len(builds) == 2 and json.loads((folder / MADE_FROM).read_text()) == {"a": 2}


def test_a_build_cut_short_is_never_reused(tmp_path):
    folder = tmp_path / "thing"

    def fail():
        folder.mkdir()
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        built(folder, {"a": 1}, fail, "thing")
    made = []
    built(folder, {"a": 1}, lambda: made.append(folder.mkdir()), "thing")
    assert made, "no record: made again"


def test_a_resumable_build_cut_short_goes_on_from_what_it_left_unless_its_inputs_changed(
    tmp_path,
):
    def cut_short(folder, inputs):
        def build():
            (folder / "state").write_text("half")
            raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            built(folder, inputs, build, "run", resumable=True)

    def again(folder, inputs):
        found = []
        built(folder, inputs, lambda: found.append((folder / "state").exists()), "run", True)
        assert not (folder / recipe.STARTED_FROM).exists()
        return found == [True]

    cut_short(tmp_path / "same", {"a": 1})
    assert again(tmp_path / "same", {"a": 1}), "the same inputs: goes on"
    cut_short(tmp_path / "other", {"a": 1})
    assert not again(tmp_path / "other", {"a": 2}), "other inputs: made again from nothing"


def test_rounds_share_their_folders_with_a_recipe_that_stops_earlier_or_reseeds():
    plan = RECIPES["plan"]
    assert plan.round_dataset(0) == plan.dataset.out
    assert plan.round_dataset(2).name == "sim_plan_dagger2"
    assert plan.round_run(2) == plan.train.out
    assert plan.round_run(1).name == "sim_plan_dagger1"
    one = plan.up_to(1)
    assert one.train.out == plan.round_run(1) and one.round_run(0) == plan.round_run(0)
    assert one.round_dataset(1) == plan.round_dataset(1)
    reseeded = replace(plan, train=replace(plan.train, seed=1), rounds_seed=0)
    assert reseeded.up_to(1).train.seed == 0, "the rounds keep their own seed"


def test_build_trains_each_round_on_the_last_rounds_data(monkeypatch):
    calls = []
    monkeypatch.setattr(recipe, "ensure_dataset", lambda d: calls.append(("data", d.out)))
    monkeypatch.setattr(
        recipe, "ensure_round", lambda r, k, previous: calls.append(("round", k, previous))
    )

    def policy(config):
        calls.append(("train", config.dataset.name, config.out.name, config.seed))
        return config.out

    monkeypatch.setattr(recipe, "ensure_policy", policy)
    plan = RECIPES["plan"]
    reseeded = replace(plan, train=replace(plan.train, seed=3), rounds_seed=0)
    assert recipe.build(reseeded) == plan.train.out
    assert calls == [
        ("data", plan.dataset.out),
        ("train", "sim_plan", "sim_plan", 0),
        ("round", 1, plan.round_run(0)),
        ("train", "sim_plan_dagger1", "sim_plan_dagger1", 0),
        ("round", 2, plan.round_run(1)),
        ("train", "sim_plan_dagger2", "tiny_sim_plan", 3),
    ]


def test_a_recipe_trains_on_its_own_dataset():
    with pytest.raises(ValueError, match="must be the recipe's dataset"):
        Recipe(dataset=DatasetRecipe(out=RECIPES["plan"].dataset.out))


def test_every_recipe_names_its_thread_count_and_its_own_run():
    runs = [r.train.out for r in RECIPES.values()]
    assert len(set(runs)) == len(runs)
    assert all(r.train.threads == 2 and r.train.resume for r in RECIPES.values())
    shared = RECIPES["instruction"].dataset
    assert RECIPES["instruction-smollm2"].dataset == shared, "the same data for both"
    assert shared.source == "suite_every_colour"


def test_a_room_under_every_colour_is_four_episodes_on_one_side_of_the_split():
    from litevla.sim.suite import COLOURS, FAMILIES

    dataset = DatasetRecipe(source="suite_every_colour", episodes=20)
    arenas, meta_of = recipe.suite_arenas(dataset)
    assert len(arenas) == 20 * len(FAMILIES) * len(COLOURS)
    rooms: dict[int, list] = {}
    for seed, arena in arenas:
        rooms.setdefault(seed, []).append(arena)
    for named in rooms.values():
        assert sorted(arena.target.colour for arena in named) == sorted(COLOURS)
        assert len({(arena.start_pose, arena.cylinders) for arena in named}) == 1, "one room"
    sides = [meta_of(seed)["split"] for seed in rooms]
    assert sides.count("val") == round(len(rooms) * dataset.prepare.val_fraction)
    assert meta_of(next(iter(rooms)))["family"] == "reach"
    once, meta_once = recipe.suite_arenas(replace(dataset, source="suite"))
    assert len(once) == len(rooms) and "split" not in meta_once(once[0][0])


def test_tiny_bases_that_differ_live_in_their_own_folders():
    """Two recipes that pre-train the tiny base differently would otherwise rebuild one
    folder back and forth, each invalidating the other's base."""
    by_folder: dict[Path, set[str]] = {}
    for r in RECIPES.values():
        by_folder.setdefault(r.train.pretrain.out, set()).add(json.dumps(to_json(r.train.pretrain)))
    assert all(len(configs) == 1 for configs in by_folder.values())
    assert RECIPES["instruction-smollm2"].train.pretrain.vision_steps > 0


@pytest.mark.slow  # records and prepares one episode three times
def test_a_dataset_is_recorded_again_only_when_its_recipe_changes(tmp_path):
    dataset = DatasetRecipe(out=tmp_path / "data", episodes=1)
    recipe.ensure_dataset(dataset)
    samples = dataset.out / "samples.parquet"
    first = samples.stat().st_mtime_ns
    recipe.ensure_dataset(dataset)
    assert samples.stat().st_mtime_ns == first, "same recipe: reused"
    recipe.ensure_dataset(replace(dataset, first_seed=7))
    assert samples.stat().st_mtime_ns != first
    assert json.loads((dataset.out / MADE_FROM).read_text())["first_seed"] == 7


def test_the_smollm2_base_is_rebuilt_only_when_the_tiny_base_dataset_or_grounding_changes(
    tmp_path, monkeypatch
):
    from litevla.training.config import GroundingConfig, PretrainStageConfig, TrainConfig

    monkeypatch.chdir(tmp_path)
    built_bases, grounded = [], []

    def build(out, tiny_base, frames, seed):
        built_bases.append((out, tiny_base, frames, seed))
        out.mkdir(parents=True, exist_ok=True)

    def ground(base, captions, config, seed):
        grounded.append((base, captions, config))

    def tiny(config, accelerator):
        folder = tmp_path / "tiny"
        folder.mkdir(exist_ok=True)
        (folder / MADE_FROM).write_text(json.dumps(config.pretrain.vision_steps))
        return folder

    monkeypatch.setattr("litevla.model.smolvlm.init_smollm2_sim", build)
    monkeypatch.setattr("litevla.training.tiny_base.ground_saved_base", ground)
    monkeypatch.setattr(recipe, "ensure_tiny_base", tiny)
    monkeypatch.setattr(recipe, "dataset_sha256", lambda dataset: f"sha of {dataset.name}")
    monkeypatch.setattr(recipe, "training_frames", lambda dataset, count: (dataset.name, count))
    accelerator = type("Single", (), {"num_processes": 1})()
    config = TrainConfig(base="smollm2-sim", dataset=Path("suite"))
    assert recipe.ensure_smollm2_sim_base(config, accelerator) == recipe.SMOLLM2_SIM_BASE_DIR
    recipe.ensure_smollm2_sim_base(config, accelerator)
    frames = ("suite", recipe.CENTRING_FRAMES)
    assert built_bases == [(recipe.SMOLLM2_SIM_BASE_DIR, tmp_path / "tiny", frames, 0)]
    grounding = recipe.SMOLLM2_GROUNDING
    assert grounded == [(recipe.SMOLLM2_SIM_BASE_DIR, tmp_path / "tiny-captions", grounding)]
    other = replace(config, pretrain=replace(PretrainStageConfig(), vision_steps=10))
    recipe.ensure_smollm2_sim_base(other, accelerator)
    assert len(built_bases) == 2
    recipe.ensure_smollm2_sim_base(replace(other, dataset=Path("other")), accelerator)
    assert built_bases[-1][2] == ("other", recipe.CENTRING_FRAMES) and len(built_bases) == 3
    recipe.ensure_smollm2_sim_base(other, accelerator)
    assert len(built_bases) == len(grounded) == 4
    monkeypatch.setattr(recipe, "SMOLLM2_GROUNDING", GroundingConfig(steps=5))
    recipe.ensure_smollm2_sim_base(other, accelerator)
    assert len(built_bases) == 5 and grounded[-1][2].steps == 5
    two = type("Two", (), {"num_processes": 2})()
    recipe.ensure_smollm2_sim_base(other, two)  # current: every process may reuse it
    with pytest.raises(RuntimeError, match="single process"):
        recipe.ensure_smollm2_sim_base(config, two)  # stale: each process would build it


def test_recovery_episodes_are_labelled_as_whole_as_the_datasets(monkeypatch, tmp_path):
    """A round's recovery episodes carry commands for the chunk horizon and lookahead past
    their last frame, as the dataset's own labels do (their recording settings come from the
    dataset's episodes: tests/sim/test_dagger.py)."""
    inputs = {}

    def capture(folder, made, build, what, **kw):
        inputs.update(made)
        return folder

    monkeypatch.setattr(recipe, "built", capture)
    monkeypatch.setattr(recipe, "made_from", lambda folder: {})
    plan = RECIPES["plan"]
    recipe.ensure_round(plan, 1, tmp_path)
    prepare = plan.dataset.prepare
    window = prepare.chunk_horizon_s + prepare.lookahead_s
    assert inputs["recovery"]["label_window_s"] == window != plan.recovery.label_window_s


def test_other_colour_states_need_rooms_whose_split_was_fixed_at_recording():
    with pytest.raises(ValueError, match=r"other_colour_states=10 needs rooms whose split"):
        DatasetRecipe(source="suite", other_colour_states=10)
