"""Batched, unconstrained greedy decoding with transformers (training-time validation).

Deployment goes through :mod:`litevla.runtime`, which decodes one frame at a time under the
action grammar; validation decodes batches without it, to see what the model itself writes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from litevla.model.prompt import generation_prompt, strip_answer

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
    ).to(model.device)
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
