"""Build SmolVLM-architecture checkpoints offline, loadable with plain ``from_pretrained``.

No model hub is reachable where LiteVLA is built and tested, so the project makes its own
``Idefics3ForConditionalGeneration`` checkpoints with a real processor and a byte-level BPE
tokenizer trained on the text the model reads and writes. This module holds what any such
checkpoint needs (the architecture's shape, its transformers config, tokenizer and processor)
and the full-size one:

- ``smolvlm-256m``: the exact SmolVLM-256M architecture with **random weights**, for latency
  and memory measurements only (latency does not depend on weight values).

The tiny trainable stand-in for SmolVLM, built here and pre-trained on simulator captions, is
:mod:`litevla.training.tiny_base`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from litevla.actions import label_strings
from litevla.model.prompt import (
    DEFAULT_INSTRUCTION,
    SMOLVLM_CHAT_TEMPLATE,
    action_question,
    answer_text,
)

IMAGE_TOKEN = "<image>"
SPECIAL_TOKENS = (
    "<|endoftext|>",
    "<|im_start|>",
    "<|im_end|>",
    "<fake_token_around_image>",
    IMAGE_TOKEN,
    "<global-img>",
    "<end_of_utterance>",
    *(f"<row_{row}_col_{col}>" for row in range(1, 7) for col in range(1, 7)),
)
"""SmolVLM's special tokens, which the Idefics3 processor looks up by name."""
VOCAB_MULTIPLE = 64
"""Vocabulary padded to a multiple of this: bitsandbytes' repacked 4-bit path needs
output sizes divisible by 32, and SIMD kernels like round sizes."""


@dataclass(frozen=True)
class ArchSpec:
    """The shape of a SmolVLM-family model (Idefics3: SigLIP + pixel shuffle + Llama)."""

    image_side_px: int
    """Square input side in pixels the vision tower is built for."""
    patch_size: int
    vision_hidden: int
    vision_intermediate: int
    vision_layers: int
    vision_heads: int
    scale_factor: int
    """Pixel-shuffle factor: image tokens = (image_side_px / patch_size / scale_factor) ** 2."""
    text_hidden: int
    text_intermediate: int
    text_layers: int
    text_heads: int
    text_kv_heads: int
    rope_theta: float
    max_positions: int

    @property
    def image_seq_len(self) -> int:
        """Image tokens per frame after pixel shuffle."""
        side = self.image_side_px // self.patch_size
        if side % self.scale_factor:
            raise ValueError(
                f"{side}x{side} patches cannot be pixel-shuffled by {self.scale_factor}: "
                "pick an image size that is a multiple of patch_size * scale_factor"
            )
        return (side // self.scale_factor) ** 2


SMOLVLM_256M = ArchSpec(
    image_side_px=512,
    patch_size=16,
    vision_hidden=768,
    vision_intermediate=3072,
    vision_layers=12,
    vision_heads=12,
    scale_factor=4,
    text_hidden=576,
    text_intermediate=1536,
    text_layers=30,
    text_heads=9,
    text_kv_heads=3,
    rope_theta=100_000.0,
    max_positions=8192,
)
"""HuggingFaceTB/SmolVLM-256M-Instruct's shape: 512 px, 64 image tokens, vocab 49 280."""
SMOLVLM_256M_VOCAB = 49_280

SIGLIP_MEAN = (0.5, 0.5, 0.5)
SIGLIP_STD = (0.5, 0.5, 0.5)
"""SmolVLM's SigLIP image processor normalises every channel with mean = std = 0.5; the
processors built here do the same, in training and at inference."""

TINY = ArchSpec(
    image_side_px=224,
    patch_size=16,
    vision_hidden=96,
    vision_intermediate=192,
    vision_layers=3,
    vision_heads=4,
    scale_factor=2,
    text_hidden=192,
    text_intermediate=512,
    text_layers=4,
    text_heads=6,
    text_kv_heads=2,
    rope_theta=100_000.0,
    max_positions=512,
)
"""224-px frames, 14x14 patches shuffled by 2 into 49 image tokens; about 2 M parameters."""


def prompt_corpus() -> list[str]:
    """The chat template's words, the default question and every action label as an answer."""
    template_words = ["User:", "\nAssistant:", action_question(DEFAULT_INSTRUCTION)]
    return template_words + [answer_text(text) for text in label_strings()]


def train_tokenizer(corpus: list[str], vocab_size: int) -> object:
    """A byte-level BPE tokenizer with SmolVLM's special tokens, trained on ``corpus``."""
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers
    from transformers import PreTrainedTokenizerFast

    tokenizer = Tokenizer(models.BPE())
    tokenizer.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    tokenizer.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=vocab_size,
        special_tokens=list(SPECIAL_TOKENS),
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
        show_progress=False,
    )
    tokenizer.train_from_iterator(corpus * 4, trainer)
    return PreTrainedTokenizerFast(
        tokenizer_object=tokenizer,
        bos_token="<|im_start|>",
        eos_token="<end_of_utterance>",
        pad_token="<|im_end|>",
        unk_token="<|endoftext|>",
    )


