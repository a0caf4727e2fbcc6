"""The transformers backends: fp32, bf16, int8 weights and the bitsandbytes NF4 variants.

One query is preprocess (processor), prefill (vision tower + connector, then the prompt through
the language model, with the KV cache kept) and decode (constrained greedy, one forward pass
per branch of the action trie). Vision time is measured by hooks around the tower and the
connector, so the split holds for every variant.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from litevla.hardware import cpu_flags
from litevla.model.loading import model_folder, read_tensors
from litevla.model.prompt import END_OF_UTTERANCE, action_question, generation_prompt, strip_answer
from litevla.policy import Prediction, prediction_from_text
from litevla.policy_spec import trained_frame_position
from litevla.runtime.config import FloatCompute, PolicyConfig, int8_compute
from litevla.runtime.constrained import TokenTrie, greedy_decode


def load_backend(config: PolicyConfig) -> tuple[Any, Any]:
    """``(model, processor)`` for a transformers backend, on the CPU."""
    from litevla.model.loading import load_model, set_image_side

    if config.backend in ("bnb-hybrid", "bnb-nf4"):
        from litevla.runtime.quantize import load_bnb

        mode = config.backend.removeprefix("bnb-")
        model, processor = load_bnb(config.checkpoint, mode, config.bnb_bf16_repack)
    elif config.backend == "torch":
        model, processor = load_model(config.checkpoint)
    elif config.backend == "torch-bf16":
        model, processor = load_reduced(config.checkpoint, torch.bfloat16)
    else:
        compute = int8_compute(cpu_flags(), config.int8_compute)
        if config.backend == "torch-int8-openvino":
            from litevla.runtime.openvino_vision import load_with_openvino_tower

            threads = config.threads or torch.get_num_threads()
            return load_with_openvino_tower(
                config.checkpoint, compute, config.image_side_px, threads
            )
        model, processor = load_reduced(config.checkpoint, compute_dtype(compute), int8=True)
    if config.image_side_px:
        set_image_side(model, processor, config.image_side_px)
    return model, processor


def compute_dtype(precision: FloatCompute) -> torch.dtype:
    """The torch dtype that computes in ``precision``."""
    return torch.bfloat16 if precision == "bf16" else torch.float32


def _by_rows(
    weight: torch.Tensor,
    quantize: Callable[[torch.Tensor], tuple[torch.Tensor, ...]],
    dtype: torch.dtype,
) -> tuple[torch.Tensor, ...]:
    """``quantize`` (a function of whole rows) on blocks of ``weight``'s rows, each first
    rounded to ``dtype``, written into outputs allocated once: the float copies it makes stay
    the size of a block, not of a 49 280-row table, and free as one piece."""
    blocks = weight.split(4096)
    first = quantize(blocks[0].to(dtype))
    outputs = tuple(part.new_empty((weight.shape[0], *part.shape[1:])) for part in first)
    start = 0
    for index, block in enumerate(blocks):
        parts = first if index == 0 else quantize(block.to(dtype))
        for output, part in zip(outputs, parts, strict=True):
            output[start : start + len(block)] = part
        start += len(block)
    return outputs


class Int4Embedding(torch.nn.Module):
    """A frozen embedding table at 4 bits per value, with an fp16 scale and minimum per group
    of 32 values of a row (the layout of ggml's Q4_1), dequantized row by row on lookup.

    torch's own 4-bit embedding (``quint4x2``) returns the wrong width for rows of 576.
    """

    GROUP = 32

    def __init__(self, weight: torch.Tensor, dtype: torch.dtype | None = None) -> None:
        """``weight`` rounded to ``dtype`` (its own by default), which lookups return."""
        super().__init__()
        width = weight.shape[1]
        if width % self.GROUP:
            raise ValueError(f"embedding width {width} is not a multiple of {self.GROUP}")
        self.dtype = dtype or weight.dtype
        codes, scale, low = _by_rows(weight, self._quantize, self.dtype)
        self.register_buffer("codes", codes)
        self.register_buffer("scale", scale)
        self.register_buffer("low", low)
        self.width = width

    @classmethod
    def _quantize(cls, rows: torch.Tensor) -> tuple[torch.Tensor, ...]:
        groups = rows.detach().float().reshape(rows.shape[0], -1, cls.GROUP)
        low = groups.amin(-1, keepdim=True)
        scale = ((groups.amax(-1, keepdim=True) - low) / 15).clamp(min=1e-8)
        codes = ((groups - low) / scale).round().clamp(0, 15).to(torch.uint8)
        codes = codes.reshape(rows.shape)
        return codes[:, 0::2] | (codes[:, 1::2] << 4), scale.half(), low.half()

    def forward(self, ids: torch.Tensor) -> torch.Tensor:
        packed = self.codes[ids]
        codes = torch.stack((packed & 15, packed >> 4), dim=-1).reshape(*ids.shape, -1, self.GROUP)
        values = codes.float() * self.scale[ids].float() + self.low[ids].float()
        return values.reshape(*ids.shape, self.width).to(self.dtype)


class Int8Linear(torch.nn.Module):
    """A frozen linear layer with int8 weights (one scale per output row) that computes in its
    input's dtype (bf16, or fp32 on a CPU without bf16): the weights are quantized, the
    activations are not.

    Dynamic int8 (``torch.ao``'s ``quantize_dynamic``) also rounds every activation to 8 bits
    with one scale per tensor, which the activation outliers of a real language model do not
    survive (docs/backends.md). Many rows at once (the image's patches, the prompt) run one
    matmul on the integer weights and scale its output, nearly as fast as float weights; a
    few rows (decoding) run torch's int8-weight kernel, which reads a quarter of fp32's bytes.
    """

    FEW_ROWS = 16
    """Up to this many rows use the int8-weight kernel (faster than dequantizing there)."""

    def __init__(
        self,
        weight: torch.Tensor,
        bias: torch.Tensor | None = None,
        dtype: torch.dtype | None = None,
    ) -> None:
        """``weight`` and ``bias`` rounded to ``dtype`` (the weight's own by default), the
        precision of the scales, the bias and the compute."""
        super().__init__()
        dtype = dtype or weight.dtype
        codes, scale = _by_rows(weight, self._quantize, dtype)
        self.register_buffer("weight", codes)
        self.register_buffer("scale", scale)
        self.register_buffer("bias", None if bias is None else bias.detach().to(dtype, copy=True))
        # torch's kernel crashed the process on rows of 100 and 104 values (not on 96 or 112)
        self.kernel = weight.shape[1] % 32 == 0

    @staticmethod
    def _quantize(rows: torch.Tensor) -> tuple[torch.Tensor, ...]:
        weight = rows.detach().float()
        scale = (weight.abs().amax(1) / 127).clamp(min=1e-12)
        return (weight / scale[:, None]).round().to(torch.int8), scale.to(rows.dtype)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if torch.jit.is_tracing():  # OpenVINO's converter: it keeps this form's weights int8
            weight = self.weight.to(x.dtype) * self.scale[:, None]
            return torch.nn.functional.linear(x, weight, self.bias)
        rows = x.reshape(-1, x.shape[-1])
        if self.kernel and rows.shape[0] <= self.FEW_ROWS:
            out = torch.ops.aten._weight_int8pack_mm(rows.contiguous(), self.weight, self.scale)
        else:
            out = (rows @ self.weight.to(x.dtype).T) * self.scale
        if self.bias is not None:
            out = out + self.bias
        return out.reshape(*x.shape[:-1], -1)


def load_reduced(
    checkpoint: str | Path, dtype: torch.dtype, int8: bool = False, without: str = ""
) -> tuple[Any, Any]:
    """``(model, processor)`` of ``torch-bf16`` (``dtype`` bf16), or with ``int8`` of
    ``torch-int8``: every ``nn.Linear`` (lm_head too) an :class:`Int8Linear` and the word
    embeddings an :class:`Int4Embedding`, quantized from the checkpoint's weights rounded to
    ``dtype``, which every other tensor keeps and every layer computes in. The module named
    ``without`` is left without weights, for the caller to replace (the OpenVINO tower).

    The model is built without weights and each tensor is converted as it is read
    (:func:`~litevla.model.loading.read_tensors`) and dropped before the next is read, so
    loading never holds the fp32 weights, nor the file's pages, nor a float copy of a layer it
    quantizes: its peak is the loaded model and one fp32 tensor. The word embeddings only look
    up the prompt's few tokens, yet at 16 bits (or 8) they would keep SmolVLM-256M above a
    quarter of fp32's bytes. The vision tower's position table, convolution and norms stay at
    ``dtype``: every image token reads them, and they are small.
    """
    from accelerate import init_empty_weights
    from transformers import AutoConfig, AutoProcessor, Idefics3ForConditionalGeneration

    folder = model_folder(checkpoint)
    processor = AutoProcessor.from_pretrained(folder)
    config = AutoConfig.from_pretrained(folder)
    with init_empty_weights(include_buffers=False):
        model = Idefics3ForConditionalGeneration._from_config(config, dtype=dtype)
    embedding = model.get_input_embeddings()
    linears = {n: m for n, m in model.named_modules() if isinstance(m, torch.nn.Linear)}
    tied_head = config.tie_word_embeddings and isinstance(model.lm_head, torch.nn.Linear)
    skipped = without and without + "."
    pending: dict[str, dict[str, torch.Tensor]] = {}
    for name, tensor in read_tensors(folder, without):
        owner, _, leaf = name.rpartition(".")
        try:
            module = model.get_submodule(owner)
        except AttributeError as error:
            raise ValueError(f"{folder}: tensor {name} belongs to no module") from error
        if int8 and owner in linears:
            pending.setdefault(owner, {})[leaf] = tensor
            if len(pending[owner]) == (2 if linears[owner].bias is not None else 1):
                parts = pending.pop(owner)
                layer = Int8Linear(parts["weight"], parts.get("bias"), dtype)
                _replace(model, owner, layer)
        elif int8 and module is embedding:
            model.set_input_embeddings(Int4Embedding(tensor, dtype))
            if tied_head and model.lm_head.weight.is_meta:  # the head is these rows, saved once
                _replace(model, "lm_head", Int8Linear(tensor, dtype=dtype))
        else:
            value = tensor.to(dtype) if tensor.is_floating_point() else tensor
            if leaf in module._parameters:
                module.register_parameter(leaf, torch.nn.Parameter(value, requires_grad=False))
            else:
                module.register_buffer(leaf, value)
        del tensor  # before the next one is read
        release_freed_memory()  # else glibc keeps the freed copies of every layer mapped
    if not int8 and tied_head and model.lm_head.weight.is_meta:
        model.lm_head.weight = model.get_input_embeddings().weight
    missing = [
        n
        for n, t in [*model.named_parameters(), *model.named_buffers()]
        if t.is_meta and not (skipped and n.startswith(skipped))
    ]
    if missing or pending:
        raise ValueError(f"{folder} lacks the tensors {', '.join(missing or list(pending))}")
    model.eval()
    release_freed_memory()
    return model, processor


def release_freed_memory() -> None:
    """Hand the heap's free pages back to the system (glibc; elsewhere a no-op).

    Reading and quantizing tensor by tensor frees a few hundred MB of copies in pieces that
    glibc keeps mapped, and a query's activations would then count on top of them in the
    process's resident set."""
    import ctypes
    import ctypes.util

    libc = ctypes.util.find_library("c")
    if libc and hasattr(library := ctypes.CDLL(libc), "malloc_trim"):
        library.malloc_trim(0)


def _replace(model: Any, name: str, module: torch.nn.Module) -> None:
    parent, _, child = name.rpartition(".")
    setattr(model.get_submodule(parent), child, module)


class _VisionClock:
    """Seconds spent in the vision tower and connector during the last forward pass."""

    def __init__(self, model: Any) -> None:
        inner = model.model
        self.seconds = 0.0
        inner.vision_model.register_forward_pre_hook(self._start)
        inner.connector.register_forward_hook(self._stop)

    def _start(self, *_: Any) -> None:
        self._began = time.perf_counter()

    def _stop(self, *_: Any) -> None:
        self.seconds = time.perf_counter() - self._began


class TorchPolicy:
    """A LiteVLA checkpoint run by transformers on the CPU, decoding under the action grammar."""

    def __init__(self, config: PolicyConfig) -> None:
        if config.threads:
            torch.set_num_threads(config.threads)
        self.config = config
        self.frame_position = trained_frame_position(config.checkpoint)
        self.model, self.processor = load_backend(config)
        tokenizer = self.processor.tokenizer
        self.eos_id = tokenizer.convert_tokens_to_ids(END_OF_UTTERANCE)
        self.trie = (
            TokenTrie.for_actions(
                lambda texts: tokenizer(texts, add_special_tokens=False)["input_ids"],
                config.limits,
            )
            if config.constrained
            else None
        )
        self.vision_clock = _VisionClock(self.model)

    @torch.inference_mode()
    def predict(self, image: np.ndarray, instruction: str) -> Prediction:
        began = time.perf_counter()
        prompt = generation_prompt(
            self.processor, action_question(instruction), self.frame_position
        )
        inputs = self.processor(text=[prompt], images=[[image]], return_tensors="pt")
        preprocessed = time.perf_counter()
        output = self.model(**inputs, use_cache=True, logits_to_keep=1)
        prefilled = time.perf_counter()
        cache = output.past_key_values

        def step(tokens: list[int]) -> np.ndarray:
            nonlocal cache
            result = self.model(
                input_ids=torch.tensor([tokens]),
                past_key_values=cache,
                use_cache=True,
                logits_to_keep=1,
            )
            cache = result.past_key_values
            return result.logits[0, -1].float().numpy()

        tokens, _ = greedy_decode(
            output.logits[0, -1].float().numpy(),
            step,
            self.trie,
            self.eos_id,
            self.config.max_new_tokens,
            self.config.max_actions,
        )
        done = time.perf_counter()
        text = strip_answer(self.processor.tokenizer.decode(tokens, skip_special_tokens=False))
        vision = self.vision_clock.seconds
        latency = {
            "preprocess": preprocessed - began,
            "vision": vision,
            "prefill": prefilled - preprocessed - vision,
            "decode": done - prefilled,
            "total": done - began,
        }
        return prediction_from_text(text, latency, self.config.limits)
