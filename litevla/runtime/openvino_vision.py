"""The vision tower compiled by OpenVINO, in place of transformers' (``torch-int8-openvino``).

At 512 px the tower is most of a query, and transformers runs it at a small fraction of the
CPU's bf16 matmul peak; OpenVINO's CPU plugin runs the same graph faster where the CPU has
bf16 (docs/backends.md has the figures). Only the tower moves: the connector and the language
model stay torch, since decoding needs transformers' KV cache and the grammar's step function.

The tower is converted from the int8 model itself (:func:`~litevla.runtime.torch_backend.
load_reduced`), so OpenVINO computes what ``torch-int8`` computes: it recognises an int8 weight
multiplied by its scale before a matmul and keeps the weight at 8 bits inside its kernels.
Converting traces the whole int8 model's tower and copies its weights, hundreds of MB above
what the backend holds once loaded, so it runs once per checkpoint, size and precision, in a
child process (``python -m litevla.runtime.openvino_vision``), and the converted model is
kept in the project's cache; the backend itself never builds the torch tower.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from transformers.modeling_outputs import BaseModelOutputWithPooling

from litevla.runtime import torch_backend
from litevla.runtime.config import FloatCompute

TOWER = "model.vision_model"
"""The module the compiled tower replaces."""


def _openvino() -> Any:
    try:
        import openvino as ov
    except ModuleNotFoundError as error:
        raise ModuleNotFoundError(
            "the torch-int8-openvino backend needs OpenVINO: pip install 'litevla[openvino]'"
        ) from error
    return ov


class _Traced(torch.nn.Module):
    """The tower on float32 pixels of unpadded frames, computing in its own dtype.

    An unpadded frame reads the position table row by row, so the rows are added as they are:
    transformers derives the row of each patch with ``torch.bucketize`` on boundaries that the
    coordinates hit exactly, and OpenVINO's conversion of it shifts some patches by one row.
    """

    def __init__(self, tower: torch.nn.Module, dtype: torch.dtype) -> None:
        super().__init__()
        self.tower, self.dtype = tower, dtype

    def forward(self, pixel_values: torch.Tensor) -> torch.Tensor:
        embeddings = self.tower.embeddings
        patches = embeddings.patch_embedding(pixel_values.to(self.dtype)).flatten(2).transpose(1, 2)
        hidden = patches + embeddings.position_embedding.weight[None]
        hidden = self.tower.encoder(inputs_embeds=hidden).last_hidden_state
        return self.tower.post_layernorm(hidden).float()


def convert(checkpoint: Path, side: int, precision: FloatCompute, out: Path) -> Path:
    """Write the int8 tower of ``checkpoint`` at ``side`` px, computing in ``precision``, as an
    OpenVINO model (``tower.xml``, ``tower.bin``) and its ``tower.json`` to ``out``."""
    from litevla.model.loading import set_image_side
    from litevla.runtime.quantize import weight_bytes

    ov = _openvino()
    dtype = torch_backend.compute_dtype(precision)
    model, processor = torch_backend.load_reduced(checkpoint, dtype, int8=True)
    if side != model.config.vision_config.image_size:
        set_image_side(model, processor, side)
    tower = model.model.vision_model
    example = torch.rand(1, 3, side, side)
    traced = _Traced(tower, dtype).eval()
    with torch.inference_mode(), warnings.catch_warnings():
        warnings.simplefilter("ignore", torch.jit.TracerWarning)  # the trace is checked here
        reference = tower(pixel_values=example.to(dtype)).last_hidden_state.float()
        if not torch.equal(traced(example), reference):
            raise RuntimeError("the traced tower does not compute what transformers' does")
        graph = ov.convert_model(traced, example_input=(example,))
    graph.reshape([1, 3, side, side])  # static: the plugin plans its buffers once
    out.mkdir(parents=True, exist_ok=True)
    ov.save_model(graph, out / "tower.xml", compress_to_fp16=False)
    meta = {"side": side, "precision": precision, "weight_bytes": weight_bytes(tower)}
    (out / "tower.json").write_text(json.dumps(meta) + "\n")
    return out


def converted_tower(checkpoint: Path, precision: FloatCompute, side: int = 0) -> Path:
    """The cached folder of :func:`convert` for this checkpoint, precision and size (0: the
    checkpoint's), converted in a child process first if it is not there.

    The cache key covers the checkpoint's weight files (name, size, modification time), the
    size, the precision, OpenVINO's release and the source of this module and of the int8
    layers, so a retrained checkpoint or a change to the conversion converts again.
    """
    from litevla import cache
    from litevla.model.loading import model_folder

    ov = _openvino()
    checkpoint = model_folder(checkpoint)
    config = json.loads((checkpoint / "config.json").read_text())
    side = side or config["vision_config"]["image_size"]
    key = hashlib.sha256()
    for file in sorted(checkpoint.glob("model*.safetensors*")):
        stat = file.stat()
        key.update(f"{file.resolve()}:{stat.st_size}:{stat.st_mtime_ns}\n".encode())
    key.update(f"{side}:{precision}:{ov.get_version()}\n".encode())
    for module in (__file__, torch_backend.__file__):
        key.update(Path(module).read_bytes())
    folder = cache.cache_dir() / "openvino" / key.hexdigest()[:16]
    if (folder / "tower.json").exists():
        return folder
    partial = folder.with_name(f"{folder.name}.{os.getpid()}.partial")
    command = [sys.executable, "-m", __name__, str(checkpoint), str(side), precision, str(partial)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode:
        shutil.rmtree(partial, ignore_errors=True)
        raise RuntimeError(
            f"converting the vision tower of {checkpoint} for OpenVINO failed:\n"
            + done.stderr[-2000:]
        )
    try:
        partial.rename(folder)
    except OSError:  # another process converted it first
        shutil.rmtree(partial)
    return folder


class OpenVINOVisionTower(torch.nn.Module):
    """Drop-in for ``Idefics3VisionTransformer`` that runs a compiled OpenVINO model (a folder
    of :func:`convert`).

    It holds no torch weights: :attr:`weight_bytes` is the size of the tower it was converted
    from, which is what OpenVINO holds (int8 weights, bf16 norms and position table).
    """

    def __init__(self, folder: Path, threads: int) -> None:
        super().__init__()
        ov = _openvino()
        meta = json.loads((folder / "tower.json").read_text())
        compiled = ov.Core().compile_model(
            folder / "tower.xml",
            "CPU",
            {
                "INFERENCE_NUM_THREADS": threads,
                "INFERENCE_PRECISION_HINT": "bf16" if meta["precision"] == "bf16" else "f32",
                "PERFORMANCE_HINT": "LATENCY",
            },
        )
        self.request = compiled.create_infer_request()
        self.side, self.dtype = meta["side"], torch_backend.compute_dtype(meta["precision"])
        self.weight_bytes = meta["weight_bytes"]

    def forward(
        self,
        pixel_values: torch.Tensor,
        patch_attention_mask: torch.Tensor | None = None,
        **_: Any,
    ) -> BaseModelOutputWithPooling:
        if tuple(pixel_values.shape[1:]) != (3, self.side, self.side):
            raise ValueError(
                f"the OpenVINO tower was compiled for 3x{self.side}x{self.side} frames, got "
                f"{tuple(pixel_values.shape[1:])}"
            )
        if patch_attention_mask is not None and not bool(patch_attention_mask.all()):
            raise ValueError("the OpenVINO tower was compiled for unpadded frames")
        hidden = []
        for frame in pixel_values.float().numpy():
            self.request.infer({0: frame[None]})
            hidden.append(torch.from_numpy(self.request.get_output_tensor(0).data.copy()))
        return BaseModelOutputWithPooling(last_hidden_state=torch.cat(hidden).to(self.dtype))


def load_with_openvino_tower(
    checkpoint: Path, precision: FloatCompute, side: int, threads: int
) -> tuple[Any, Any]:
    """``(model, processor)`` of ``torch-int8`` at ``precision`` with the tower compiled by
    OpenVINO for ``side`` px (0: the checkpoint's size); the torch tower is never loaded."""
    from litevla.model.loading import set_image_side

    tower = OpenVINOVisionTower(converted_tower(checkpoint, precision, side), threads)
    model, processor = torch_backend.load_reduced(checkpoint, tower.dtype, int8=True, without=TOWER)
    if tower.side != model.config.vision_config.image_size:
        set_image_side(model, processor, tower.side)  # the tower is empty: only sizes change
    model.model.vision_model = tower
    return model, processor


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=convert.__doc__)
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("side", type=int)
    parser.add_argument("precision", choices=["bf16", "fp32"])
    parser.add_argument("out", type=Path)
    args = parser.parse_args(argv)
    convert(args.checkpoint, args.side, args.precision, args.out)


if __name__ == "__main__":
    main()