def _processor(tokenizer: object, spec: ArchSpec) -> object:
    from transformers import Idefics3Processor
    from transformers.models.idefics3.image_processing_pil_idefics3 import (
        Idefics3ImageProcessorPil,
    )

    # One global image at the native size, no tiling: SmolVLM's defaults are Idefics3-8B's
    # (image_seq_len 169, 364-px tiles), which would not fit these models.
    image_processor = Idefics3ImageProcessorPil(
        do_resize=True,
        size={"longest_edge": spec.image_side_px},
        max_image_size={"longest_edge": spec.image_side_px},
        do_image_splitting=False,
        image_mean=list(SIGLIP_MEAN),
        image_std=list(SIGLIP_STD),
    )
    return Idefics3Processor(
        image_processor=image_processor,
        tokenizer=tokenizer,
        image_seq_len=spec.image_seq_len,
        chat_template=SMOLVLM_CHAT_TEMPLATE,
    )


def idefics3_config(spec: ArchSpec, vocab_size: int, image_token_id: int, pad_token_id: int):
    """The transformers config for ``spec``, untied lm_head as in SmolVLM-256M."""
    from transformers import Idefics3Config

    return Idefics3Config(
        vision_config={
            "hidden_size": spec.vision_hidden,
            "intermediate_size": spec.vision_intermediate,
            "num_hidden_layers": spec.vision_layers,
            "num_attention_heads": spec.vision_heads,
            "image_size": spec.image_side_px,
            "patch_size": spec.patch_size,
        },
        text_config={
            "model_type": "llama",
            "hidden_size": spec.text_hidden,
            "intermediate_size": spec.text_intermediate,
            "num_hidden_layers": spec.text_layers,
            "num_attention_heads": spec.text_heads,
            "num_key_value_heads": spec.text_kv_heads,
            "vocab_size": vocab_size,
            "max_position_embeddings": spec.max_positions,
            "rope_theta": spec.rope_theta,
            "rms_norm_eps": 1e-5,
            "pad_token_id": pad_token_id,
            "tie_word_embeddings": False,
            # llama.cpp's converter maps SmolVLM's text model by this name.
            "architectures": ["VLlama3ForCausalLM"],
        },
        scale_factor=spec.scale_factor,
        image_token_id=image_token_id,
        pad_token_id=pad_token_id,
        # In transformers v5 only the top-level flag decides whether lm_head is tied.
        tie_word_embeddings=False,
    )


def save_random_checkpoint(
    spec: ArchSpec,
    tokenizer: object,
    vocab_size: int,
    out: Path,
    seed: int,
    word_embedding_std: float | None = None,
) -> Path:
    """Save a randomly initialised model of ``spec`` and its processor into ``out``; the word
    embeddings are drawn at ``word_embedding_std`` where given, else at transformers' 0.02."""
    import torch
    from transformers import Idefics3ForConditionalGeneration

    torch.manual_seed(seed)
    image_token_id = tokenizer.convert_tokens_to_ids(IMAGE_TOKEN)
    config = idefics3_config(spec, vocab_size, image_token_id, tokenizer.pad_token_id)
    model = Idefics3ForConditionalGeneration(config)
    if word_embedding_std is not None:
        torch.nn.init.normal_(model.model.text_model.embed_tokens.weight, std=word_embedding_std)
    out.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(out)
    _processor(tokenizer, spec).save_pretrained(out)
    return out


def init_smolvlm_256m(out: Path, seed: int = 0) -> Path:
    """Write the SmolVLM-256M architecture with random weights (~256.5 M parameters).

    Its tokenizer is a 512-token BPE trained on :func:`prompt_corpus` (the real 49k vocabulary
    cannot be downloaded here); the embedding and lm_head still have SmolVLM's 49 280 rows, so
    compute and memory match.
    """
    tokenizer = train_tokenizer(prompt_corpus(), 512)
    return save_random_checkpoint(SMOLVLM_256M, tokenizer, SMOLVLM_256M_VOCAB, out, seed)
