"""The transformers backends: fp32, bf16, dynamic int8 and the bitsandbytes NF4 variants.

One query is preprocess (processor), prefill (vision tower + connector, then the prompt through
the language model, with the KV cache kept) and decode (constrained greedy, one forward pass
per branch of the action trie). Vision time is measured by hooks around the tower and the
connector, so the split holds for every variant.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np
import torch

from litevla.model.prompt import END_OF_UTTERANCE, action_question, generation_prompt, strip_answer
from litevla.policy import Prediction, prediction_from_text
from litevla.runtime.config import PolicyConfig
from litevla.runtime.constrained import TokenTrie, greedy_decode


def load_backend(config: PolicyConfig) -> tuple[Any, Any]:
    """``(model, processor)`` for a transformers backend, on the CPU."""
    from litevla.model.loading import load_model, set_image_size

    if config.backend in ("bnb-hybrid", "bnb-nf4"):
        from litevla.runtime.quantize import load_bnb

        mode = config.backend.removeprefix("bnb-")
        model, processor = load_bnb(config.checkpoint, mode, config.bnb_bf16_repack)
    else:
        dtype = "bfloat16" if config.backend == "torch-bf16" else "float32"
        model, processor = load_model(config.checkpoint, dtype)
        if config.backend == "torch-int8":
            from torch.ao.quantization import quantize_dynamic

            with warnings.catch_warnings():  # deprecated in favour of torchao, still in 2.13
                warnings.simplefilter("ignore", (DeprecationWarning, UserWarning))
                model = quantize_dynamic(model, {torch.nn.Linear}, dtype=torch.qint8)
    if config.image_size:
        set_image_size(model, processor, config.image_size)
    return model, processor


class _VisionClock:
    """Seconds spent in the vision tower and connector during the last forward pass."""

    def __init__(self, model: Any) -> None:
        inner = model.model
        self.seconds = 0.0
        inner.vision_model.register_forward_pre_hook(self._start)
        inner.connector.register_forward_hook(self._stop)

    def _start(self, *_: Any) -> None:
        self._began = time.perf_counter()

    def _stop(self, *_: Any) -> None:
        self.seconds = time.perf_counter() - self._began


class TorchPolicy:
    """A LiteVLA checkpoint run by transformers on the CPU, decoding under the action grammar."""

    def __init__(self, config: PolicyConfig) -> None:
        if config.threads:
            torch.set_num_threads(config.threads)
        self.config = config
        self.model, self.processor = load_backend(config)
        tokenizer = self.processor.tokenizer
        self.eos_id = tokenizer.convert_tokens_to_ids(END_OF_UTTERANCE)
        self.trie = (
            TokenTrie.for_actions(
                lambda texts: tokenizer(texts, add_special_tokens=False)["input_ids"],
                config.limits,
            )
            if config.constrained
            else None
        )
        self.vision_clock = _VisionClock(self.model)

    @torch.inference_mode()
    def predict(self, image: np.ndarray, instruction: str) -> Prediction:
        began = time.perf_counter()
        prompt = generation_prompt(self.processor, action_question(instruction))
        inputs = self.processor(text=[prompt], images=[[image]], return_tensors="pt")
        preprocessed = time.perf_counter()
        output = self.model(**inputs, use_cache=True)
        prefilled = time.perf_counter()
        cache = output.past_key_values

        def step(tokens: list[int]) -> np.ndarray:
            nonlocal cache
            result = self.model(
                input_ids=torch.tensor([tokens]), past_key_values=cache, use_cache=True
            )
            cache = result.past_key_values
            return result.logits[0, -1].float().numpy()

        tokens, _ = greedy_decode(
            output.logits[0, -1].float().numpy(),
            step,
            self.trie,
            self.eos_id,
            self.config.max_new_tokens,
            self.config.max_actions,
        )
        done = time.perf_counter()
        text = strip_answer(self.processor.tokenizer.decode(tokens, skip_special_tokens=False))
        vision = self.vision_clock.seconds
        latency = {
            "preprocess": preprocessed - began,
            "vision": vision,
            "prefill": prefilled - preprocessed - vision,
            "decode": done - prefilled,
            "total": done - began,
        }
        return prediction_from_text(text, latency, self.config.limits)
