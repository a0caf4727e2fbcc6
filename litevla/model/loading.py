"""Load a SmolVLM (Idefics3) model and processor from a hub id or a local folder.

``load_model("HuggingFaceTB/SmolVLM-256M-Instruct")`` downloads the model's files into the hub
cache, as ``hf download`` does for a user with internet, and loads that folder; a folder written
by ``save_pretrained`` (the project's tiny base, a merged LiteVLA checkpoint, downloaded weights)
loads the same way. Nothing falls back silently: a name
that cannot be loaded raises :class:`ModelNotAvailableError` saying how to get it.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

SMOLVLM_256M_ID = "HuggingFaceTB/SmolVLM-256M-Instruct"
HUB_ID = re.compile(r"[A-Za-z0-9][\w.-]*/[\w.-]+")
HOW_TO_GET_WEIGHTS = (
    f"To use the real SmolVLM, download it where the hub is reachable, e.g. "
    f"`hf download {SMOLVLM_256M_ID} --local-dir models/smolvlm-256m`, and pass that folder; "
    "offline, build the project's own base with `litevla model init-tiny`."
)


MODEL_FILES = ["*.json", "*.safetensors", "*.jinja", "*.txt"]
"""What ``save_pretrained`` writes for a model and its processor."""


class ModelNotAvailableError(OSError):
    """The weights are neither in the folder given nor reachable on the hub."""


def load_model(name_or_path: str | Path, dtype: str = "float32") -> tuple[Any, Any]:
    """``(Idefics3ForConditionalGeneration, Idefics3Processor)`` for a hub id or folder."""
    import torch
    from transformers import AutoProcessor, Idefics3ForConditionalGeneration

    folder = model_folder(name_or_path)
    try:
        processor = AutoProcessor.from_pretrained(folder)
        model = Idefics3ForConditionalGeneration.from_pretrained(
            folder, dtype=getattr(torch, dtype)
        )
    except OSError as error:
        message = f"cannot load {folder}: {error}\n{HOW_TO_GET_WEIGHTS}"
        raise ModelNotAvailableError(message) from error
    model.eval()
    return model, processor


def model_folder(name_or_path: str | Path) -> Path:
    """The local folder of a hub id (downloaded as transformers would) or of a folder."""
    source = str(name_or_path)
    if Path(source).is_dir():
        return Path(source)
    if not HUB_ID.fullmatch(source):
        raise ModelNotAvailableError(
            f"{source!r} is neither a model folder nor a hub id.\n{HOW_TO_GET_WEIGHTS}"
        )
    from huggingface_hub import snapshot_download

    try:  # the model's files, not the repository's other exports (SmolVLM's ONNX folder)
        return Path(snapshot_download(source, allow_patterns=MODEL_FILES))
    except OSError as error:
        raise ModelNotAvailableError(
            f"cannot load {source!r}: {error}\n{HOW_TO_GET_WEIGHTS}"
        ) from error


SAFETENSORS_DTYPES = {
    "F32": "float32",
    "F16": "float16",
    "BF16": "bfloat16",
    "I64": "int64",
    "I32": "int32",
    "I8": "int8",
    "U8": "uint8",
    "BOOL": "bool",
}


def read_tensors(folder: Path, without: str = "") -> Iterator[tuple[str, Any]]:
    """Every tensor a ``save_pretrained`` folder holds (one file or an index of shards), one at
    a time, each read into memory of its own, except those of the module named ``without``.

    ``safetensors`` maps the file, and every page it touches counts in the process's resident
    set while the map lives, so a model loaded through it peaks at its weights plus the whole
    file. Plain reads leave the file in the page cache, which counts for no process: a caller
    that converts each tensor as it comes holds one at a time beside what it keeps.
    """
    import torch

    index = folder / "model.safetensors.index.json"
    files = (
        sorted(set(json.loads(index.read_text())["weight_map"].values()))
        if index.exists()
        else ["model.safetensors"]
    )
    skipped = without and without + "."
    for file in files:
        with (folder / file).open("rb") as stream:
            header_size = int.from_bytes(stream.read(8), "little")
            header = json.loads(stream.read(header_size))
            header.pop("__metadata__", None)
            for name, entry in sorted(header.items(), key=lambda item: item[1]["data_offsets"]):
                if skipped and name.startswith(skipped):
                    continue
                dtype = getattr(torch, SAFETENSORS_DTYPES[entry["dtype"]])
                begin, end = entry["data_offsets"]
                if begin == end:
                    yield name, torch.empty(entry["shape"], dtype=dtype)
                    continue
                data = bytearray(end - begin)
                stream.seek(8 + header_size + begin)
                if stream.readinto(data) != len(data):
                    raise ValueError(f"{folder / file} ends inside tensor {name}")
                tensor = torch.frombuffer(data, dtype=dtype).reshape(entry["shape"])
                del data  # the tensor holds it, and the caller may drop the tensor
                yield name, tensor
                del tensor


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
