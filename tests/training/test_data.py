"""Batches put the loss on the answer only, and flips mirror the action with the image."""

import numpy as np
import pytest
from transformers import AutoProcessor

from litevla.model.prompt import answer_text
from litevla.training.data import (
    IGNORE_INDEX,
    Sample,
    action_samples,
    collate,
    draw_flips,
    load_image,
)


@pytest.mark.parametrize("frame_position", ["before_question", "after_question"])
def test_labels_cover_exactly_the_answer_tokens(sim_dataset, tiny_base, frame_position):
    processor = AutoProcessor.from_pretrained(tiny_base)
    samples = action_samples(sim_dataset, "train")[:6]
    batch = collate(processor, samples, None, frame_position)
    image_token = processor.tokenizer.convert_tokens_to_ids("<image>")
    for row, sample in enumerate(samples):
        scored = batch["labels"][row] != IGNORE_INDEX
        text = processor.tokenizer.decode(batch["input_ids"][row][scored])
        assert text == answer_text(sample.answer)
        assert (batch["labels"][row][~scored] == IGNORE_INDEX).all()
        ids = batch["input_ids"][row].tolist()
        before_image = processor.tokenizer.decode(ids[: ids.index(image_token)])
        assert (sample.question in before_image) == (frame_position == "after_question")


def test_flip_mirrors_turns_and_the_image_but_never_captions(sim_dataset, tiny_base):
    base = action_samples(sim_dataset, "train")[0]
    turn = Sample(base.image, base.question, "turn_left_0.25_0.5s", mirror_action=True)
    image, answer = load_image(turn, flip=False)
    flipped, mirrored = load_image(turn, flip=True)
    assert answer == "turn_left_0.25_0.5s" and mirrored == "turn_right_0.25_0.5s"
    assert np.array_equal(flipped, image[:, ::-1])
    caption = Sample(base.image, "Where is the red cylinder?", "left, near", mirror_action=False)
    processor = AutoProcessor.from_pretrained(tiny_base)
    flips = draw_flips([turn, caption], np.random.default_rng(0), flip_prob=1.0)
    assert flips == [True, False]
    batch = collate(processor, [turn, caption], flips)
    answers = [
        processor.tokenizer.decode(batch["input_ids"][row][batch["labels"][row] != IGNORE_INDEX])
        for row in range(2)
    ]
    assert answers == [answer_text("turn_right_0.25_0.5s"), answer_text("left, near")]
    assert not np.allclose(batch["pixel_values"][0], batch["pixel_values"][1])


def test_splits_come_from_the_manifest_without_overlap(sim_dataset):
    train = {s.image.parent.parent for s in action_samples(sim_dataset, "train")}
    val = {s.image.parent.parent for s in action_samples(sim_dataset, "val")}
    assert train and val and not train & val
