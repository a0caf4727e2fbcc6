"""Print training throughput: samples/s for the tiny model, s/step for SmolVLM-256M at batch 1.

Both run on synthetic 224-px frames: the tiny model with the default recipe (text adapters,
vision tower and connector in full), the 256M model with the paper's LoRA (adapters in the
tower too) and random weights, which do not change its speed. Run with
``litevla bench train``; numbers are the min and median over the timed steps after warm-up.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from litevla.actions import format_action, label_from_velocity
from litevla.data.transforms import FRAME_SHAPE
from litevla.model.build import SMOLVLM_256M, SMOLVLM_256M_VOCAB, idefics3_config
from litevla.model.prompt import (
    DEFAULT_INSTRUCTION,
    action_question,
    answer_text,
    generation_prompt,
)
from litevla.training.config import LoraConfig
from litevla.training.tiny_base import init_tiny
from litevla.training.train import add_lora


def _batch(processor: object, size: int) -> dict[str, torch.Tensor]:
    rng = np.random.default_rng(0)
    frames = [[rng.integers(0, 256, (*FRAME_SHAPE, 3), dtype=np.uint8)] for _ in range(size)]
    answer = answer_text(format_action(label_from_velocity(0.2, 0.0, 1.5)))
    text = generation_prompt(processor, action_question(DEFAULT_INSTRUCTION)) + answer
    batch = processor(text=[text] * size, images=frames, return_tensors="pt", padding=True)
    batch["labels"] = batch["input_ids"].clone()
    return dict(batch)


def _time_steps(model: torch.nn.Module, batch: dict, warmup: int, steps: int) -> list[float]:
    optimizer = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=1e-4)
    model.train()
    times = []
    for index in range(warmup + steps):
        start = time.perf_counter()
        model(**batch).loss.backward()
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)
        if index >= warmup:
            times.append(time.perf_counter() - start)
    return times


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tiny-batch", type=int, default=16)
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--skip-256m", action="store_true")
    args = parser.parse_args(argv)
    from transformers import AutoProcessor, Idefics3ForConditionalGeneration

    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    with tempfile.TemporaryDirectory() as folder:
        tiny = init_tiny(Path(folder))
        processor = AutoProcessor.from_pretrained(tiny)
        model = add_lora(Idefics3ForConditionalGeneration.from_pretrained(tiny), LoraConfig())
        times = _time_steps(model, _batch(processor, args.tiny_batch), 2, args.steps)
    rates = [args.tiny_batch / t for t in times]
    print(
        f"tiny (LoRA, batch {args.tiny_batch}): samples/s min {min(rates):.1f} "
        f"median {statistics.median(rates):.1f}"
    )
    if args.skip_256m:
        return
    config = idefics3_config(SMOLVLM_256M, SMOLVLM_256M_VOCAB, processor.image_token_id, 2)
    model = add_lora(Idefics3ForConditionalGeneration(config), LoraConfig(vision_tower="lora"))
    processor.image_processor.size = {"longest_edge": SMOLVLM_256M.image_side_px}
    processor.image_processor.max_image_size = {"longest_edge": SMOLVLM_256M.image_side_px}
    processor.image_seq_len = SMOLVLM_256M.image_seq_len
    times = _time_steps(model, _batch(processor, 1), 1, args.steps)
    print(
        f"SmolVLM-256M architecture, RANDOM weights (LoRA, batch 1, 512 px): s/step "
        f"min {min(times):.2f} median {statistics.median(times):.2f}"
    )


if __name__ == "__main__":
    main()
