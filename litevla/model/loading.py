"""Load a SmolVLM (Idefics3) model and processor from a hub id or a local folder.

``load_model("HuggingFaceTB/SmolVLM-256M-Instruct")`` behaves exactly as transformers does for
a user with internet; a folder written by ``save_pretrained`` (the project's tiny base, a merged
LiteVLA checkpoint, downloaded weights) loads the same way. Nothing falls back silently: a name
that cannot be loaded raises :class:`ModelNotAvailableError` saying how to get it.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

SMOLVLM_256M_ID = "HuggingFaceTB/SmolVLM-256M-Instruct"
HUB_ID = re.compile(r"[A-Za-z0-9][\w.-]*/[\w.-]+")
HOW_TO_GET_WEIGHTS = (
    f"To use the real SmolVLM, download it where the hub is reachable, e.g. "
    f"`hf download {SMOLVLM_256M_ID} --local-dir models/smolvlm-256m`, and pass that folder; "
    "offline, build the project's own base with `litevla model init-tiny`."
)


class ModelNotAvailableError(OSError):
    """The weights are neither in the folder given nor reachable on the hub."""


def load_model(name_or_path: str | Path, dtype: str = "float32") -> tuple[Any, Any]:
    """``(Idefics3ForConditionalGeneration, Idefics3Processor)`` for a hub id or folder."""
    import torch
    from transformers import AutoProcessor, Idefics3ForConditionalGeneration

    source = str(name_or_path)
    if not Path(source).is_dir() and not HUB_ID.fullmatch(source):
        raise ModelNotAvailableError(
            f"{source!r} is neither a model folder nor a hub id.\n{HOW_TO_GET_WEIGHTS}"
        )
    try:
        processor = AutoProcessor.from_pretrained(source)
        model = Idefics3ForConditionalGeneration.from_pretrained(
            source, dtype=getattr(torch, dtype)
        )
    except OSError as error:
        raise ModelNotAvailableError(
            f"cannot load {source!r}: {error}\n{HOW_TO_GET_WEIGHTS}"
        ) from error
    model.eval()
    return model, processor


def saved_image_side(folder: Path) -> int:
    """The frame side (px) a saved checkpoint's processor resizes to (:func:`set_image_side`)."""
    processor = json.loads((Path(folder) / "processor_config.json").read_text())
    return processor["image_processor"]["max_image_size"]["longest_edge"]


def set_image_side(model: Any, processor: Any, side: int) -> None:
    """Feed the vision tower ``side``-px square frames (one global image, no tiles).

    The processor's image token count follows (side / patch / scale factor) ** 2, e.g. 256 px
    gives SmolVLM-256M 16 image tokens instead of its default 64 at 512 px. The tower's
    position table is cut to the rows it reads at that size, so the size is a property of the
    saved checkpoint: llama.cpp's clip adds the table as stored, without resampling it.
    """
    patch = model.config.vision_config.patch_size
    scale = model.config.scale_factor
    if side % (patch * scale):
        raise ValueError(
            f"image side {side} px must be a multiple of patch_size * scale_factor = "
            f"{patch * scale} px for this model"
        )
    _resize_position_table(model.model.vision_model.embeddings, side // patch)
    model.config.vision_config.image_size = side
    processor.image_processor.size = {"longest_edge": side}
    processor.image_processor.max_image_size = {"longest_edge": side}
    processor.image_processor.do_image_splitting = False
    processor.image_seq_len = (side // patch // scale) ** 2


def _resize_position_table(embeddings: Any, per_side: int) -> None:
    """Keep the position rows Idefics3's tower picks for ``per_side`` patches a side: it maps
    patch ``i`` to the row of its fractional coordinate ``i / per_side`` (every other row at
    half the size). Computed as its forward pass does, so logits are unchanged to the bit."""
    import torch

    old = embeddings.num_patches_per_side
    if per_side == old:
        return
    boundaries = torch.arange(1 / old, 1.0, 1 / old)
    coords = torch.arange(per_side, dtype=torch.float32) * (1.0 / torch.tensor(per_side))
    rows = torch.bucketize(torch.clamp(coords, max=1.0 - 1e-6), boundaries, right=True)
    table = embeddings.position_embedding.weight
    kept = table.detach()[(rows[:, None] * old + rows[None, :]).reshape(-1)].clone()
    embeddings.position_embedding = torch.nn.Embedding.from_pretrained(
        kept, freeze=not table.requires_grad
    )
    embeddings.image_size = per_side * embeddings.patch_size
    embeddings.num_patches_per_side = per_side
    embeddings.num_patches = embeddings.num_positions = per_side**2
