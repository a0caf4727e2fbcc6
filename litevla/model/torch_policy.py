"""Greedy decoding with transformers, and the torch :class:`~litevla.policy.Policy`."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from litevla.model.prompt import action_question, generation_prompt, strip_answer
from litevla.policy import Prediction, prediction_from_text

MAX_NEW_TOKENS = 24
"""Enough for the longest action string plus ``<end_of_utterance>`` in any tokenizer here."""


@torch.no_grad()
def generate_answers(
    model: Any, processor: Any, images: list[np.ndarray], questions: list[str]
) -> list[str]:
    """Greedy answers (separator and end-of-utterance stripped) for a batch of frames."""
    processor.tokenizer.padding_side = "left"
    texts = [generation_prompt(processor, question) for question in questions]
    inputs = processor(
        text=texts, images=[[image] for image in images], return_tensors="pt", padding=True
    )
    output = model.generate(
        **inputs,
        max_new_tokens=MAX_NEW_TOKENS,
        do_sample=False,
        eos_token_id=processor.tokenizer.convert_tokens_to_ids("<end_of_utterance>"),
        pad_token_id=processor.tokenizer.pad_token_id,
    )
    generated = output[:, inputs["input_ids"].shape[1] :]
    return [
        strip_answer(text)
        for text in processor.tokenizer.batch_decode(generated, skip_special_tokens=False)
    ]


class TorchPolicy:
    """A merged LiteVLA checkpoint run by transformers on the CPU, greedy and unconstrained."""

    def __init__(self, checkpoint: str | Path, dtype: str = "float32") -> None:
        from litevla.model.loading import load_model

        self.model, self.processor = load_model(checkpoint, dtype)

    def predict(self, image: np.ndarray, instruction: str) -> Prediction:
        start = time.perf_counter()
        (text,) = generate_answers(
            self.model, self.processor, [image], [action_question(instruction)]
        )
        return prediction_from_text(text, {"total": time.perf_counter() - start})
