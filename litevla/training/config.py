"""Training configs: one frozen dataclass per component, read from YAML and ``--set`` overrides."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from litevla.config import check_choices
from litevla.model.prompt import FramePosition
from litevla.runs import DEFAULT_DATASET, DEFAULT_RUN, TINY_BASE_DIR

TINY_BASE = "tiny"
"""``TrainConfig.base`` value that builds and pre-trains the offline tiny SmolVLM here."""
SMOLLM2_SIM_BASE = "smollm2-sim"
"""``TrainConfig.base`` value for SmolLM2-135M-Instruct's released weights behind the tiny
base's simulator-pretrained tower, built here (the tiny base first)."""

VisionTower = Literal["lora", "full", "frozen"]


@dataclass(frozen=True)
class LoraConfig:
    """LoRA adapters: r, alpha, dropout and targets are the paper's (r=8, alpha=8, dropout 0.1,
    q/k/v/o/gate); ``vision_tower`` is where the tiny default departs from it."""

    r: int = 8
    alpha: int = 8
    dropout: float = 0.1
    target_modules: tuple[str, ...] = ("q_proj", "k_proj", "v_proj", "o_proj", "gate_proj")
    vision_tower: VisionTower = "full"
    """What trains in the SigLIP tower, whose attention also names q_proj/k_proj/v_proj:

    - ``lora``: adapters there too, as PEFT's plain name matching of the paper's target list
      does (the paper's setting, for a pretrained SmolVLM);
    - ``full``: the tower and the connector train in full (PEFT ``modules_to_save``) and the
      adapters stay in the text model. The tiny base has no pretrained vision for low-rank
      adapters to adjust, and with adapters in the tower its accuracy varied widely from seed
      to seed (docs/training.md);
    - ``frozen``: the tower does not train; adapters in the text model only.
    """
    train_added_tokens: bool = False
    """Train the embedding and lm_head rows of SmolVLM's tokens added to SmolLM2's vocabulary
    (:data:`litevla.model.smolvlm.SMOLVLM_ADDED_TOKENS`, PEFT trainable tokens). A base built
    on SmolLM2 starts them as the mean embedding, and no adapter can teach a frozen head to
    end an answer with ``<end_of_utterance>``; the released SmolVLM learned them in training."""

    def __post_init__(self) -> None:
        check_choices(self)


@dataclass(frozen=True)
class OptimConfig:
    """AdamW with linear warm-up and cosine decay, on the CPU by default.

    The defaults train the tiny base; the paper's two epochs at 2e-4 are in
    ``configs/train/smolvlm_256m_paper.yaml``.
    """

    epochs: float = 6.0
    batch_size: int = 16
    lr: float = 1e-3
    weight_decay: float = 0.0
    warmup_steps: int = 20
    grad_clip: float = 1.0
    bf16_autocast: bool = False
    """Forward and backward under bf16 autocast (weights, gradients and AdamW stay fp32): for
    CPUs with bf16 matmuls (AMX, AVX-512 BF16), where the SmolLM2 policy trains much faster."""


@dataclass(frozen=True)
class PretrainConfig:
    """The tiny base's caption task: how many simulator views, and the thresholds behind
    the captions (:mod:`litevla.training.tiny_base`)."""

    arenas: int = 150
    views_per_arena: int = 24
    first_seed: int = 500_000
    """Arena seeds used here start at this value, far from teleop (0...) and eval (1000...)."""
    ahead_within_rad: float = 0.1
    """|bearing| below this is 'ahead'."""
    slightly_within_rad: float = 0.3
    """|bearing| below this (and above ``ahead_within_rad``) is 'slightly left/right'."""
    near_within_m: float = 0.6
    """Distance from the robot centre to the cylinder surface below which it is 'near'."""
    blocked_within_m: float = 0.25
    """Free distance ahead of the bumper below which the way is 'blocked'."""
    look_at_prob: float = 0.8
    """Share of views aimed at a cylinder (the rest are random), so most captions see one."""
    look_distance_m: tuple[float, float] = (0.1, 1.5)
    """Range of the robot-centre-to-surface distance of aimed views, close-ups included."""
    look_jitter_rad: float = 0.45
    """Standard deviation of the aim, so aimed cylinders land left, ahead and right."""
    repeat_samples: int = 4000
    """Text-only "repeat after me" samples over random action strings (image ignored)."""


