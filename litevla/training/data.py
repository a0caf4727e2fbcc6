"""Image-question-answer samples and their batches for the VLM (labels on the answer only).

Action samples come from a prepared dataset's ``samples.parquet`` (see ``litevla.data``); the
random horizontal flip mirrors the action with the image. Caption samples come from the
pre-training task. Both become one batch format, so one training loop serves both stages.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from PIL import Image

from litevla.actions import format_plan, parse_plan
from litevla.data.transforms import hflip
from litevla.model.prompt import FramePosition, action_question, answer_text, generation_prompt

IGNORE_INDEX = -100
"""Label value that the cross-entropy loss skips (prompt, image and padding tokens)."""


@dataclass(frozen=True)
class Sample:
    """One training example; ``mirror_action``: whether it may be flipped, its answer mirrored
    with it (captions and search turns are never flipped)."""

    image: Path
    question: str
    answer: str
    mirror_action: bool


def action_samples(dataset: Path, split: str) -> list[Sample]:
    """The ``split`` ("train" or "val") rows of a prepared dataset as action samples."""
    table_path = Path(dataset) / "samples.parquet"
    if not table_path.exists():
        raise FileNotFoundError(
            f"{table_path} is missing; run `litevla data prepare {dataset}` first"
        )
    table = pd.read_parquet(table_path)
    rows = table[table["split"] == split]
    if rows.empty:
        raise ValueError(f"{table_path} has no {split!r} samples; re-run prepare")
    # A search turn (the operator turning one way to find a target it has not yet seen) says
    # nothing about the frame's two sides, so its mirror image keeps it: such frames are not
    # flipped. Datasets prepared before the column existed flip every frame.
    search = rows["search"] if "search" in rows else [False] * len(rows)
    return [
        Sample(Path(dataset) / image, action_question(instruction), action, not searching)
        for image, instruction, action, searching in zip(
            rows["image"], rows["instruction"], rows["action"], search, strict=True
        )
    ]


def caption_samples(table: pd.DataFrame, root: Path) -> list[Sample]:
    """Pre-training captions (``image``, ``question``, ``answer``) as samples, never flipped."""
    return [
        Sample(root / image, question, answer, False)
        for image, question, answer in zip(
            table["image"], table["question"], table["answer"], strict=True
        )
    ]


def load_image(sample: Sample, flip: bool) -> tuple[np.ndarray, str]:
    """The RGB frame and answer, both mirrored when ``flip`` (actions only)."""
    with Image.open(sample.image) as file:
        image = np.asarray(file.convert("RGB"))
    if not flip:
        return image, sample.answer
    flipped, plan = hflip(image, parse_plan(sample.answer))
    return flipped, format_plan(plan)


def draw_flips(samples: list[Sample], rng: np.random.Generator, flip_prob: float) -> list[bool]:
    """Which of ``samples`` a batch flips: one draw per action sample, in order, so every
    process of a distributed run draws the same flips for the same global batch."""
    return [sample.mirror_action and rng.random() < flip_prob for sample in samples]


def collate(
    processor: Any,
    samples: list[Sample],
    flips: list[bool] | None = None,
    frame_position: FramePosition = "before_question",
) -> dict[str, torch.Tensor]:
    """Tokenise prompt + answer per sample; labels are -100 except on the answer tokens.

    ``flips`` (from :func:`draw_flips`) mirrors the chosen samples; None flips none. The
    answer (separator, action, ``<end_of_utterance>``) is tokenised on its own and its
    length masks everything before it: SmolVLM's template tokenises ``Assistant:`` and the
    answer separately, which a test checks.
    """
    images, texts, answer_lengths = [], [], []
    for sample, flip in zip(samples, flips or [False] * len(samples), strict=True):
        image, answer = load_image(sample, flip)
        answer_ids = processor.tokenizer(answer_text(answer), add_special_tokens=False)
        images.append([image])
        texts.append(
            generation_prompt(processor, sample.question, frame_position) + answer_text(answer)
        )
        answer_lengths.append(len(answer_ids["input_ids"]))
    processor.tokenizer.padding_side = "right"
    batch = processor(text=texts, images=images, return_tensors="pt", padding=True)
    labels = torch.full_like(batch["input_ids"], IGNORE_INDEX)
    lengths = batch["attention_mask"].sum(dim=1)
    for row, (length, answer_length) in enumerate(zip(lengths, answer_lengths, strict=True)):
        labels[row, length - answer_length : length] = batch["input_ids"][
            row, length - answer_length : length
        ]
    batch["labels"] = labels
    return dict(batch)
