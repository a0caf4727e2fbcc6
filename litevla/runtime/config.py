"""The inference config shared by every backend (CLI ``--set`` and ROS parameters map onto it)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, get_args

from litevla.actions import MAX_PLAN_ACTIONS, SafetyLimits, check_max_actions
from litevla.config import check_choices
from litevla.runs import DEFAULT_CHECKPOINT

Backend = Literal[
    "torch", "torch-bf16", "torch-int8", "torch-int8-openvino", "bnb-hybrid", "bnb-nf4", "gguf"
]
BACKENDS: tuple[Backend, ...] = get_args(Backend)
"""``torch``/``torch-bf16``: transformers at fp32/bf16. ``torch-int8``: int8 weights computed
in bf16 (word embeddings at 4 bits). ``torch-int8-openvino``: the same, with the vision tower
compiled by OpenVINO.
``bnb-hybrid``: bitsandbytes NF4 backbone with the connector and lm_head in FP32 (the paper's
hybrid). ``bnb-nf4``: every linear in NF4. ``gguf``: llama-cpp-python, no torch."""


@dataclass(frozen=True)
class PolicyConfig:
    """Which backend runs which checkpoint, and how it decodes."""

    backend: Backend = "torch"
    checkpoint: Path = DEFAULT_CHECKPOINT
    """A merged checkpoint folder (transformers backends; a bnb folder written by
    ``litevla quantize`` also works), or a folder from ``litevla export-gguf`` (gguf)."""
    constrained: bool = True
    """Decode under the action grammar; False measures the raw model's parse failures."""
    image_size: int = 0
    """Square side (px) fed to the vision tower; 0 keeps the checkpoint's processor size."""
    threads: int = 0
    """CPU threads for inference; 0 uses every core (torch's default; set for llama.cpp)."""
    max_new_tokens: int = 64
    """Cap for unconstrained decoding (constrained answers end by themselves)."""
    max_actions: int = MAX_PLAN_ACTIONS
    """Most actions a constrained answer may list: 1 for a policy trained on single actions
    (as in the paper), which also keeps an untrained model's answer to one action's tokens."""
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    bnb_bf16_repack: bool = False
    """Let bitsandbytes repack 4-bit weights and compute in bf16 on AVX512-BF16 CPUs (faster
    there, whatever the compute dtype says); False keeps a true FP32-compute path."""

    def __post_init__(self) -> None:
        check_choices(self)
        check_max_actions(self.max_actions)
