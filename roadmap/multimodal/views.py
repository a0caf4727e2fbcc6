"""How extra modalities become image tokens for the VLA, within a visual-token budget.

SmolVLM reads RGB images only, and each image costs a fixed number of tokens: the pixel-
shuffled patches (``ArchSpec.image_seq_len``: 49 for the tiny base at 224 px, 64 for
SmolVLM-256M at 512 px) plus three wrapper tokens (``<fake_token_around_image>``,
``<global-img>`` and a closing ``<fake_token_around_image>``). So a modality reaches the
model in two steps:

1. a `ModalityImage` renders its raw frame as an RGB image on a *fixed* scale (depth 0.1-4 m,
   thermal 15-40 degC), so that one grey level means one physical value in every frame;
2. `pack_views` fits the rendered views into the images the budget allows: one image per
   view when it can, otherwise the views that do not get their own image share a mosaic
   (each downsampled onto a grid cell), so fusion costs resolution instead of tokens.

RGB always comes first and whole: it is what the backbone was pre-trained on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from litevla.model.build import ArchSpec

IMAGE_WRAPPER_TOKENS = 3
"""Tokens the Idefics3 processor adds around each global image's patch tokens."""


class ModalityImage(Protocol):
    """Renders one modality's raw frame (H, W) as an RGB image (H, W, 3) uint8."""

    def to_image(self, frame: np.ndarray) -> np.ndarray: ...


def _grey(unit: np.ndarray) -> np.ndarray:
    level = np.round(np.clip(unit, 0.0, 1.0) * 255).astype(np.uint8)
    return np.repeat(level[..., None], 3, axis=2)


@dataclass(frozen=True)
class DepthImage:
    """Metric depth as grey: near is bright, by inverse depth, so close range gets the levels."""

    near_m: float = 0.1
    far_m: float = 4.0

    def to_image(self, frame: np.ndarray) -> np.ndarray:
        depth = np.clip(frame, self.near_m, self.far_m)
        return _grey((1 / depth - 1 / self.far_m) / (1 / self.near_m - 1 / self.far_m))


@dataclass(frozen=True)
class ThermalImage:
    """Temperature (degC) as grey: hot is bright, linear between ``min_c`` and ``max_c``."""

    min_c: float = 15.0
    max_c: float = 40.0

    def to_image(self, frame: np.ndarray) -> np.ndarray:
        return _grey((frame - self.min_c) / (self.max_c - self.min_c))


@dataclass(frozen=True)
class VisualTokenBudget:
    """How many image tokens per query the VLA may spend on vision."""

    max_tokens: int
    tokens_per_image: int
    """Patch tokens per image after pixel shuffle (``ArchSpec.image_seq_len``)."""

    @classmethod
    def for_arch(cls, spec: ArchSpec, max_tokens: int) -> VisualTokenBudget:
        """The budget of a SmolVLM-family model fed one global image per view, no tiles."""
        return cls(max_tokens=max_tokens, tokens_per_image=spec.image_seq_len)

    def tokens(self, images: int) -> int:
        """Prompt tokens that ``images`` global images cost, wrappers included."""
        return images * (self.tokens_per_image + IMAGE_WRAPPER_TOKENS)

    @property
    def max_images(self) -> int:
        return self.max_tokens // self.tokens(1)


def mosaic(views: list[np.ndarray]) -> np.ndarray:
    """Views (H, W, 3) tiled on a square grid in one image of the same size, row by row."""
    height, width, _ = views[0].shape
    side = math.ceil(math.sqrt(len(views)))
    cell_h, cell_w = height // side, width // side
    out = np.zeros_like(views[0])
    for k, view in enumerate(views):
        row, col = divmod(k, side)
        cropped = view[: cell_h * side, : cell_w * side].astype(np.float32)
        cell = cropped.reshape(cell_h, side, cell_w, side, 3).mean(axis=(1, 3))
        out[row * cell_h : (row + 1) * cell_h, col * cell_w : (col + 1) * cell_w] = np.round(cell)
    return out


def pack_views(views: Mapping[str, np.ndarray], budget: VisualTokenBudget) -> list[np.ndarray]:
    """The images to hand the processor: at most ``budget.max_images``, first view first.

    ``views`` are same-sized (H, W, 3) uint8 images in priority order (``rgb`` first).
    """
    images = list(views.values())
    if not images:
        raise ValueError("no views to pack")
    shapes = {name: view.shape for name, view in views.items()}
    if len(set(shapes.values())) != 1 or images[0].ndim != 3 or images[0].shape[2] != 3:
        raise ValueError(f"views must be same-sized (H, W, 3) images, got shapes {shapes}")
    if budget.max_images < 1:
        raise ValueError(
            f"a budget of {budget.max_tokens} tokens cannot hold one image "
            f"({budget.tokens(1)} tokens); raise max_tokens or lower the image size"
        )
    if len(images) <= budget.max_images:
        return images
    whole = budget.max_images - 1
    return [*images[:whole], mosaic(images[whole:])]
