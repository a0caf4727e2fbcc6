"""The llama-cpp-python backend: a GGUF text model + mmproj, decoding over the action trie.

llama-cpp-python's stock ``MTMDChatHandler`` does not reproduce SmolVLM's inputs: it renders
the template with an extra token and mtmd lays a one-tile image out as tile + overview, where
the transformers processor sends one global image. This policy builds the sequence the way the
Idefics3 processor does::

    <|im_start|>User:<fake_token_around_image><global-img>{image embeddings}
    <fake_token_around_image>{question}<end_of_utterance>\\nAssistant:

It tokenises the text itself and asks mtmd only to encode the overview image (the frame at the
model's input size) and to decode its embeddings at the right positions. Answers are decoded by
the transformers backends' decoder (:mod:`litevla.runtime.constrained`) on llama.cpp's logits:
the same canonical token paths, forced runs fed in one pass. A llama.cpp grammar would admit
every tokenisation of an allowed answer (``" "`` then ``"stop"`` as well as ``" stop"``), so a
near tie could answer differently from torch, and it masks the whole vocabulary per token.
Needs llama-cpp-python, numpy and pillow; no torch.
"""

from __future__ import annotations

import ctypes
import json
import os
import time
import weakref
from pathlib import Path
from typing import Any

import numpy as np

from litevla.edge.export import MANIFEST_FILE, MMPROJ_FILE, TEXT_FILE
from litevla.model.prompt import (
    END_OF_UTTERANCE,
    FramePosition,
    action_question,
    render_generation_prompt,
    strip_answer,
)
from litevla.policy import Prediction, prediction_from_text
from litevla.policy_spec import trained_frame_position
from litevla.runtime.config import PolicyConfig
from litevla.runtime.constrained import TokenTrie, greedy_decode

IMAGE_PLACEHOLDER = "<image>"
IMAGE_START = "<fake_token_around_image><global-img>"
IMAGE_END = "<fake_token_around_image>"
"""What the Idefics3 processor puts around one global image's tokens (no tiling)."""


def split_prompt(
    question: str, frame_position: FramePosition = "before_question"
) -> tuple[str, str]:
    """The text before and after the image embeddings, image delimiters included."""
    prompt = render_generation_prompt(action_question(question), frame_position)
    before, after = prompt.split(IMAGE_PLACEHOLDER)
    return before + IMAGE_START, IMAGE_END + after


