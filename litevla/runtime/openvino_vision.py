"""The vision tower compiled by OpenVINO, in place of transformers' (``torch-int8-openvino``).

At 512 px the tower is most of a query, and transformers runs it at a small fraction of the
CPU's bf16 matmul peak; OpenVINO's CPU plugin runs the same graph faster where the CPU has
bf16 (docs/backends.md has the figures). Only the tower moves: the connector and the language
model stay torch, since decoding needs transformers' KV cache and the grammar's step function.

The tower is converted from the int8 model itself (:func:`~litevla.runtime.torch_backend.
load_reduced`), so OpenVINO computes what ``torch-int8`` computes: it recognises an int8 weight
multiplied by its scale before a matmul and keeps the weight at 8 bits inside its kernels. The
conversion takes seconds, so it runs at load and nothing is cached on disk.
"""

from __future__ import annotations

import warnings
from typing import Any

import torch
from transformers.modeling_outputs import BaseModelOutputWithPooling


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


class OpenVINOVisionTower(torch.nn.Module):
    """Drop-in for ``Idefics3VisionTransformer`` that runs a compiled OpenVINO model.

    It holds no torch weights: :attr:`weight_bytes` keeps the size of the tower it replaced,
    which is what OpenVINO holds (int8 weights, bf16 norms and position table).
    """

    def __init__(self, tower: torch.nn.Module, side: int, threads: int) -> None:
        super().__init__()
        try:
            import openvino as ov
        except ModuleNotFoundError as error:
            raise ModuleNotFoundError(
                "the torch-int8-openvino backend needs OpenVINO: pip install 'litevla[openvino]'"
            ) from error

        from litevla.runtime.quantize import weight_bytes

        dtype = next(tower.parameters()).dtype
        example = torch.rand(1, 3, side, side)
        traced = _Traced(tower, dtype).eval()
        with torch.inference_mode(), warnings.catch_warnings():
            warnings.simplefilter("ignore", torch.jit.TracerWarning)  # the trace is checked here
            reference = tower(pixel_values=example.to(dtype)).last_hidden_state.float()
            if not torch.equal(traced(example), reference):
                raise RuntimeError("the traced tower does not compute what transformers' does")
            # copied, not shared: the torch tower this replaces is freed (shared, it read NaNs)
            graph = ov.convert_model(traced, example_input=(example,), share_weights=False)
        precision = "bf16" if dtype == torch.bfloat16 else "f32"
        compiled = ov.Core().compile_model(
            graph,
            "CPU",
            {
                "INFERENCE_NUM_THREADS": threads,
                "INFERENCE_PRECISION_HINT": precision,
                "PERFORMANCE_HINT": "LATENCY",
            },
        )
        self.request = compiled.create_infer_request()
        self.side, self.dtype = side, dtype
        self.weight_bytes = weight_bytes(tower)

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


def compile_vision_tower(model: Any, threads: int) -> Any:
    """``model`` with its vision tower replaced by :class:`OpenVINOVisionTower`."""
    from litevla.runtime.torch_backend import release_freed_memory

    inner = model.model
    side = model.config.vision_config.image_size
    inner.vision_model = OpenVINOVisionTower(inner.vision_model, side, threads)
    release_freed_memory()  # the conversion's copies
    return model
