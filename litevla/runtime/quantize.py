"""bitsandbytes NF4 variants of a merged checkpoint, and honest weight sizes.

``hybrid`` is the paper's deployment model: every linear of the vision tower and the language
model in NF4, while the vision-to-text connector (the projection into the language model) and
``lm_head`` stay FP32. ``nf4`` quantizes everything bitsandbytes can, those two included.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any, Literal, get_args

from litevla.policy_spec import POLICY_FILE

QuantMode = Literal["hybrid", "nf4"]
QUANT_MODES: tuple[QuantMode, ...] = get_args(QuantMode)
HYBRID_FP32_MODULES = ("model.connector", "lm_head")
"""Kept in FP32 by ``hybrid``. transformers matches full-name prefixes or suffixes: a bare
``"connector"`` would match nothing."""


def bnb_config(mode: QuantMode) -> Any:
    """The ``BitsAndBytesConfig`` of a quantization mode (FP32 compute, no double quant)."""
    import torch
    from transformers import BitsAndBytesConfig

    if mode not in QUANT_MODES:
        raise ValueError(f"unknown quantization mode {mode!r}; choose from {QUANT_MODES}")
    return BitsAndBytesConfig(
        load_in_4bit=True,
        bnb_4bit_quant_type="nf4",
        bnb_4bit_compute_dtype=torch.float32,
        # an empty list quantizes lm_head too; None would let transformers skip it
        llm_int8_skip_modules=list(HYBRID_FP32_MODULES) if mode == "hybrid" else [],
    )


def saved_mode(checkpoint: Path) -> str | None:
    """The mode a folder written by :func:`quantize` was saved with, None if not quantized."""
    import json

    config = json.loads((Path(checkpoint) / "config.json").read_text())
    quantization = config.get("quantization_config")
    if not quantization:
        return None
    return "hybrid" if quantization.get("llm_int8_skip_modules") else "nf4"


def load_bnb(checkpoint: Path, mode: QuantMode, bf16_repack: bool = False) -> tuple[Any, Any]:
    """``(model, processor)`` in NF4 on the CPU, quantizing an FP32 checkpoint on load.

    bitsandbytes repacks 4-bit weights for AVX512-BF16 CPUs on the first eval forward and then
    computes in bf16; ``bf16_repack=False`` turns that off for a true FP32-compute path.
    """
    import bitsandbytes as bnb
    from transformers import AutoProcessor, Idefics3ForConditionalGeneration

    found = saved_mode(checkpoint)
    if found is not None and found != mode:
        raise ValueError(f"{checkpoint} holds a {found!r} model, not {mode!r}")
    model = Idefics3ForConditionalGeneration.from_pretrained(
        checkpoint,
        quantization_config=None if found else bnb_config(mode),
        device_map="cpu",
    )
    for module in model.modules():
        if isinstance(module, bnb.nn.Linear4bit):
            module.support_avx512bf16_for_cpu = bf16_repack
    model.eval()
    return model, AutoProcessor.from_pretrained(checkpoint)


def quantize(checkpoint: Path, mode: QuantMode, out: Path) -> Path:
    """Write the ``mode`` NF4 variant of ``checkpoint`` (model, processor and the policy's
    ``policy.json``, so the variant is prompted and executed as the policy was trained)."""
    model, processor = load_bnb(checkpoint, mode)
    out.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(out)
    processor.save_pretrained(out)
    if (Path(checkpoint) / POLICY_FILE).is_file():
        shutil.copyfile(Path(checkpoint) / POLICY_FILE, out / POLICY_FILE)
    return out


def weight_bytes(model: Any) -> int:
    """Bytes of the state dict's tensors, each storage once (what ``torch.save`` writes, less
    its framing): right for packed int8 and 4-bit weights, where ``get_memory_footprint()`` is
    not. Counted, not serialized: a serialized copy would add the model's size to the peak
    memory of the process that measures it. A module compiled elsewhere (the OpenVINO tower)
    adds its ``weight_bytes``."""
    import torch

    storages = {
        tensor.untyped_storage().data_ptr(): tensor.untyped_storage().nbytes()
        for tensor in model.state_dict().values()
        if isinstance(tensor, torch.Tensor)
    }
    compiled = sum(getattr(module, "weight_bytes", 0) for module in model.modules())
    return sum(storages.values()) + compiled