class GgufPolicy:
    """A folder from ``litevla export-gguf`` run by llama.cpp on the CPU."""

    def __init__(self, config: PolicyConfig) -> None:
        from llama_cpp import Llama, mtmd_cpp
        from llama_cpp import llama_cpp as llama_c
        from llama_cpp._logger import llama_log_callback

        folder = Path(config.checkpoint)
        if not (folder / MANIFEST_FILE).exists():
            raise FileNotFoundError(
                f"{folder} has no {MANIFEST_FILE}; write one with `litevla export-gguf`"
            )
        self.config = config
        self.frame_position = trained_frame_position(folder)
        self.manifest = json.loads((folder / MANIFEST_FILE).read_text())
        self.side = self.manifest["image_side_px"]
        if config.image_side_px not in (0, self.side):
            raise ValueError(
                f"{folder} was exported for {self.side}-px frames, not {config.image_side_px}; "
                "export a checkpoint whose processor uses that size"
            )
        self._c, self._mtmd = llama_c, mtmd_cpp
        threads = config.threads or os.cpu_count()  # llama-cpp-python's own default is half
        self.llama = Llama(
            model_path=str(folder / TEXT_FILE),
            n_ctx=512,
            n_batch=512,
            n_threads=threads,
            n_threads_batch=threads,
            verbose=False,
        )
        for set_log in (mtmd_cpp.mtmd_log_set, mtmd_cpp.mtmd_helper_log_set):
            set_log(llama_log_callback, None)  # llama-cpp-python's filter: errors unless verbose
        params = mtmd_cpp.mtmd_context_params_default()
        params.use_gpu = False
        params.print_timings = False
        params.n_threads = self.llama.n_threads
        self.mtmd = mtmd_cpp.mtmd_init_from_file(
            str(folder / MMPROJ_FILE).encode(), self.llama.model, params
        )
        if not self.mtmd:
            raise RuntimeError(f"cannot load the mmproj {folder / MMPROJ_FILE}")
        self.llama._stack.callback(mtmd_cpp.mtmd_free, self.mtmd)
        eos = self._tokens(END_OF_UTTERANCE)
        if len(eos) != 1:
            raise ValueError(
                f"{folder / TEXT_FILE}: {END_OF_UTTERANCE} is not one token of its vocabulary "
                f"({eos}); export a SmolVLM (Idefics3) checkpoint with `litevla export-gguf`"
            )
        self.eos_id = eos[0]
        self.trie = (
            TokenTrie.for_actions(lambda texts: [self._tokens(t) for t in texts], config.limits)
            if config.constrained
            else None
        )
        # Free llama.cpp's model and context when this policy goes, and at the latest
        # at interpreter exit while llama_cpp still exists: a policy alive at exit (a module
        # global, a node's worker) would otherwise end the program with a traceback from
        # Llama.__del__, which runs after llama_cpp's C functions are torn down.
        weakref.finalize(self, self.llama.close)

    def _tokens(self, text: str) -> list[int]:
        return self.llama.tokenize(text.encode(), add_bos=False, special=True)

    def _overview_chunk(self, image: np.ndarray) -> tuple[Any, Any]:
        """mtmd's chunks for ``image`` and the global (overview) image chunk among them."""
        mtmd = self._mtmd
        frame = np.ascontiguousarray(self._resized(image))
        bitmap = mtmd.mtmd_bitmap_init(
            frame.shape[1], frame.shape[0], frame.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8))
        )
        chunks = mtmd.mtmd_input_chunks_init()
        text = mtmd.mtmd_input_text()
        marker = mtmd.mtmd_default_marker()
        text.text, text.text_len, text.add_special, text.parse_special = (
            marker,
            len(marker),
            False,
            True,
        )
        try:
            bitmaps = (mtmd.mtmd_bitmap_p_ctypes * 1)(bitmap)
            if mtmd.mtmd_tokenize(self.mtmd, chunks, ctypes.byref(text), bitmaps, 1):
                raise RuntimeError("mtmd could not tokenize the frame")
            images = [
                mtmd.mtmd_input_chunks_get(chunks, i)
                for i in range(mtmd.mtmd_input_chunks_size(chunks))
                if mtmd.mtmd_input_chunk_get_type(mtmd.mtmd_input_chunks_get(chunks, i))
                == mtmd.MTMD_INPUT_CHUNK_TYPE_IMAGE
            ]
            expected = self.manifest["image_seq_len"]
            overview = images[-1] if images else None  # idefics3 in mtmd: tiles, then overview
            if overview is None or mtmd.mtmd_input_chunk_get_n_tokens(overview) != expected:
                raise RuntimeError(f"mtmd gave no global image of {expected} tokens")
        except BaseException:
            mtmd.mtmd_input_chunks_free(chunks)
            raise
        finally:
            mtmd.mtmd_bitmap_free(bitmap)
        return chunks, overview

    def _resized(self, image: np.ndarray) -> np.ndarray:
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"expected an HxWx3 uint8 RGB frame, got {image.shape} {image.dtype}")
        if image.shape[:2] == (self.side, self.side):
            return image
        from PIL import Image

        return np.asarray(Image.fromarray(image).resize((self.side, self.side), Image.LANCZOS))

    def prefill(self, image: np.ndarray, instruction: str) -> dict[str, float]:
        """Evaluate the prompt and frame from an empty cache; returns seconds per phase.

        Afterwards the context holds the logits of the first answer token (:meth:`logits`).
        """
        c, mtmd, llama = self._c, self._mtmd, self.llama
        began = time.perf_counter()
        before, after = (
            self._tokens(text) for text in split_prompt(instruction, self.frame_position)
        )
        chunks, overview = self._overview_chunk(image)
        preprocessed = time.perf_counter()
        try:
            if mtmd.mtmd_encode_chunk(self.mtmd, overview):
                raise RuntimeError("mtmd failed to encode the frame")
            encoded = time.perf_counter()
            llama.reset()
            c.llama_memory_clear(c.llama_get_memory(llama._ctx.ctx), True)
            llama.eval(before)
            n_past = c.llama_pos(0)
            failed = mtmd.mtmd_helper_decode_image_chunk(
                self.mtmd,
                llama._ctx.ctx,
                overview,
                mtmd.mtmd_get_output_embd(self.mtmd),
                c.llama_pos(llama.n_tokens),
                c.llama_seq_id(0),
                llama.n_batch,
                ctypes.byref(n_past),
                mtmd.mtmd_helper_post_decode_callback(),  # none
                None,
            )
            if failed:
                raise RuntimeError("llama.cpp failed to decode the image embeddings")
        finally:
            mtmd.mtmd_input_chunks_free(chunks)
        llama.n_tokens = n_past.value
        llama.eval(after)
        return {
            "preprocess": preprocessed - began,
            "vision": encoded - preprocessed,
            "prefill": time.perf_counter() - encoded,
        }

    def logits(self) -> np.ndarray:
        """A copy of the next-token logits of the last evaluated position."""
        pointer = self._c.llama_get_logits_ith(self.llama._ctx.ctx, -1)
        return np.ctypeslib.as_array(pointer, shape=(self.llama.n_vocab(),)).copy()

    def predict(self, image: np.ndarray, instruction: str) -> Prediction:
        llama = self.llama
        began = time.perf_counter()
        latency = self.prefill(image, instruction)
        prefilled = time.perf_counter()

        def step(tokens: list[int]) -> np.ndarray:
            llama.eval(tokens)
            return self.logits()

        tokens, _ = greedy_decode(
            self.logits(),
            step,
            self.trie,
            self.eos_id,
            min(self.config.max_new_tokens, llama.n_ctx() - llama.n_tokens),
            self.config.max_actions,
        )
        done = time.perf_counter()
        text = strip_answer(llama.detokenize(tokens, special=True).decode("utf-8", "replace"))
        latency |= {"decode": done - prefilled, "total": done - began}
        return prediction_from_text(text, latency, self.config.limits)
