"""Run by ``torchrun`` in a test: each process fits the same tiny base on its share
of every batch and saves its trainable weights before and after."""

import sys
from pathlib import Path

import torch
from accelerate import Accelerator

from litevla.model.loading import load_model
from litevla.training.config import LoraConfig, OptimConfig
from litevla.training.data import action_samples
from litevla.training.train import add_lora, fit


def main(base: str, dataset: str, out: str) -> None:
    accelerator = Accelerator(cpu=True)
    torch.manual_seed(accelerator.process_index)  # different starts: fit must sync them
    model, processor = load_model(base)
    model = add_lora(model, LoraConfig())
    samples = action_samples(Path(dataset), "train")[:16]
    optim = OptimConfig(epochs=1.0, batch_size=8, lr=1e-3, warmup_steps=1)

    def trainable() -> dict[str, torch.Tensor]:
        return {n: p.detach().clone() for n, p in model.named_parameters() if p.requires_grad}

    before = trainable()
    fit(
        model,
        processor,
        samples,
        optim,
        seed=0,
        flip_prob=0.5,
        desc="distributed fit",
        evaluate=lambda epoch: {},
        accelerator=accelerator,
    )
    torch.save(
        {"before": before, "after": trainable()}, Path(out) / f"rank{accelerator.process_index}.pt"
    )


if __name__ == "__main__":
    main(*sys.argv[1:])
