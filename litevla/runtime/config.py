"""The inference config shared by every backend (CLI ``--set`` and ROS parameters map onto it)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal, get_args

from litevla.actions import MAX_PLAN_ACTIONS, SafetyLimits, check_max_actions
from litevla.config import check_choices
from litevla.model.prompt import action_question
from litevla.policy_spec import POLICY_FILE, PolicyFileError, read_policy_spec
from litevla.runs import DEFAULT_CHECKPOINT
from litevla.shipped import checkpoint_path, verify

Backend = Literal[
    "torch", "torch-bf16", "torch-int8", "torch-int8-openvino", "bnb-hybrid", "bnb-nf4", "gguf"
]
BACKENDS: tuple[Backend, ...] = get_args(Backend)
"""``torch``/``torch-bf16``: transformers at fp32/bf16. ``torch-int8``: int8 weights computed
in bf16, or in fp32 on a CPU without bf16 dot products (:func:`int8_compute`; word embeddings
at 4 bits). ``torch-int8-openvino``: the same, with the vision tower compiled by OpenVINO.
``bnb-hybrid``: bitsandbytes NF4 backbone with the connector and lm_head in FP32 (the paper's
hybrid). ``bnb-nf4``: every linear in NF4. ``gguf``: llama-cpp-python, no torch."""
PARTS = ("word embeddings", "vision tower", "connector", "decoder layers", "lm_head")
_INT8 = "int8 weights, bf16 or fp32 compute"
PRECISION_BY_PART: dict[Backend, tuple[str, ...]] = {
    "torch": ("fp32",) * 5,
    "torch-bf16": ("bf16",) * 5,
    "torch-int8": ("4-bit", _INT8, _INT8, _INT8, _INT8),
    "torch-int8-openvino": ("4-bit", "int8 weights, OpenVINO", _INT8, _INT8, _INT8),
    "bnb-hybrid": ("fp32", "NF4, fp32 compute", "fp32", "NF4, fp32 compute", "fp32"),
    "bnb-nf4": ("fp32",) + ("NF4, fp32 compute",) * 4,
    "gguf": ("Q4_0", "mmproj (f16 or bf16)", "mmproj (f16 or bf16)", "Q4_0", "F32"),
}
"""The weights' precision in each of :data:`PARTS`, per backend. The paper's hybrid keeps only
the connector and lm_head at FP32; that bitsandbytes never quantizes an ``nn.Embedding`` keeps
the word embeddings at FP32 in both bnb rows too, a large share of a small model's bytes. In
every torch row the tower's patch convolution, position table and norms stay at the model's
float precision; OpenVINO computes the int8 tower at bf16 where the CPU has it, else fp32. The
int8 rows' compute precision is chosen by :func:`int8_compute`, the GGUF tower's by
:func:`recommended_backend`; ``gguf`` keeps lm_head at F32 unless exported full. Tests check
the torch rows against the loaded modules."""


BF16_FLAGS = ("avx512_bf16", "amx_bf16")
"""CPU flags of bf16 dot products: without one, bf16 compute is emulated and slower than fp32."""


def bf16_flags(flags: str) -> list[str]:
    """Which of :data:`BF16_FLAGS` a CPU with matmul ``flags`` has (none: bf16 is emulated)."""
    return sorted(set(flags.split()) & set(BF16_FLAGS))


FloatCompute = Literal["bf16", "fp32"]
Int8Compute = Literal["auto", "bf16", "fp32"]


def int8_compute(flags: str, choice: Int8Compute = "auto") -> FloatCompute:
    """The float precision the int8 backends compute in on a CPU with matmul ``flags``:
    ``choice``, or for ``auto`` bf16 where the CPU has bf16 dot products and fp32 elsewhere,
    where emulated bf16 runs at a quarter of fp32's speed."""
    if choice != "auto":
        return choice
    return "bf16" if bf16_flags(flags) else "fp32"


@dataclass(frozen=True)
class BackendChoice:
    """The backend to deploy on a CPU, the GGUF vision tower's precision there, and why."""

    backend: Backend
    mmproj_type: Literal["bf16", "f16"]
    why: str


