"""PEFT glue: a model's LoRA adapter as plain float32 arrays, and back (imports torch).

The arrays are what `AdapterDelta` carries; ``base_fingerprint`` names the frozen weights
they adapt, so a robot never merges an adapter trained on another base or quantisation.
"""

from __future__ import annotations

import hashlib

import numpy as np
import torch
from peft import get_peft_model_state_dict, set_peft_model_state_dict
from torch import nn

from roadmap.federated.merge import Tensors


def adapter_tensors(model: nn.Module) -> dict[str, np.ndarray]:
    """The active LoRA adapter's A and B matrices, copied to float32 numpy."""
    state = get_peft_model_state_dict(model)
    return {key: value.detach().float().cpu().numpy().copy() for key, value in state.items()}


def load_adapter_tensors(model: nn.Module, tensors: Tensors) -> None:
    """Overwrite the active adapter with ``tensors``; the keys must match exactly."""
    state = get_peft_model_state_dict(model)
    if set(tensors) != set(state):
        missing, unexpected = sorted(set(state) - set(tensors)), sorted(set(tensors) - set(state))
        raise ValueError(
            f"adapter keys do not match the model: missing {missing[:3]}, unexpected "
            f"{unexpected[:3]}; was it trained with the same LoRA target modules?"
        )
    set_peft_model_state_dict(
        model,
        {key: torch.from_numpy(np.asarray(tensors[key])).to(state[key].dtype) for key in state},
    )


def base_fingerprint(model: nn.Module) -> str:
    """SHA-256 of the frozen (non-LoRA) parameters' names, shapes and values."""
    digest = hashlib.sha256()
    for name, parameter in sorted(model.named_parameters()):
        if "lora_" not in name:
            digest.update(f"{name}:{tuple(parameter.shape)}".encode())
            digest.update(parameter.detach().float().cpu().numpy().tobytes())
    return digest.hexdigest()
