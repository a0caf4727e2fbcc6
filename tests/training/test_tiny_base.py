"""Simulator captions: the answers follow the bearing rules and use the tokenizer's corpus."""

import pytest

from litevla.actions import format_action, label_strings, parse_action
from litevla.sim.world import SimConfig
from litevla.training.config import PretrainConfig
from litevla.training.tiny_base import (
    NOT_IN_VIEW,
    caption_corpus,
    describe_cylinder,
    render_captions,
)


@pytest.mark.parametrize(
    ("bearing", "distance", "visible", "caption"),
    [
        (0.0, 0.3, True, "ahead, near"),
        (0.2, 1.0, True, "slightly left, far"),
        (-0.2, 0.5, True, "slightly right, near"),
        (0.5, 2.0, True, "left, far"),
        (-0.5, 0.1, True, "right, near"),
        (0.0, 0.3, False, NOT_IN_VIEW),
    ],
)
def test_captions_follow_the_bearing_rules(bearing, distance, visible, caption):
    assert describe_cylinder(bearing, distance, visible, PretrainConfig()) == caption


def test_rendered_views_caption_visible_cylinders_one_hidden_and_the_clearance(tmp_path):
    config = PretrainConfig(arenas=2, views_per_arena=6, repeat_samples=10)
    table = render_captions(tmp_path, config, SimConfig())
    views = table[~table["question"].str.startswith("Repeat")]
    assert len(table) == len(views) + 10
    assert set(views["answer"]) <= set(caption_corpus())
    assert set(table["question"]) <= set(caption_corpus())
    per_image = views.groupby("image")
    assert per_image.ngroups == 12
    assert (
        per_image["question"].apply(lambda q: (q == "Is the way ahead clear?").sum()) == 1
    ).all()
    assert (per_image["answer"].apply(lambda a: (a == NOT_IN_VIEW).sum()) <= 1).all()
    visible = views[views["question"].str.startswith("Where") & (views["answer"] != NOT_IN_VIEW)]
    assert len(visible) >= 6, "most views are aimed at a cylinder"
    assert all((tmp_path / image).exists() for image in table["image"].unique())


def test_repeat_task_covers_valid_actions_only():
    actions = label_strings()
    assert "stop" in actions and "turn_left_0.25_0.5s" in actions and "forward_0.2_5.0s" in actions
    assert all(format_action(parse_action(text)) == text for text in actions)
    assert not any(text.startswith("forward_0.35") for text in actions), "beyond 0.3 m/s"


def test_vision_tower_supervision_updates_the_tower_and_reports_held_out_accuracy(tmp_path):
    import torch
    from transformers import AutoProcessor, Idefics3ForConditionalGeneration

    from litevla.training.tiny_base import init_tiny, train_vision_tower

    base = init_tiny(tmp_path / "base")
    model = Idefics3ForConditionalGeneration.from_pretrained(base)
    processor = AutoProcessor.from_pretrained(base)
    table = render_captions(
        tmp_path / "views", PretrainConfig(arenas=2, views_per_arena=4), SimConfig()
    )
    images = sorted(table["image"].unique())
    vision = model.model.vision_model
    before = vision.embeddings.patch_embedding.weight.detach().clone()
    metrics = train_vision_tower(
        vision, processor, tmp_path / "views", table, set(images[-2:]), 3, 1e-3, 4, 0
    )
    assert not torch.equal(before, vision.embeddings.patch_embedding.weight)
    assert 0.0 <= metrics["probe_accuracy"] <= 1.0
    assert set(metrics) == {"probe_accuracy", "probe_accuracy_visible"}


@pytest.mark.parametrize("std", [1.0, 0.3])
def test_the_random_base_draws_its_word_embeddings_at_the_configured_scale(tmp_path, std):
    """Only the word embeddings: the head and the connector keep transformers' init."""
    from transformers import Idefics3ForConditionalGeneration

    from litevla.training.tiny_base import init_tiny

    model = Idefics3ForConditionalGeneration.from_pretrained(
        init_tiny(tmp_path / "base", word_embedding_std=std)
    )
    words = model.model.text_model.embed_tokens.weight
    assert abs(words.std().item() - std) < 0.05 * std
    assert model.lm_head.weight.std().item() < 0.03
    assert model.model.connector.modality_projection.proj.weight.std().item() < 0.03
