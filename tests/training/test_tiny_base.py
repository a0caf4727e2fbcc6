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


@pytest.fixture
def captioned_base(tmp_path):
    """A random tiny base, its processor and ten caption views rendered into tmp_path/views."""
    from transformers import AutoProcessor, Idefics3ForConditionalGeneration

    from litevla.training.tiny_base import init_tiny

    base = init_tiny(tmp_path / "base")
    model = Idefics3ForConditionalGeneration.from_pretrained(base)
    processor = AutoProcessor.from_pretrained(base)
    table = render_captions(
        tmp_path / "views", PretrainConfig(arenas=2, views_per_arena=5), SimConfig()
    )
    return model, processor, table


def test_vision_tower_supervision_updates_the_tower_and_reports_held_out_accuracy(
    tmp_path, captioned_base
):
    import torch

    from litevla.training.tiny_base import train_vision_tower

    model, processor, table = captioned_base
    images = sorted(table["image"].unique())
    vision = model.model.vision_model
    before = vision.embeddings.patch_embedding.weight.detach().clone()
    metrics = train_vision_tower(
        vision, processor, tmp_path / "views", table, set(images[-2:]), 3, 1e-3, 4, 0
    )
    assert not torch.equal(before, vision.embeddings.patch_embedding.weight)
    assert 0.0 <= metrics["probe_accuracy"] <= 1.0
    assert set(metrics) == {"probe_accuracy", "probe_accuracy_visible"}


def test_grounding_trains_tower_and_connector_and_leaves_the_language_model(
    tmp_path, captioned_base
):
    import torch

    from litevla.training.config import GroundingConfig
    from litevla.training.tiny_base import ground_image_tokens, held_out_views

    model, processor, table = captioned_base
    before = {name: p.detach().clone() for name, p in model.named_parameters()}
    config = GroundingConfig(steps=3, batch_size=4)
    metrics = ground_image_tokens(
        model, processor, tmp_path / "views", table, held_out_views(table), config, 0
    )
    changed = {n for n, p in model.named_parameters() if not torch.equal(before[n], p)}
    assert any(n.startswith("model.vision_model.") for n in changed)
    assert any(n.startswith("model.connector.") for n in changed)
    assert all(n.startswith(("model.vision_model.", "model.connector.")) for n in changed)
    assert set(metrics) == {"probe_accuracy", "probe_accuracy_visible"}
    assert all(p.requires_grad for p in model.parameters())


def test_the_colour_readout_reads_each_colour_from_the_tokens_of_that_colour():
    """Two tokens, one per colour: each colour's answer follows its own token's content."""
    import torch

    from litevla.training.tiny_base import ColourReadout

    torch.manual_seed(0)
    readout = ColourReadout(width=4, colours=2, answers=2, heads=1, head_dim=4)
    with torch.no_grad():
        readout.queries.copy_(torch.tensor([[[20.0, 0, 0, 0]], [[0, 20.0, 0, 0]]]))
        readout.keys.weight.copy_(torch.eye(4))
        readout.values.weight.copy_(torch.eye(4))
        readout.out.weight.copy_(torch.tensor([[0, 0, 1.0, 0], [0, 0, 0, 1.0]]))
        readout.out.bias.zero_()
    # token 0 is colour 0 with answer 0, token 1 colour 1 with answer 1, and swapped
    tokens = torch.tensor([[[1.0, 0, 1, 0], [0, 1.0, 0, 1]], [[1.0, 0, 0, 1], [0, 1.0, 1, 0]]])
    assert readout(tokens).argmax(-1).tolist() == [[0, 1], [1, 0]]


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