def recommended_backend(flags: str) -> BackendChoice:
    """What to run on a CPU with matmul ``flags`` (:func:`litevla.hardware.cpu_flags`).

    With bf16 dot products, ``torch-int8-openvino`` (int8 weights computed in bf16, the tower
    compiled by OpenVINO) and a bf16 GGUF tower. Without, every bf16 path is emulated:
    ``torch-int8`` and ``torch-bf16`` run slower than fp32, so the choice is ``gguf``, whose
    Q4_0 text model uses integer dot products, with an f16 tower.
    """
    if bf16 := bf16_flags(flags):
        why = f"the CPU has bf16 dot products ({' '.join(bf16)})"
        return BackendChoice("torch-int8-openvino", "bf16", why)
    why = (
        f"the CPU has no bf16 dot products (flags: {flags or 'none'}), so bf16 compute is "
        "emulated; llama.cpp's Q4_0 kernels use integer dot products"
    )
    return BackendChoice("gguf", "f16", why)


@dataclass(frozen=True)
class PolicyConfig:
    """Which backend runs which checkpoint, and how it decodes."""

    backend: Backend = "torch"
    checkpoint: Path = DEFAULT_CHECKPOINT
    """A merged checkpoint folder (transformers backends; a bnb folder written by
    ``litevla quantize`` also works), or a folder from ``litevla export-gguf`` (gguf)."""
    constrained: bool = True
    """Decode under the action grammar; False measures the raw model's parse failures."""
    image_side_px: int = 0
    """Square side (px) fed to the vision tower; 0 keeps the checkpoint's processor size."""
    threads: int = 0
    """CPU threads for inference; 0 uses every core (torch's default; set for llama.cpp)."""
    max_new_tokens: int = 64
    """Cap for unconstrained decoding (constrained answers end by themselves)."""
    max_actions: int = 0
    """Most actions a constrained answer may list; 0 takes the policy's ``plan_actions`` from
    its ``policy.json`` (the grammar's longest plan where it has none). 1 keeps an untrained
    model's answer to one action's tokens."""
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    int8_compute: Int8Compute = "auto"
    """What ``torch-int8`` and ``torch-int8-openvino`` compute in (:func:`int8_compute`);
    ``auto`` follows the CPU's flags."""
    bnb_bf16_repack: bool = False
    """Let bitsandbytes repack 4-bit weights and compute in bf16 on AVX512-BF16 CPUs (faster
    there, whatever the compute dtype says); False keeps a true FP32-compute path."""

    def __post_init__(self) -> None:
        check_choices(self)
        if self.max_actions:
            check_max_actions(self.max_actions)


def resolve(config: PolicyConfig) -> PolicyConfig:
    """``config`` with what it leaves open taken from its checkpoint's ``policy.json``.

    A shipped checkpoint may be named by its short name and is checked against its manifest
    (:mod:`litevla.shipped`).

    ``max_actions`` 0 becomes the policy's plan length (the grammar's longest plan for a model
    without ``policy.json``); a plan length or image size given by hand that differs from the
    policy's, or a prompt that is not the one it was trained with, is refused.
    """
    config = replace(config, checkpoint=checkpoint_path(config.checkpoint))
    verify(config.checkpoint)
    spec = read_policy_spec(config.checkpoint)
    if spec is None:
        return replace(config, max_actions=config.max_actions or MAX_PLAN_ACTIONS)
    where = config.checkpoint / POLICY_FILE
    if config.max_actions not in (0, spec.plan_actions):
        raise PolicyFileError(
            f"max_actions={config.max_actions} contradicts {where} (plan_actions="
            f"{spec.plan_actions}); leave max_actions at 0 to use the policy's"
        )
    if config.image_side_px not in (0, spec.image_side_px):
        raise PolicyFileError(
            f"image_side_px={config.image_side_px} contradicts {where} (image_side_px="
            f"{spec.image_side_px}); leave image_side_px at 0 to use the policy's"
        )
    if spec.prompt != action_question("{instruction}"):
        raise PolicyFileError(
            f"{where} was trained with the prompt {spec.prompt!r}, and this code asks "
            f"{action_question('{instruction}')!r}"
        )
    return replace(config, max_actions=spec.plan_actions)