@dataclass(frozen=True)
class PretrainStageConfig:
    """The tiny base's simulator pre-training (used when ``base`` is ``tiny``, and for the
    tower behind ``smollm2-sim``: :data:`litevla.recipe.PROBED_TINY_BASE`)."""

    captions: PretrainConfig = field(default_factory=PretrainConfig)
    vision_steps: int = 0
    """Steps of direct vision-tower supervision (linear probe) before the captions; 0 skips
    it. The probe does teach the tower grounding, yet the caption stage still ends at the
    prior, and over fine-tuning seeds it helped some and hurt others (docs/training.md), so
    it is off by default."""
    vision_lr: float = 1e-3
    vision_batch_size: int = 32
    word_embedding_std: float = 1.0
    """Initial scale of the random base's word embeddings. transformers draws them at 0.02,
    while an image token leaves the connector at about 0.4 and grows past 3 in training:
    the prompt's words were then a rounding error beside the image in every position, and
    fine-tuning learned turn against forward but never left against right on some machines
    (docs/training.md). At 1.0 words and image tokens enter the language model alike."""
    optim: OptimConfig = field(default_factory=lambda: OptimConfig(epochs=1.0, lr=3e-3))
    out: Path = TINY_BASE_DIR
    """Where the pre-trained base is saved; reused when it exists."""


@dataclass(frozen=True)
class GroundingConfig:
    """Grounding of the image tokens behind a new connector (the ``smollm2-sim`` base:
    :func:`litevla.training.tiny_base.ground_image_tokens`) on the tiny base's caption views."""

    steps: int = 1200
    lr: float = 1e-3
    batch_size: int = 32
    heads: int = 4
    head_dim: int = 32


@dataclass(frozen=True)
class TrainConfig:
    """Algorithm 1 steps 5-6: LoRA fine-tuning of a SmolVLM base on a prepared dataset."""

    base: str = TINY_BASE
    """``tiny`` (built and pre-trained offline), ``smollm2-sim`` (built offline on SmolLM2's
    released weights), a hub id such as ``HuggingFaceTB/SmolVLM-256M-Instruct``, or a folder."""
    dataset: Path = DEFAULT_DATASET
    """A prepared dataset; the default simulated one is recorded when missing."""
    out: Path = DEFAULT_RUN
    lora: LoraConfig = field(default_factory=LoraConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    pretrain: PretrainStageConfig = field(default_factory=PretrainStageConfig)
    frame_position: FramePosition = "before_question"
    """Where the frame sits in the prompt (:data:`~litevla.model.prompt.FramePosition`);
    written to ``policy.json``, so every backend prompts the policy as it was trained."""
    hflip_prob: float = 0.5
    """Chance of a horizontal flip per sample and epoch (the action is mirrored with it)."""
    image_side_px: int = 0
    """Square side (px) of the frames fed to the vision tower; 0 keeps the processor's own.
    Must be a multiple of patch size x pixel-shuffle factor (64 px for SmolVLM-256M)."""
    eval_max_samples: int = 0
    """Validation frames scored per epoch; 0 scores them all."""
    eval_batch_size: int = 32
    resume: bool = False
    """Go on from the state saved in ``out/train_state.pt`` (after each epoch and every
    :data:`~litevla.training.train.SAVE_EVERY_S` within one) to the weights an uninterrupted
    run ends with; otherwise a run starts over. Every recipe resumes."""
    seed: int = 0
    threads: int = 0
    """torch intra-op threads; 0 keeps torch's default (all cores)."""
    cpu: bool = True
    """Train on the CPU even where a GPU is visible, as the paper did; false lets accelerate
    place the model: on a GPU, or one per process under ``accelerate launch``."""

    def __post_init__(self) -> None:
        check_choices(self)
