"""A tiny policy head with PEFT LoRA adapters, standing in for the VLA in phases 5 and 6."""

import pytest
import torch
from peft import LoraConfig, get_peft_model
from torch import nn


class TinyPolicyHead(nn.Module):
    """Features -> action logits; its layers carry SmolVLM's LoRA target names."""

    def __init__(self, features: int, actions: int, hidden: int = 32) -> None:
        super().__init__()
        self.q_proj = nn.Linear(features, hidden)
        self.v_proj = nn.Linear(hidden, actions)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.v_proj(torch.tanh(self.q_proj(observations)))


@pytest.fixture
def lora_policy():
    """Build a LoRA-wrapped head; one seed gives every robot the same base and adapter init.

    Runs torch on one thread meanwhile: for models this small a second intra-op thread only
    adds overhead, and on a busy 2-core host it made the federated tests 40x slower.
    """

    def make(features: int, actions: int, seed: int = 0) -> nn.Module:
        torch.manual_seed(seed)
        config = LoraConfig(
            r=8, lora_alpha=8, lora_dropout=0.0, target_modules=["q_proj", "v_proj"]
        )
        return get_peft_model(TinyPolicyHead(features, actions), config)

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield make
    torch.set_num_threads(threads)
